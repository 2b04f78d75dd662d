"""Shared fixtures: the OpenCL device(s) under test, the test scenes, cached reference cube maps.

Device selection: every test that takes the `device` fixture runs once per device spec; every
other test that opens a device gets the first spec through PYOPENCL_CTX
(`_default_to_the_device_under_test`).
Intel's CPU runtime, where installed in this environment, is registered (`_register_intel_runtime`).
The specs come from `--epr-device SPEC[,SPEC...]`, else from PYOPENCL_CTX (comma-separated specs
allowed, e.g. PYOPENCL_CTX="0:0,1:0"), else PoCL (the CPU device every machine here has).
A spec is what `epr.device.default_device` accepts: "platform:device" indices or a substring
of the device or platform name.
"""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
SCENES = HERE / "scenes"
sys.path.insert(0, str(HERE))  # `import reference` from the test modules

POCL = "portable computing language"


def _register_intel_runtime():
    """Intel's OpenCL CPU runtime from pip (the `portability` extra) installs an ICD file naming a
    path of its build machine; the loader finds the library through OCL_ICD_FILENAMES instead.
    Set it (before pyopencl first asks for platforms) when the library is in this environment, so
    `--epr-device "Intel(R) OpenCL"` works as is. The default device stays PoCL."""
    lib = Path(sys.prefix) / "lib" / "libintelocl.so"
    if lib.exists() and "OCL_ICD_FILENAMES" not in os.environ:
        os.environ["OCL_ICD_FILENAMES"] = str(lib)


_register_intel_runtime()

# the suite does not pay the measured tuning (epr.autotune) on every fresh cache: the plans take the
# registry's per-device defaults; tests/test_autotune.py turns it on where it is what is tested.
# Set before any test and inherited by the `epr` subprocesses; EPR_TUNING=measure runs the suite measured.
os.environ.setdefault("EPR_TUNING", "off")


def pytest_addoption(parser):
    parser.addoption("--epr-device", action="store", default=None,
                     help="comma-separated OpenCL device specs to run the device tests on "
                          "(default: PYOPENCL_CTX, else PoCL)")


    parser.addoption("--epr-config", action="store", default=None, metavar="KEY=VALUE[,KEY=VALUE]",
                     help="force tuning knobs (epr.tuning.KNOBS) or change RenderConfig defaults for the whole "
                          "run, e.g. splat_lanes=1,direct_centers=64 or lod=0,early_z=0 (to run the suites with "
                          "each plan variant); a test's explicit knobs still win, and a forced knob's source in "
                          "the plan is 'user'")


def pytest_configure(config):
    config.addinivalue_line("markers", "opencl: needs an OpenCL device (runs once per selected device)")
    raw = config.getoption("--epr-config")
    if raw:
        _override_config_defaults(raw)
    _default_to_the_device_under_test(config)


def _default_to_the_device_under_test(config):
    """Tests without the `device` fixture still open a device: `epr.Renderer(scene)` with no device,
    the command line in process or in a subprocess, the bench. They take epr's automatic choice,
    which honours PYOPENCL_CTX; set it to the (first) device under test, so `--epr-device` moves them
    too instead of leaving them on PoCL (or on a GPU, where automatic choice prefers one). With
    several specs these tests run once, on the first. Tests of the automatic choice itself unset it
    (monkeypatch.delenv), so they still see what a user without PYOPENCL_CTX gets."""
    os.environ["PYOPENCL_CTX"] = _device_specs(config)[0]


def _parse_value(key: str, kind: str, text: str):
    text = text.strip()
    try:
        if kind == "bool":
            if text.lower() not in ("1", "true", "on", "0", "false", "off"):
                raise ValueError(text)
            return text.lower() in ("1", "true", "on")
        if kind == "int":
            return int(text)
        if kind == "float":
            return float(text)
    except ValueError:
        raise pytest.UsageError(f"--epr-config: {key}={text!r} is not a {kind}") from None
    return text


