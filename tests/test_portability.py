"""Portability: the device layer's probes and the portable paths they choose, the automatic device
choice (never a simulator unless named), build failures as DeviceErrors, warning-free kernels.

These run on every device the suite runs on (`--epr-device`); the Oclgrind suite is
tests/test_oclgrind.py and the PoCL-vs-Intel agreement tests/test_portability_agreement.py.
"""

from __future__ import annotations

import itertools
import re
import uuid

import numpy as np
import pyopencl as cl
import pytest

import epr
import epr.device
from epr.config import RenderConfig
from epr.plan import KernelPlan, capability_options
from epr.tuning import DIRECT_ALL
from epr.device import Features, capabilities, kernel_dir

# ---- automatic choice -------------------------------------------------------------------------


class _FakePlatform:
    def __init__(self, name):
        self.name = name


class _FakeDevice:
    def __init__(self, name, platform, type_):
        self.name, self.platform, self.type = name, _FakePlatform(platform), type_


ALL_TYPES = cl.device_type.CPU | cl.device_type.GPU | cl.device_type.ACCELERATOR | cl.device_type.DEFAULT


@pytest.fixture
def fake_devices(monkeypatch):
    monkeypatch.delenv("PYOPENCL_CTX", raising=False)

    def install(*devs):
        listed = [(f"{i}:0", d) for i, d in enumerate(devs)]
        monkeypatch.setattr(epr.device, "list_devices", lambda: listed)
        return [d for _, d in listed]
    return install


def test_oclgrind_claiming_to_be_a_gpu_is_not_chosen_automatically(fake_devices):
    grind, pocl = fake_devices(_FakeDevice("Oclgrind Simulator", "Oclgrind", ALL_TYPES),
                               _FakeDevice("pthread-AMD EPYC", "Portable Computing Language", cl.device_type.CPU))
    assert epr.device._is_simulator(grind) and not epr.device._is_simulator(pocl)
    assert epr.device._pick(None) is pocl


def test_fpga_emulator_is_not_chosen_automatically(fake_devices):
    emu, intel = fake_devices(
        _FakeDevice("Intel(R) FPGA Emulation Device", "Intel(R) FPGA Emulation Platform for OpenCL(TM)",
                    cl.device_type.ACCELERATOR),
        _FakeDevice("AMD EPYC", "Intel(R) OpenCL", cl.device_type.CPU))
    assert epr.device._pick(None) is intel


def test_a_real_gpu_still_wins_over_pocl(fake_devices):
    grind, pocl, gpu = fake_devices(_FakeDevice("Oclgrind Simulator", "Oclgrind", ALL_TYPES),
                                    _FakeDevice("pthread", "Portable Computing Language", cl.device_type.CPU),
                                    _FakeDevice("Some GPU", "Vendor", cl.device_type.GPU))
    assert epr.device._pick(None) is gpu


def test_a_simulator_is_taken_when_named(fake_devices, monkeypatch):
    grind, pocl = fake_devices(_FakeDevice("Oclgrind Simulator", "Oclgrind", ALL_TYPES),
                               _FakeDevice("pthread", "Portable Computing Language", cl.device_type.CPU))
    assert epr.device._pick("oclgrind") is grind
    assert epr.device._pick("0:0") is grind
    monkeypatch.setenv("PYOPENCL_CTX", "Oclgrind")
    assert epr.device._pick(None) is grind


def test_only_simulators_is_a_device_error_that_says_how_to_name_one(fake_devices):
    fake_devices(_FakeDevice("Oclgrind Simulator", "Oclgrind", ALL_TYPES))
    with pytest.raises(epr.DeviceError) as e:
        epr.device._pick(None)
    assert "Oclgrind" in str(e.value) and "--device" in str(e.value)


