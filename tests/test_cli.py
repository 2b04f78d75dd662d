"""The `epr` command line and the files it writes (epr.cli, epr.output).

Renders are tiny (64x48 pixels, 16-texel cube maps) so the whole file runs in seconds; every
bad input must give one `epr: error:` line naming the file or option, exit status 2, no
traceback, and no file written.
"""

from __future__ import annotations

import importlib.resources
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import epr
from epr import cli, output
from epr.errors import DeviceError, InputError

FAST = ["--size", "64x48", "--cube-res", "16"]


# --------------------------------------------------------------------------------------------
# fixtures and helpers
# --------------------------------------------------------------------------------------------

def _shipped_default() -> bool:
    try:
        return (importlib.resources.files("epr.scenes") / "default.toml").is_file()
    except ModuleNotFoundError:
        return False


@pytest.fixture
def scene(tmp_path):
    """The scene argument: the shipped default scene (a copied fallback while it is missing)."""
    if _shipped_default():
        return "default"
    fallback = Path("/tmp/t/s.toml")
    if not fallback.is_file():
        pytest.skip("no shipped default scene and no fallback scene")
    dst = tmp_path / "scene_in" / "s.toml"
    dst.parent.mkdir()
    shutil.copy(fallback, dst)
    return str(dst)


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch, pytestconfig):
    # default output paths (out/...) land in the test's directory, never in the repository
    monkeypatch.chdir(tmp_path)
    # the command's default device is the device under test (PoCL unless --epr-device says
    # otherwise), not whatever else this machine's OpenCL lists first
    monkeypatch.setenv("PYOPENCL_CTX", device_under_test(pytestconfig))
    # progress lines (phases past a second, which a loaded machine makes of anything) are not
    # what these tests read: stderr holds the error alone (tests/test_cli_edges.py tests progress)
    from epr import progress
    monkeypatch.setattr(progress, "DELAY", 3600.0)


def device_under_test(pytestconfig) -> str:
    from conftest import _device_specs
    return _device_specs(pytestconfig)[0]


def run(capsys, *argv):
    rc = cli.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def read_image(path):
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    spec = inp.spec()
    pixels = inp.read_image()
    fmt = str(spec.format)
    inp.close()
    return spec.width, spec.height, spec.nchannels, fmt, np.asarray(pixels)


def tree(root) -> set[str]:
    """Every file and directory under root, relative to it."""
    root = Path(root)
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def no_temp_files(root) -> bool:
    return not any(".tmp-" in p or ".epr-probe-" in p for p in tree(root))


# --------------------------------------------------------------------------------------------
# renders that work
# --------------------------------------------------------------------------------------------

def test_render_png_and_stats(capsys, tmp_path, scene):
    out, stats = tmp_path / "img" / "f.png", tmp_path / "s.json"
    rc, so, se = run(capsys, "render", scene, *FAST, "--out", out, "--stats", stats)
    assert rc == 0, se
    w, h, c, fmt, px = read_image(out)
    assert (w, h, c, fmt) == (64, 48, 3, "uint8")
    assert px.max() > 0  # not a black frame
    doc = json.loads(stats.read_text())
    assert set(doc) >= {"scene", "config", "device", "frames"}
    assert doc["config"]["technique"] == "mvr" and doc["config"]["cube_res"] == 16
    assert doc["config"]["size"] == [64, 48]
    assert len(doc["frames"]) == 1 and doc["frames"][0]["frame"] == 0
    assert doc["frames"][0]["total_ms"] > 0 and "points" in doc["frames"][0]
    # the one-line summary names the frames, technique, device and output
    lines = so.strip().splitlines()
    assert len(lines) == 1 and "1 frame" in lines[0] and "mvr" in lines[0] and str(out) in lines[0]
    assert "ms/frame" in lines[0]
    assert no_temp_files(tmp_path)


def test_sequence_writes_one_file_per_frame(capsys, tmp_path, scene):
    stats = tmp_path / "seq.json"
    rc, so, se = run(capsys, "render", scene, *FAST, "--frames", "3", "--stats", stats, "--quiet")
    assert rc == 0, se
    assert so == ""  # --quiet: no summary; stderr is not a tty, so no progress bar either
    assert sorted(os.listdir(tmp_path / "out")) == [".epr", "frame_0000.png", "frame_0001.png", "frame_0002.png"]
    # each frame's stats sidecar, which --resume checks
    assert sorted(os.listdir(tmp_path / "out" / ".epr")) == [f"frame_000{i}.png.json" for i in range(3)]
    doc = json.loads(stats.read_text())
    assert [f["frame"] for f in doc["frames"]] == [0, 1, 2]
    assert no_temp_files(tmp_path)