def _override_config_defaults(raw: str):
    """Patch RenderConfig so every config of the run starts from these values: tuning knobs into
    its `tuning` (validated against the registry), intent fields as its defaults."""
    from dataclasses import fields

    from epr.config import RenderConfig
    from epr.errors import InputError
    from epr.tuning import KNOBS

    intent = {f.name: str(f.type) for f in fields(RenderConfig) if f.name != "tuning"}
    knobs, fields_over = {}, {}
    for item in raw.split(","):
        key, _, val = item.partition("=")
        key = key.strip()
        if key in KNOBS:
            try:
                knobs[key] = KNOBS[key].validate(_parse_value(key, KNOBS[key].kind.__name__, val))
            except InputError as e:
                raise pytest.UsageError(f"--epr-config: {e}") from None
        elif key in intent:
            kind = intent[key]
            fields_over[key] = _parse_value(key, "bool" if "bool" in kind else "int" if kind.startswith("int")
                                            else "float" if "float" in kind else "str", val)
        else:
            raise pytest.UsageError(f"--epr-config: unknown knob or RenderConfig field {key!r}; knobs: "
                                    f"{', '.join(KNOBS)}; fields: {', '.join(intent)}")
    init = _UNFORCED_INIT[0] = RenderConfig.__init__

    def patched(self, *args, tuning=(), **kw):
        for k, v in fields_over.items():
            kw.setdefault(k, v)
        given = {k: v for k, v in dict(tuning).items() if v is not None}  # None leaves a knob: forced
        init(self, *args, tuning={**knobs, **given}, **kw)

    RenderConfig.__init__ = patched


_UNFORCED_INIT = [None]  # RenderConfig.__init__ before --epr-config patched it (None: not patched)


@pytest.fixture
def unforced(monkeypatch):
    """Configs as a user writes them, without --epr-config's forced knobs: for the tests of how the
    plan resolves what the user leaves (under a forced run those knobs would be the user's)."""
    if _UNFORCED_INIT[0] is not None:
        from epr.config import RenderConfig
        monkeypatch.setattr(RenderConfig, "__init__", _UNFORCED_INIT[0])


_PYOPENCL_CTX = os.environ.get("PYOPENCL_CTX")  # as the run was started (configure replaces it)


def _device_specs(config) -> list[str]:
    raw = config.getoption("--epr-device") or _PYOPENCL_CTX or POCL
    return [s.strip() for s in raw.split(",") if s.strip()] or [POCL]


def pytest_generate_tests(metafunc):
    if "device_spec" in metafunc.fixturenames:
        specs = _device_specs(metafunc.config)
        metafunc.parametrize("device_spec", specs, ids=[f"dev={s[:24]}" for s in specs], scope="session")


def pytest_collection_modifyitems(items):
    for item in items:
        # `device_spec` alone too: a test that opens its own fresh Device on the spec is a device test
        if {"device", "device_spec"} & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.opencl)


@pytest.fixture(scope="session")
def device(device_spec):
    """The shared epr Device for one spec (programs build once per session per device)."""
    import epr.device
    from epr.errors import EprError

    try:
        return epr.device.default_device(device_spec)
    except EprError as e:
        pytest.skip(f"OpenCL device {device_spec!r} unavailable: {e}")


@functools.lru_cache(maxsize=None)
def _scene(name: str):
    import epr

    return epr.load_scene(str(SCENES / f"{name}.toml"))


@pytest.fixture(scope="session")
def load_test_scene():
    """load_test_scene("room") -> the parsed tests/scenes/room.toml (cached; do not mutate)."""
    return _scene


@pytest.fixture(scope="session")
def room_scene():
    return _scene("room")


@functools.lru_cache(maxsize=None)
def _reference(name: str, frame: int, object_index: int, res: int, near: float, cull: bool):
    import reference

    return reference.reference_cubemap(_scene(name), frame, object_index, res, near, cull)


@pytest.fixture(scope="session")
def reference_cube():
    """reference_cube(scene_name, frame, object_index, res, near, cull=True) -> RefCube (cached)."""
    def get(name, frame, object_index, res, near=0.0, cull=True):
        return _reference(name, int(frame), int(object_index), int(res), float(near), bool(cull))
    return get