def test_the_default_device_is_no_simulator(monkeypatch):
    monkeypatch.delenv("PYOPENCL_CTX", raising=False)
    dev = epr.device._pick(None)
    assert not epr.device._is_simulator(dev)
    assert not capabilities(dev).simulator


# ---- probes and portable paths ------------------------------------------------------------------


def test_features_are_probed_and_every_build_carries_them(device):
    f = device.features
    assert isinstance(f, Features)
    assert f.opencl_c >= 100 and f.compiler
    opts = capability_options(f)
    for name in ("EPR_CLANG_MATH", "EPR_CLANG_VECTORS", "EPR_CLANG_CAS", "EPR_HAVE_CTZ", "EPR_ALWAYS_INLINE",
                 "EPR_VEC_LEN_HINT"):
        assert sum(o.startswith(f"-D{name}=") for o in opts) == 1
    assert ("-cl-opt-disable" in opts) == (not f.optimized)
    # Intel's per-kernel vector length only where the device declares it (no other compiler knows it)
    assert not f.vec_len_hint or "cl_intel_vec_len_hint" in device.device.extensions.split()
    # the probe is cached per (platform, device, driver): a second Device does not probe again
    again = epr.device.open_device(ctx=device.ctx)
    assert again.features is f


def _header_kernel(device, body: str, **features):
    """A program including epr.h with `body`, built with the device's features, those named
    replaced (e.g. ctz=False), and a unique define so neither pyopencl's nor the driver's cache
    answers."""
    import dataclasses
    src = '#include "epr.h"\n' + body
    f = dataclasses.replace(device.features, **features)
    opts = [f"-I{kernel_dir()}", *capability_options(f), f"-DEPR_TEST_NONCE={uuid.uuid4().int % 10**9}"]
    return cl.Program(device.ctx, src).build(options=opts)


CTZ_KERNEL = """
kernel void ctz_all(global const uint *x, global uint *out, uint n)
{
    uint i = get_global_id(0);
    if (i < n)
        out[i] = (uint)epr_ctz(x[i]);
}
"""


def _numpy_ctz(x: np.ndarray) -> np.ndarray:
    out = np.full(x.shape, 32, np.uint32)
    for b in range(31, -1, -1):
        out[(x >> np.uint32(b)) & np.uint32(1) == 1] = b
    return out


@pytest.mark.parametrize("have_ctz", [0, 1])
def test_ctz_fallback_counts_trailing_zeros(device, have_ctz):
    if have_ctz and not device.features.ctz:
        pytest.skip("this device's compiler has no ctz at its default OpenCL C version")
    rng = np.random.default_rng(3)
    x = np.concatenate([np.uint32(1) << np.arange(32, dtype=np.uint32), np.array([0, 0xffffffff, 0x80000001], np.uint32),
                        rng.integers(0, 2**32, 4096, dtype=np.uint64).astype(np.uint32)])
    prog = _header_kernel(device, CTZ_KERNEL, ctz=bool(have_ctz))
    mf = cl.mem_flags
    xb = cl.Buffer(device.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=x)
    ob = cl.Buffer(device.ctx, mf.WRITE_ONLY, x.nbytes)
    prog.ctz_all(device.queue, (len(x),), None, xb, ob, np.uint32(len(x)))
    out = np.empty_like(x)
    cl.enqueue_copy(device.queue, out, ob)
    np.testing.assert_array_equal(out, _numpy_ctz(x))


MATH_KERNEL = """
kernel void primitives(global const float *x, global const float *y, global uint *out, uint n)
{
    uint i = get_global_id(0);
    if (i >= n)
        return;
    float a = x[i], b = y[i];
    global uint *o = out + 7 * i;
    o[0] = as_uint(epr_sqrt(epr_fabs(a))); o[1] = as_uint(epr_fabs(a)); o[2] = as_uint(epr_fmin(a, b));
    o[3] = as_uint(epr_fmax(a, b)); o[4] = as_uint(epr_floor(a)); o[5] = as_uint(epr_ceil(a)); o[6] = as_uint(epr_rint(a));
}
"""