def test_frame_range_and_pattern(capsys, tmp_path, scene):
    rc, _, se = run(capsys, "render", scene, *FAST, "--frames", "5:7", "--out", tmp_path / "r" / "x%03d.jpg", "-q")
    assert rc == 0, se
    assert sorted(os.listdir(tmp_path / "r")) == [".epr", "x005.jpg", "x006.jpg"]


def test_dump_cubemaps_one_image_per_reflector(capsys, tmp_path, scene):
    n_refl = len(epr.load_scene(scene).reflectors)
    assert n_refl >= 1
    rc, _, se = run(capsys, "render", scene, *FAST, "--out", tmp_path / "f.png", "--dump-cubemaps",
                    tmp_path / "cubes", "-q")
    assert rc == 0, se
    files = sorted(os.listdir(tmp_path / "cubes"))
    assert len(files) == n_refl and all(f.startswith("cube_0000_") and f.endswith(".png") for f in files)
    w, h, c, fmt, _ = read_image(tmp_path / "cubes" / files[0])
    assert (w, h, c, fmt) == (4 * 16, 3 * 16, 3, "uint8")


def test_exr_is_linear_float_and_png_is_its_srgb_encoding(capsys, tmp_path, scene):
    rc, _, se = run(capsys, "render", scene, *FAST, "--out", tmp_path / "f.exr", "-q")
    assert rc == 0, se
    rc, _, se = run(capsys, "render", scene, *FAST, "--out", tmp_path / "f.png", "-q")
    assert rc == 0, se
    w, h, c, fmt, lin = read_image(tmp_path / "f.exr")
    assert (w, h, c) == (64, 48, 3) and fmt in ("float", "half")
    _, _, _, _, srgb = read_image(tmp_path / "f.png")
    diff = np.abs(output.to_srgb8(lin).astype(int) - (srgb * 255).round().astype(int))
    assert diff.max() <= 1


@pytest.mark.parametrize("technique", ["mvr", "vir", "epr"])
def test_every_technique_adaptive(capsys, tmp_path, scene, technique):
    from epr.techniques import TECHNIQUES
    if technique not in TECHNIQUES:
        pytest.skip(f"technique {technique} is not registered yet")
    stats = tmp_path / "s.json"
    rc, _, se = run(capsys, "render", scene, *FAST, "--technique", technique, "--adaptive",
                    "--max-cube-res", "32", "--out", tmp_path / "f.png", "--stats", stats, "-q")
    assert rc == 0, se
    frame = json.loads(stats.read_text())["frames"][0]
    assert frame["technique"] == technique and all(r <= 32 for r in frame["cube_res"])


def test_devices_lists_and_marks_default(capsys):
    rc, so, se = run(capsys, "devices")
    assert rc == 0, se
    lines = [line for line in so.splitlines() if line.strip()]  # not strip(): an unmarked first line starts with "  "
    assert lines and sum(line.startswith("*") for line in lines) == 1
    specs = [s for s, _ in epr.device.list_devices()]
    assert all(any(f" {s} " in line for line in lines) for s in specs)
    assert "64-bit atomics" in so


def test_bench_hook(capsys, monkeypatch):
    import importlib.metadata
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda **kw: [])  # no package provides `epr bench`
    rc, _, se = run(capsys, "bench", "anything", "--iters", "3")
    assert rc == 2 and se.startswith("epr: error: bench:") and "not installed" in se


def test_help_exits_zero(capsys):
    rc, so, _ = run(capsys, "render", "--help")
    assert rc == 0 and "--technique" in so and "--dump-cubemaps" in so


# --------------------------------------------------------------------------------------------
# bad input: one line, status 2, no traceback, nothing written
# --------------------------------------------------------------------------------------------

BOX = '[[object]]\nname = "box"\ngenerator = "box"\nparams = { extents = [1.0, 1.0, 1.0] }\n'


