"""Cross-implementation agreement: PoCL and Intel's OpenCL CPU runtime render the same image and
cube-map bits, per technique.

Why it can be exact: every kernel is built with FP_CONTRACT OFF (no fused multiply-adds, whatever
the compiler would fuse); fabs, fmin, fmax, floor, ceil, rint are exact in OpenCL C; sqrt is clang's
__builtin_sqrtf on both (an LLVM intrinsic: IEEE, correctly rounded), or on a device without it the
OpenCL sqrt, correctly rounded on both of these; integers and atomics are exact and the texel rule
(nearest distance, then the smaller payload) makes the result independent of thread order.
What could differ is single-precision division: OpenCL allows 2.5 ulp without
-cl-fp32-correctly-rounded-divide-sqrt, and Intel's runtime does not claim correctly rounded
division (CL_FP_CORRECTLY_ROUNDED_DIVIDE_SQRT unset). Measured, its divisions agree with PoCL's
IEEE ones on every texel and pixel of these scenes, so the test asks for the same bits; a
difference fails it and names the technique, the buffer and how many texels differ.

Runs when both implementations are present (the `portability` extra; tests/conftest.py registers
Intel's runtime), else is skipped with the reason.
"""

from __future__ import annotations

import numpy as np
import pytest

import epr
import epr.device

POCL = "portable computing language"
INTEL = "Intel(R) OpenCL"


def _available(spec):
    try:
        return epr.device.default_device(spec)
    except epr.EprError:
        return None


@pytest.fixture(scope="module")
def pair():
    pocl, intel = _available(POCL), _available(INTEL)
    if pocl is None or intel is None or intel.caps.platform != INTEL:
        pytest.skip("needs both PoCL and Intel's OpenCL CPU runtime (pip install -e '.[portability]')")
    return pocl, intel


def _differ(a: np.ndarray, b: np.ndarray) -> str:
    n = int((a != b).sum())
    if not n:
        return ""
    if a.dtype == np.uint64:
        da, db = (a >> np.uint64(32)).astype(np.int64), (b >> np.uint64(32)).astype(np.int64)
        return f"{n} of {a.size} texels differ (distance up to {int(np.abs(da - db).max())} ulp)"
    return f"{n} of {a.size} values differ (up to {float(np.abs(a - b).max()):.3g})"


@pytest.mark.parametrize("technique", ["mvr", "vir", "epr"])
@pytest.mark.parametrize("scene_name,res,size", [("room", 64, (160, 120)), ("mirrored", 32, (96, 72))])
def test_pocl_and_intel_render_the_same_bits(pair, load_test_scene, technique, scene_name, res, size):
    scene = load_test_scene(scene_name)
    frames = []
    for dev in pair:
        r = epr.Renderer(scene, technique=technique, cube_res=res, device=dev, size=size)
        frames.append(r.render(1, read_cubemaps=True))
    a, b = frames
    problems = [f"image: {d}" for d in [_differ(a.image, b.image)] if d]
    for k, (ca, cb) in enumerate(zip(a.cubemaps, b.cubemaps)):
        d = _differ(ca, cb)
        if d:
            problems.append(f"cube map {k}: {d}")
    assert len(a.cubemaps) == len(b.cubemaps) and any(c.size for c in a.cubemaps)
    assert not problems, f"{technique} on {scene_name}, PoCL vs Intel: " + "; ".join(problems)


def test_adaptive_epr_agrees(pair, load_test_scene):
    """The adaptive path (per-mirror resolutions, LOD per map, read mask) on both."""
    scene = load_test_scene("room")
    frames = [epr.Renderer(scene, technique="epr", adaptive=True, max_cube_res=64, device=d, size=(160, 120)).render(2)
              for d in pair]
    assert frames[0].stats["cube_res"] == frames[1].stats["cube_res"]
    np.testing.assert_array_equal(frames[0].image, frames[1].image)