def _primitives(device, clang_math: int, x, y):
    prog = _header_kernel(device, MATH_KERNEL, clang_math=bool(clang_math))
    mf = cl.mem_flags
    xb = cl.Buffer(device.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=x)
    yb = cl.Buffer(device.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=y)
    ob = cl.Buffer(device.ctx, mf.WRITE_ONLY, 7 * x.nbytes)
    prog.primitives(device.queue, (len(x),), None, xb, yb, ob, np.uint32(len(x)))
    out = np.empty((len(x), 7), np.uint32)
    cl.enqueue_copy(device.queue, out, ob)
    return out


def _math_inputs():
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.standard_normal(20000).astype(np.float32) * np.float32(1e3),
                        rng.uniform(-4, 4, 20000).astype(np.float32),
                        np.array([0.5, 1.5, 2.5, -0.5, -2.5, 0.0, -0.0, 1e-40, 3e38, np.inf, -np.inf], np.float32)])
    y = np.roll(x, 7)
    return x, y


def test_portable_math_path_is_exact(device):
    """EPR_CLANG_MATH=0 (the OpenCL builtins) gives the same bits as IEEE: fabs, fmin, fmax, floor,
    ceil and rint are exact in OpenCL C; sqrt is checked against a correctly rounded one where the
    device claims correctly rounded sqrt, else within OpenCL's 3 ulp."""
    x, y = _math_inputs()
    got = _primitives(device, 0, x, y).view(np.float32)
    with np.errstate(invalid="ignore"):
        want = np.stack([np.sqrt(np.abs(x)), np.abs(x), np.fmin(x, y), np.fmax(x, y), np.floor(x), np.ceil(x),
                         np.rint(x)], axis=1).astype(np.float32)
    np.testing.assert_array_equal(got[:, 1:].view(np.uint32), want[:, 1:].view(np.uint32))
    ulp = np.abs(got[:, 0].view(np.int32).astype(np.int64) - want[:, 0].view(np.int32).astype(np.int64))
    assert ulp.max() <= 3


def test_clang_math_and_portable_math_agree(device):
    if not device.features.clang_math:
        pytest.skip("this device's compiler cannot run clang's math builtins (the portable path is the only one)")
    x, y = _math_inputs()
    a, b = _primitives(device, 1, x, y), _primitives(device, 0, x, y)
    # everything but sqrt exactly; sqrt where the driver's is correctly rounded (reported, not assumed)
    np.testing.assert_array_equal(a[:, 1:], b[:, 1:])
    sqrt_differs = int((a[:, 0] != b[:, 0]).sum())
    ulp = np.abs(a[:, 0].view(np.int32).astype(np.int64) - b[:, 0].view(np.int32).astype(np.int64))
    assert ulp.max() <= 3, f"{sqrt_differs} sqrt results differ by up to {ulp.max()} ulp"


PORTABLE = ("clang_math", "clang_cas", "ctz", "always_inline")


def test_every_technique_renders_the_same_on_the_portable_paths(device, room_scene):
    """Every probe's portable path at once (what Oclgrind gets; Intel's runtime gets the ctz one)
    renders the same image and cube-map bits as the device's own choice: the OpenCL builtins for
    clang's give the same IEEE results (sqrt: where the driver rounds it correctly, as PoCL and
    Intel's runtime do), popcount counts as ctz does, atom_cmpxchg swaps as the clang builtin."""
    import dataclasses
    have = [f for f in PORTABLE if getattr(device.features, f)]
    if not have:
        pytest.skip("this device already takes every portable path")
    forced = epr.device.Device(ctx=device.ctx, queue=device.queue, caps=device.caps,
                               features=dataclasses.replace(device.features, **{f: False for f in have}))
    for tech in ("mvr", "vir", "epr"):
        frames = []
        for dev in (device, forced):
            r = epr.Renderer(room_scene, technique=tech, cube_res=16, device=dev, size=(32, 24))
            frames.append(r.render(1, read_cubemaps=True))
        a, b = frames
        np.testing.assert_array_equal(a.image, b.image, err_msg=f"{tech}: image ({', '.join(have)} portable)")
        assert len(a.cubemaps) == len(b.cubemaps) > 0
        for ca, cb in zip(a.cubemaps, b.cubemaps):
            np.testing.assert_array_equal(ca, cb, err_msg=f"{tech}: cube map ({', '.join(have)} portable)")


