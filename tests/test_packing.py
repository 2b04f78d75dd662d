"""The packed texel word and the GL cube-face convention (host, and epr.h on the device)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import epr
import reference as ref
from epr.cubemap import EMPTY, face_select, lookup

U32 = st.integers(0, 0xFFFFFFFF)
# every non-negative float32 (subnormals, the largest finite, +inf), no NaN; +0.0 only (see below)
DIST = st.floats(min_value=0.0, max_value=np.inf, width=32, allow_nan=False, allow_subnormal=True).map(abs)
SPECIAL = st.sampled_from([0.0, np.float32(1e-45), np.float32(1.17549435e-38), np.float32(1e-38),
                           1.0, np.float32(3.4028235e38), np.inf])
DISTANCES = st.one_of(DIST, SPECIAL)


def word(d, c) -> int:
    return int(epr.encode(np.float32(d), np.uint32(c)))


@settings(max_examples=300, deadline=None)
@given(DISTANCES, U32, DISTANCES, U32)
def test_word_order_is_distance_order(d1, c1, d2, c2):
    w1, w2 = word(d1, c1), word(d2, c2)
    f1, f2 = np.float32(d1), np.float32(d2)
    if f1 != f2:
        assert (w1 < w2) == (f1 < f2)
    else:  # same distance: the smaller color word wins atom_min
        assert (w1 < w2) == (c1 < c2)
        assert min(w1, w2) == word(d1, min(c1, c2))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(DISTANCES, U32), min_size=1, max_size=20))
def test_min_of_words_is_nearest_then_smallest_color(frags):
    words = np.array([word(d, c) for d, c in frags], np.uint64)
    dist, rgba = epr.decode(words.min(keepdims=True))
    best = min(frags, key=lambda f: (np.float32(f[0]), f[1]))
    if word(*best) != int(EMPTY):
        assert dist[0] == np.float32(best[0])
        packed = int(rgba[0, 0]) | int(rgba[0, 1]) << 8 | int(rgba[0, 2]) << 16 | int(rgba[0, 3]) << 24
        assert packed == best[1]


@settings(max_examples=300, deadline=None)
@given(DISTANCES, st.lists(st.integers(0, 255), min_size=4, max_size=4))
def test_decode_inverts_encode(d, rgba):
    c = np.array(rgba, np.uint8)
    w = epr.encode(np.float32(d), c)
    if int(w) == int(EMPTY):  # (inf, 0xFFFFFFFF) is the empty word itself
        return
    dist, out = epr.decode(np.array([w]))
    assert dist[0] == np.float32(d) and np.isinf(dist[0]) == np.isinf(d)
    np.testing.assert_array_equal(out[0], c)
    # the uint8 (..., 4) form and the uint32 form agree, R in the low byte (as epr.h's pack_rgba8)
    c32 = np.uint32(rgba[0] | rgba[1] << 8 | rgba[2] << 16 | rgba[3] << 24)
    assert int(epr.encode(np.float32(d), c32)) == int(w)
    assert int(w) >> 32 == int(np.float32(d).view(np.uint32))


def test_empty_decodes_to_inf():
    words = np.full((6, 3, 3), EMPTY, np.uint64)
    dist, rgba = epr.decode(words)
    assert np.isinf(dist).all() and (dist > 0).all()
    assert (rgba == 0).all()
    assert int(EMPTY) == 0xFFFFFFFFFFFFFFFF
    # every real fragment beats the empty word
    assert word(np.float32(3.4028235e38), 0xFFFFFFFF) < int(EMPTY)
    assert word(np.inf, 0xFFFFFFFE) < int(EMPTY)


def test_encode_rejects_negative_and_nan():
    with pytest.raises(epr.InputError):
        epr.encode(np.float32(-1.0), np.uint32(0))
    with pytest.raises(epr.InputError):
        epr.encode(np.float32(np.nan), np.uint32(0))


def test_negative_zero_is_rejected_or_packs_as_zero():
    try:
        w = epr.encode(np.float32(-0.0), np.uint32(7))
    except epr.InputError:
        return
    assert int(w) == word(0.0, 7)


# ---- the cube-face convention ---------------------------------------------------------------

@pytest.mark.parametrize("res", [1, 2, 3, 8, 31, 64])
def test_directions_are_unit_and_match_the_gl_table(res):
    d = epr.cubemap_directions(res)
    assert d.shape == (6, res, res, 3) and d.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, rtol=0, atol=1e-15)
    # independent port of the GL table (tests/reference.py)
    np.testing.assert_allclose(d, ref.gl_texel_directions(res), rtol=0, atol=1e-15)


@pytest.mark.parametrize("res", [1, 2, 5, 16, 64, 256])
def test_face_select_round_trip_is_exact(res):
    d = epr.cubemap_directions(res)
    face, s, t = face_select(d)
    f_ref, s_ref, t_ref = ref.gl_select(d)
    rows, cols = np.meshgrid(np.arange(res), np.arange(res), indexing="ij")
    for f in range(6):
        assert (face[f] == f).all() and (f_ref[f] == f).all()
        assert (np.floor(s[f] * res) == cols).all() and (np.floor(t[f] * res) == rows).all()
        np.testing.assert_allclose(s[f] * res, cols + 0.5, atol=1e-9)
        np.testing.assert_allclose(t[f] * res, rows + 0.5, atol=1e-9)
    np.testing.assert_allclose(s, s_ref, atol=1e-15)
    np.testing.assert_allclose(t, t_ref, atol=1e-15)
    # lookup of each texel's own direction returns that texel
    words = np.arange(6 * res * res, dtype=np.uint64).reshape(6, res, res)
    np.testing.assert_array_equal(lookup(words, d), words)


@settings(max_examples=200, deadline=None)
@given(st.tuples(*[st.floats(-1e3, 1e3, allow_nan=False)] * 3).filter(lambda v: max(map(abs, v)) > 1e-6))
def test_face_select_matches_gl_port(v):
    d = np.array(v)
    face, s, t = face_select(d)
    f_ref, s_ref, t_ref = ref.gl_select(d)
    assert int(face) == int(f_ref)
    assert abs(float(s) - float(s_ref)) < 1e-12 and abs(float(t) - float(t_ref)) < 1e-12
    assert -1e-12 <= float(s) <= 1 + 1e-12 and -1e-12 <= float(t) <= 1 + 1e-12


# (face, row, col) corner texels and the sign of the direction through them, from the GL table:
# e.g. +X at s=0, t=0: sc = -1 = -rz/|rx| -> rz = +1; tc = -1 = -ry/|rx| -> ry = +1.
GL_CORNERS = [
    (0, 0, 0, (+1, +1, +1)), (0, 0, -1, (+1, +1, -1)), (0, -1, 0, (+1, -1, +1)),
    (1, 0, 0, (-1, +1, -1)), (1, -1, -1, (-1, -1, +1)),
    (2, 0, 0, (-1, +1, -1)), (2, -1, -1, (+1, +1, +1)),
    (3, 0, 0, (-1, -1, +1)), (3, -1, -1, (+1, -1, -1)),
    (4, 0, 0, (-1, +1, +1)), (4, -1, -1, (+1, -1, +1)),
    (5, 0, 0, (+1, +1, -1)), (5, -1, -1, (-1, -1, -1)),
]


@pytest.mark.parametrize("face,row,col,signs", GL_CORNERS)
def test_gl_orientation_spot_checks(face, row, col, signs):
    d = epr.cubemap_directions(8)[face, row, col]
    assert tuple(np.sign(d).astype(int)) == signs
    # the major axis is the face's own
    axis, sign = face // 2, (+1 if face % 2 == 0 else -1)
    assert np.argmax(np.abs(d)) == axis and np.sign(d[axis]) == sign


DEVICE_SRC = r"""
#include "epr.h"
kernel void probe(global const float4 *d, global int *face, global float2 *st, global float4 *back,
                  global ulong *packed, global const float *dist, global const uint *payload)
{
    uint i = get_global_id(0);
    float sc, tc, ma;
    int f = cube_face(d[i].xyz, &sc, &tc, &ma);
    face[i] = f;
    st[i] = (float2)(0.5f * (sc / ma + 1.0f), 0.5f * (tc / ma + 1.0f));
    float3 c = face_coords(f, d[i].xyz);           /* own-face coordinates */
    back[i] = (float4)(face_direction(f, c.x / c.z, c.y / c.z), 0.0f);
    packed[i] = pack_texel(dist[i], payload[i]);
}
"""


def test_device_cube_face_and_packing_match_host(device):
    """epr.h's cube_face / face_coords / face_direction / pack_texel against the host and the GL port."""
    import pyopencl as cl

    from epr.device import kernel_dir

    res = 16
    d = epr.cubemap_directions(res).reshape(-1, 3)
    n = len(d)
    d4 = np.zeros((n, 4), np.float32)
    d4[:, :3] = d
    rng = np.random.default_rng(0)
    dist = np.concatenate([[0.0, 1e-45, 1.0, 3.4028235e38, np.inf],
                           rng.random(n - 5) * 10]).astype(np.float32)
    payload = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
    ctx, q = device.ctx, device.queue
    prog = cl.Program(ctx, DEVICE_SRC).build(options=[f"-I{kernel_dir()}"])
    mf = cl.mem_flags
    bufs_in = [cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a) for a in (d4, dist, payload)]
    face = np.empty(n, np.int32)
    st_ = np.empty((n, 2), np.float32)
    back = np.empty((n, 4), np.float32)
    packed = np.empty(n, np.uint64)
    outs = [cl.Buffer(ctx, mf.WRITE_ONLY, a.nbytes) for a in (face, st_, back, packed)]
    prog.probe(q, (n,), None, bufs_in[0], outs[0], outs[1], outs[2], outs[3], bufs_in[1], bufs_in[2])
    for a, b in zip((face, st_, back, packed), outs):
        cl.enqueue_copy(q, a, b)
    q.finish()
    f_ref, s_ref, t_ref = ref.gl_select(d)
    np.testing.assert_array_equal(face, f_ref)
    idx = np.arange(n)
    cols, rows = idx % res, (idx // res) % res
    assert (np.floor(st_[:, 0] * res) == cols).all() and (np.floor(st_[:, 1] * res) == rows).all()
    np.testing.assert_allclose(back[:, :3] / np.linalg.norm(back[:, :3], axis=1, keepdims=True), d, atol=1e-6)
    np.testing.assert_array_equal(packed, epr.encode(dist, payload))
