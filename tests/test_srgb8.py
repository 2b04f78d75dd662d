"""output.to_srgb8's float32 table gives the float64 formula's bytes: every float32 within a few
thousand ulps of each of the 255 steps (the steps located here from the inverse transfer function,
not from the table), the table's own thresholds and their neighbours, random bit patterns over all
2^32, random values in [0, 1], and the special values. The reference is this file's own float64
formula (IEC 61966-2-1 as epr encodes it: NaN 0, clipped to [0, 1], rounded half up).
(A sweep of every float32 pattern: bench/notes/host_profile/srgb8_sweep.py, run once: s12_b.md.)"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epr import output


def reference(x) -> np.ndarray:
    with np.errstate(invalid="ignore"):  # signalling NaNs widen with a warning
        x = np.asarray(x, np.float64)
        x = np.where(np.isnan(x), 0.0, x)  # nan: 0; +inf clips to 1, -inf to 0
        x = np.minimum(np.maximum(x, 0.0), 1.0)
        s = np.where(x <= 0.0031308, x * 12.92, 1.055 * x ** (1.0 / 2.4) - 0.055)
    return np.floor(s * 255.0 + 0.5).astype(np.uint8)


def floats(bits) -> np.ndarray:
    return np.asarray(bits, np.uint64).astype(np.uint32).view(np.float32)


def check(bits):
    x = floats(bits)
    got, want = output.to_srgb8(x), reference(x)
    bad = np.nonzero(got != want)[0]
    assert bad.size == 0, [(hex(int(x[i:i + 1].view(np.uint32)[0])), int(got[i]), int(want[i])) for i in bad[:5]]


def step_bits(k: int) -> int:
    """The float32 bit pattern nearest the linear value where the byte becomes k (the inverse
    transfer function at (k - 0.5) / 255, in float64)."""
    s = (k - 0.5) / 255.0
    x = s / 12.92 if s <= 0.04045 else ((s + 0.055) / 1.055) ** 2.4
    return int(np.array([x], np.float32).view(np.uint32)[0])


def test_every_float_near_each_step():
    half = 4096
    bits = np.concatenate([np.arange(step_bits(k) - half, step_bits(k) + half) for k in range(1, 256)])
    check(bits)
    # and the steps are where the reference says: each byte 1..255 is reached at its step
    x = floats([step_bits(k) for k in range(1, 256)])
    assert np.all(np.abs(reference(x).astype(int) - np.arange(1, 256)) <= 1)


def test_the_tables_thresholds_and_their_neighbours():
    output.to_srgb8(np.zeros(1, np.float32))  # builds the table
    table = output._srgb8_table
    thresholds = table.threshold[table.threshold != 0xFFFFFFFF].astype(np.int64)
    assert thresholds.size == 256  # the 255 steps in [0, 1] and the first NaN after +inf
    check(np.concatenate([thresholds + d for d in range(-64, 65)]))
    # at each threshold the byte changes (the table holds a real step, not a spare compare)
    below, at = floats(thresholds - 1), floats(thresholds)
    assert np.all(reference(below) != reference(at))


def test_random_bit_patterns_and_values():
    rng = np.random.default_rng(20261222)
    check(rng.integers(0, 1 << 32, 1 << 20, dtype=np.uint64))
    x = rng.random(1 << 20, dtype=np.float32)
    np.testing.assert_array_equal(output.to_srgb8(x), reference(x))
    x = (rng.random(1 << 18) * 2.0 - 0.5).astype(np.float32)  # beyond both ends
    np.testing.assert_array_equal(output.to_srgb8(x), reference(x))


def test_special_values():
    tiny = np.finfo(np.float32).tiny
    specials = np.array([np.nan, -np.nan, np.inf, -np.inf, 0.0, -0.0, 1e-45, -1e-45, tiny / 2, tiny,
                         np.nextafter(np.float32(1), np.float32(0)), 1.0, np.nextafter(np.float32(1), np.float32(2)),
                         np.finfo(np.float32).max, -np.finfo(np.float32).max, 0.0031308, 0.5], np.float32)
    got = output.to_srgb8(specials)
    np.testing.assert_array_equal(got, reference(specials))
    assert got[:6].tolist() == [0, 0, 255, 0, 0, 0]  # nan, -nan, +inf, -inf, 0, -0
    assert got[-1] == 188  # 0.5: sRGB, not a 2.2 gamma (186)
    # every NaN payload, quiet or signalling, either sign: 0
    nans = np.array([0x7F800001, 0x7FBFFFFF, 0x7FC00000, 0x7FFFFFFF, 0xFF800001, 0xFFC00000, 0xFFFFFFFF])
    assert output.to_srgb8(floats(nans)).tolist() == [0] * len(nans)
    check(np.arange(0, 1 << 16))  # the smallest denormals, and the first bucket
    check(np.arange(0x7F7F0000, 0x7F810000))  # the largest floats, +inf and the first NaNs


def test_images_keep_their_shape_and_views_are_read_right():
    rng = np.random.default_rng(3)
    rgba = rng.random((37, 53, 4), dtype=np.float32) * 1.2 - 0.1
    rgb = rgba[:, :, :3]  # not contiguous, as a frame's channels can be
    got = output.to_srgb8(rgb)
    assert got.shape == (37, 53, 3) and got.dtype == np.uint8
    np.testing.assert_array_equal(got, reference(rgb))
    # float64 images take the formula: the same bytes for values float32 holds exactly
    np.testing.assert_array_equal(output.to_srgb8(rgb.astype(np.float64)), got)
    np.testing.assert_array_equal(output.to_srgb8(rgb.astype(">f4")), got)  # other byte order: the formula


@pytest.mark.parametrize("value", [0.0031308, 0.04045, 0.5, math.pi / 4])
def test_formula_and_table_agree_with_python_math(value):
    # one value through Python's own float arithmetic, sharing nothing with numpy
    x = float(np.float32(value))
    s = 12.92 * x if x <= 0.0031308 else 1.055 * math.pow(x, 1 / 2.4) - 0.055
    want = math.floor(s * 255.0 + 0.5)
    assert output.to_srgb8(np.array([value], np.float32))[0] == want