# ---- build failures and logs -------------------------------------------------------------------


def test_build_error_names_file_device_options_and_first_error(device):
    with pytest.raises(epr.DeviceError) as e:
        device.program("shade.cl", ("-DEPR_ATOMICS64=1+",))  # `#if 1+` is a preprocessor error
    first = str(e.value).splitlines()[0]
    assert "kernels/shade.cl" in first and device.caps.name in first and "error" in first.lower()
    assert "-DEPR_ATOMICS64=1+" in str(e.value)
    assert not isinstance(e.value, AttributeError)


def test_missing_kernel_is_a_device_error(device):
    with pytest.raises(epr.DeviceError) as e:
        device.kernel("shade.cl", "no_such_kernel")
    assert "no_such_kernel" in str(e.value) and "kernels/shade.cl" in str(e.value)


def _technique_builds(device):
    """(file, options) of every kernel file under each technique's plan on `device` with the knobs
    that change which code compiles (lanes, atomics fallback, inline math)."""
    out = []
    for tech, lanes, atomics, inline in itertools.product(("mvr", "vir", "epr"), (1, 8), ("64", "fallback"), (True, False)):
        if (lanes == 8 and not inline) or (atomics == "fallback" and (lanes == 1 or not inline)):
            continue  # lanes need the inline math; the fallback changes only the texel writes
        if atomics == "64" and not device.caps.int64_atomics:
            continue
        cfg = RenderConfig(technique=tech, direct_centers=DIRECT_ALL if tech == "epr" else 64, splat_lanes=lanes,
                           raster_lanes=lanes, atomics=atomics, inline_math=inline)
        plan = KernelPlan.resolve(cfg, device)
        for p in plan.passes:
            if tech == "mvr":
                builds = [(f"{family}.cl", family) for family in ("shade", "raster", "composite", "cubemap")]
            else:
                builds = [(f"points_{tech}{'_lanes8' if lanes == 8 else ''}.cl", "points")]
            for filename, family in builds:
                out.append((filename, plan.options(family, p)))
    out.append(("lod.cl", ()))
    out.append(("bench.cl", ()))
    return sorted(set(out))


def test_kernels_build_without_warnings(device):
    """Every kernel file compiles without a compiler warning under the option sets that change
    which code compiles. Built fresh (a unique define defeats both caches) and unoptimized (the
    warnings are the front end's; the optimizer adds none and costs most of the time)."""
    bad = []
    for filename, opts in _technique_builds(device):
        nonce = f"-DEPR_TEST_NONCE={uuid.uuid4().int % 10**9}"
        device.program(filename, (*opts, nonce, "-cl-opt-disable"))
        text = device.build_logs.get((filename, (*opts, nonce, "-cl-opt-disable")), "")
        warns = [ln for ln in text.splitlines() if re.search(r"\bwarnings?\b", ln, re.I)]
        if warns:
            bad.append(f"kernels/{filename} {' '.join(opts)}: {warns[0]}")
    assert not bad, "\n".join(bad)


def test_a_successful_build_prints_nothing(device, capfd):
    nonce = f"-DEPR_TEST_NONCE={uuid.uuid4().int % 10**9}"
    device.program("cubemap.cl", (nonce,))
    out, err = capfd.readouterr()
    assert out == "" and err == ""