def _bad_files(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    (d / "malformed.toml").write_text("[camera\nfov = 60\n")
    (d / "unknown_key.toml").write_text(BOX + "colour = [1.0, 0.0, 0.0]\n")
    (d / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    (d / "nan_mesh.toml").write_text('[[object]]\nname = "n"\nmesh = "nan.obj"\n')
    (d / "empty.obj").write_text("")
    (d / "empty_mesh.toml").write_text('[[object]]\nname = "e"\nmesh = "empty.obj"\n')
    (d / "not_a_dir").write_text("a file")
    return d


# (case id, argv after "render" with {in}/{scene} placeholders, text the message must contain)
BAD = [
    ("missing_scene", ["{in}/nope.toml"], "nope.toml"),
    ("malformed_toml", ["{in}/malformed.toml"], "malformed.toml"),
    ("unknown_key", ["{in}/unknown_key.toml"], "colour"),
    ("nan_vertex", ["{in}/nan_mesh.toml"], "nan.obj"),
    ("empty_mesh", ["{in}/empty_mesh.toml"], "empty.obj"),
    ("unknown_technique", ["{scene}", "--technique", "photonmap"], "--technique"),
    ("unknown_device", ["{scene}", "--device", "no-such-device-xyz"], "--device"),
    ("size_zero", ["{scene}", "--size", "0x10"], "--size"),
    ("size_garbage", ["{scene}", "--size", "abc"], "--size"),
    ("frames_zero", ["{scene}", "--frames", "0"], "--frames"),
    ("frames_empty_range", ["{scene}", "--frames", "4:2"], "--frames"),
    ("frames_garbage", ["{scene}", "--frames", "1-3"], "--frames"),
    ("cube_res_negative", ["{scene}", "--cube-res", "-1"], "--cube-res"),
    ("cube_res_not_int", ["{scene}", "--cube-res", "big"], "--cube-res"),
    ("density_zero", ["{scene}", "--density-scale", "0"], "--density-scale"),
    ("min_over_max", ["{scene}", "--min-cube-res", "64", "--max-cube-res", "32"], "--min-cube-res"),
    ("atomics", ["{scene}", "--atomics", "128"], "--atomics"),
    ("direct_centers_negative", ["{scene}", "--direct-centers", "-1"], "--direct-centers"),
    ("direct_centers_too_many", ["{scene}", "--direct-centers", "100663297"], "--direct-centers"),
    ("out_under_a_file", ["{scene}", "--out", "{in}/not_a_dir/f.png"], "--out"),
    ("out_unknown_ext", ["{scene}", "--out", "{tmp}/o/f.bmp"], "--out"),
    ("out_is_dir", ["{scene}", "--out", "{in}"], "--out"),
    ("sequence_without_pattern", ["{scene}", "--frames", "2", "--out", "{tmp}/o/f.png"], "%04d"),
    ("stats_under_a_file", ["{scene}", "--stats", "{in}/not_a_dir/s.json"], "--stats"),
    ("cubes_dir_is_a_file", ["{scene}", "--dump-cubemaps", "{in}/not_a_dir"], "--dump-cubemaps"),
    ("unknown_option", ["{scene}", "--frobnicate"], "--frobnicate"),
]


@pytest.mark.parametrize("argv,expect", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input(capsys, tmp_path, scene, argv, expect):
    d = _bad_files(tmp_path)
    argv = [a.format(**{"in": d, "scene": scene, "tmp": tmp_path}) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "o" / "f.png")]
    before = tree(tmp_path)
    rc, so, se = run(capsys, "render", *FAST, *argv)
    assert rc == 2
    lines = se.splitlines()
    assert len(lines) == 1, se
    assert lines[0].startswith("epr: error: ") and expect in lines[0], lines[0]
    assert "Traceback" not in se
    assert tree(tmp_path) == before  # nothing written, no directory made


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root can write anywhere")
def test_out_in_read_only_directory(capsys, tmp_path, scene):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        rc, _, se = run(capsys, "render", scene, *FAST, "--out", ro / "f.png")
        assert rc == 2 and "--out" in se and "Traceback" not in se
        assert os.listdir(ro) == []
    finally:
        ro.chmod(0o700)


def test_out_not_writable_by_permissions(capsys, tmp_path, scene, monkeypatch):
    # what a non-root user sees in a read-only directory (os.access is what the check asks)
    monkeypatch.setattr(output.os, "access", lambda path, mode: False)
    rc, _, se = run(capsys, "render", scene, *FAST, "--out", tmp_path / "o" / "f.png")
    assert rc == 2 and se.startswith("epr: error: --out:") and "not writable" in se
    assert not (tmp_path / "o").exists()


def test_bad_pyopencl_ctx(capsys, tmp_path, scene, monkeypatch):
    monkeypatch.setenv("PYOPENCL_CTX", "no-such-device-xyz")
    rc, _, se = run(capsys, "render", scene, *FAST, "--out", tmp_path / "f.png")
    assert rc == 2 and se.startswith("epr: error: PYOPENCL_CTX:") and "Traceback" not in se
    assert not (tmp_path / "f.png").exists()


def test_device_error_exits_1(capsys, tmp_path, scene, monkeypatch):
    import epr.renderer

    def broken(*a, **k):
        raise DeviceError("building kernels/raster.cl failed:\nerror: something")
    monkeypatch.setattr(epr.renderer, "Renderer", broken)
    rc, _, se = run(capsys, "render", scene, *FAST, "--out", tmp_path / "f.png")
    assert rc == 1 and se.startswith("epr: error: building kernels/raster.cl") and "Traceback" not in se
    assert not (tmp_path / "f.png").exists()


def test_unexpected_exception_is_not_swallowed(tmp_path, scene, monkeypatch):
    import epr.renderer

    def buggy(*a, **k):
        raise ZeroDivisionError("a bug")
    monkeypatch.setattr(epr.renderer, "Renderer", buggy)
    with pytest.raises(ZeroDivisionError):
        cli.main(["render", scene, *FAST, "--out", str(tmp_path / "f.png")])


# --------------------------------------------------------------------------------------------
# the real `epr` script, in a subprocess
# --------------------------------------------------------------------------------------------

def _epr_command():
    script = Path(sys.executable).with_name("epr")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "epr.cli"]


def test_script_render_and_bad_input(tmp_path, scene):
    env = dict(os.environ)  # PYOPENCL_CTX: the device under test (the autouse fixture)
    ok = subprocess.run([*_epr_command(), "render", scene, *FAST, "--out", str(tmp_path / "a.png"), "-q"],
                        capture_output=True, text=True, env=env, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert read_image(tmp_path / "a.png")[:2] == (64, 48)
    bad = subprocess.run([*_epr_command(), "render", str(tmp_path / "missing.toml"), *FAST,
                          "--out", str(tmp_path / "b.png")], capture_output=True, text=True, env=env, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [bad.stderr.strip()]
    assert bad.stderr.startswith("epr: error: ") and "missing.toml" in bad.stderr
    assert "Traceback" not in bad.stderr and not (tmp_path / "b.png").exists()


# --------------------------------------------------------------------------------------------
# epr.output on its own
# --------------------------------------------------------------------------------------------

def test_srgb_transfer_function():
    x = np.array([0.0, 0.0031308, 0.18, 0.5, 1.0, 2.0, -1.0, np.nan])
    want = np.array([0.0, 0.0404500, 0.4613561, 0.7353570, 1.0, 1.0, 0.0, 0.0])
    np.testing.assert_allclose(output.linear_to_srgb(x), want, atol=2e-7)
    np.testing.assert_allclose(output.srgb_to_linear(output.linear_to_srgb(x[:5])), x[:5], atol=1e-12)
    assert output.to_srgb8(np.array([0.5])).tolist() == [188]  # 2.2 gamma would give 186


def test_frame_paths():
    assert output.frame_path("out/f_%04d.png", 7) == "out/f_0007.png"
    assert output.frame_path("f%d.exr", 12) == "f12.exr"
    assert output.frame_path("100%%_%03d.png", 5) == "100%_005.png"
    assert output.frame_path("one.png", 3) == "one.png"
    assert output.frame_paths("one.png", [4]) == ["one.png"]
    with pytest.raises(InputError, match="%04d"):
        output.frame_paths("one.png", [0, 1])
    with pytest.raises(InputError, match="one frame-number field"):
        output.frame_path("a%04d_%04d.png", 1)
    with pytest.raises(InputError, match="'%'"):
        output.frame_path("a%s.png", 1)


def test_write_image_unknown_extension_names_path(tmp_path):
    p = tmp_path / "x.bmp"
    with pytest.raises(InputError) as e:
        output.write_image(p, np.zeros((2, 2, 3), np.float32))
    assert e.value.source == str(p) and not p.exists()


def test_write_image_creates_parents_and_replaces_atomically(tmp_path, monkeypatch):
    p = tmp_path / "a" / "b" / "x.png"
    output.write_image(p, np.full((4, 5, 3), 0.5, np.float32))
    assert read_image(p)[:4] == (5, 4, 3, "uint8")
    first = p.read_bytes()

    def fail(src, dst):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(output.os, "replace", fail)
    with pytest.raises(InputError, match="No space left"):
        output.write_image(p, np.zeros((4, 5, 3), np.float32))
    assert p.read_bytes() == first  # the old file is intact
    assert os.listdir(p.parent) == ["x.png"]  # and no temporary file is left


def test_write_json_atomic_and_plain(tmp_path):
    p = tmp_path / "s.json"
    output.write_json(p, {"a": np.float32(1.5), "b": np.arange(3), "c": float("nan"), "d": np.int64(2)})
    assert json.loads(p.read_text()) == {"a": 1.5, "b": [0, 1, 2], "c": None, "d": 2}
    assert os.listdir(tmp_path) == ["s.json"]


def test_cubemap_cross_marks_empty_texels():
    res = 2
    words = np.full((6, res, res), epr.cubemap.EMPTY, np.uint64)
    words[0] = epr.encode(np.full((res, res), 1.0, np.float32), np.full((res, res, 4), 255, np.uint8))
    img = output.cubemap_cross_image(words)
    assert img.shape == (3 * res, 4 * res, 3)
    np.testing.assert_array_equal(img[res, 2 * res], [1, 1, 1])          # +X: written white
    np.testing.assert_array_equal(img[res, 0], [1, 0, 1])                # -X: empty -> magenta
    np.testing.assert_array_equal(img[0, 0], [0, 0, 0])                  # unused cell
