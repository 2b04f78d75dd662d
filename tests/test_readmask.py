"""The read mask (readmask.py): the cube-map texel each mirror pixel reads, chosen before any cube
map is drawn (cube_lookups), the marks as per-face summed-area tables (read_sat_*), and EPR drawing
only the texels read.

Tolerances (why):
- lookups vs the float64 port below: the same texel for all but the pixels whose reflected ray
  lands within float32 rounding of a texel edge or a face seam; those must be rare (<= 0.5% of the
  mirror pixels) and at most one texel off on the same face (or on the face border, across a
  seam). Which pixels look up at all is exact (it is integer logic on the eye pass's ids).
- the tables: exact (integers; numpy's cumulative sums of the kernel's own marks).
- the image with and without the mask: bitwise. The mask drops only (triangle, map) pairs and
  splat windows that hold no texel any pixel reads, and a triangle's spacing is the one it has
  without the mask, so every read texel gets the same words.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyopencl as cl
import pytest

import epr
from knobs import points_path

HERE = Path(__file__).resolve().parent
SCENES = HERE / "scenes"
NO_LOOKUP = 0xFFFFFFFF
EMPTY = np.uint64(0xFFFFFFFFFFFFFFFF)
SIZE = (96, 64)


def _scene(name):
    return epr.load_scene("default" if name == "default" else str(SCENES / f"{name}.toml"))


def _offsets(cube_res):
    res = np.asarray(cube_res, np.int64)
    return np.concatenate([[0], np.cumsum(6 * res * res)])[:-1]


def _device_array(r, buf, n, dtype, cols=None):
    out = np.empty((n, cols) if cols else n, dtype)
    cl.enqueue_copy(r.device.queue, out, buf)
    return out


def reference_lookups(r, frame) -> np.ndarray:
    """float64 port of cube_lookups for the renderer's last frame: (H, W) atlas texel or NO_LOOKUP."""
    g = r.geometry
    pos = _device_array(r, g.pos, g.n_vertices, np.float32, 4)[:, :3].astype(np.float64)
    nrm = _device_array(r, g.nrm, g.n_vertices, np.float32, 4)[:, :3].astype(np.float64)
    words = r.eye.read_words().reshape(-1)
    res = np.asarray(frame.stats["cube_res"], np.int64)
    offsets = _offsets(res)
    slot_of = {int(o): k for k, o in enumerate(r.scene.reflectors)}
    right, up, forward = (np.asarray(v, np.float64) for v in r.eye._basis)
    tan_x, tan_y = r.eye._tan
    out = np.full(r.width * r.height, NO_LOOKUP, np.int64)
    for pix in np.flatnonzero(words != EMPTY):
        tri = g.tris_host[int(words[pix] & np.uint64(0xFFFFFFFF))]
        k = slot_of.get(int(tri[3]), -1)
        if k < 0 or res[k] == 0:
            continue
        y, x = divmod(int(pix), r.width)
        fx, fy = 2 * (x + 0.5) / r.width - 1, 2 * (y + 0.5) / r.height - 1
        d = forward + fx * tan_x * right - fy * tan_y * up
        d /= np.linalg.norm(d)
        p0, e1, e2 = pos[tri[0]], pos[tri[1]] - pos[tri[0]], pos[tri[2]] - pos[tri[0]]
        pv = np.cross(d, e2)
        det = e1 @ pv
        b1 = b2 = 0.0
        if abs(det) > 0:
            b1, b2 = (-p0 @ pv) / det, (d @ np.cross(-p0, e1)) / det
        b1 = min(max(b1, 0.0), 1.0)
        b2 = min(max(b2, 0.0), 1.0 - b1)
        n = (1 - b1 - b2) * nrm[tri[0]] + b1 * nrm[tri[1]] + b2 * nrm[tri[2]]
        n = n / np.linalg.norm(n) if np.linalg.norm(n) > 0 else -d
        if n @ d > 0:
            n = -n
        rv = d - 2 * (d @ n) * n
        a = np.abs(rv)
        axis = 0 if a[0] >= a[1] and a[0] >= a[2] else (1 if a[1] >= a[2] else 2)
        face = 2 * axis + (rv[axis] < 0)
        sc, tc, ma = epr.cubemap.FACE_AXES[face] @ rv
        col = min(max(int(np.floor(0.5 * (sc / ma + 1) * res[k])), 0), res[k] - 1)
        row = min(max(int(np.floor(0.5 * (tc / ma + 1) * res[k])), 0), res[k] - 1)
        out[pix] = offsets[k] + (face * res[k] + row) * res[k] + col
    return out.reshape(r.height, r.width)


def _texel_coords(index, offsets, res):
    k = int(np.searchsorted(offsets, index, side="right") - 1)
    face, rem = divmod(int(index - offsets[k]), int(res[k]) ** 2)
    row, col = divmod(rem, int(res[k]))
    return k, face, row, col


@pytest.mark.parametrize("name,frame,adaptive", [("default", 0, False), ("default", 5, True), ("room", 1, False),
                                                 ("mirrored", 0, False), ("extreme_mirror_floor", 0, False)])
def test_lookups_match_reference(device, name, frame, adaptive):
    r = epr.Renderer(_scene(name), technique="epr", cube_res=32, adaptive=adaptive, size=SIZE, device=device)
    f = r.render(frame, read_cubemaps=False)
    got = r.eye.read_lookups().astype(np.int64)
    ref = reference_lookups(r, f)
    assert np.array_equal(got == NO_LOOKUP, ref == NO_LOOKUP)
    mirror = ref != NO_LOOKUP
    assert mirror.sum() == f.stats["reflective_pixels"] > 0
    res = np.asarray(f.stats["cube_res"], np.int64)
    offsets = _offsets(res)
    off = np.flatnonzero((got != ref) & mirror)
    assert len(off) <= 0.005 * mirror.sum(), (len(off), int(mirror.sum()))
    for pix in off:
        k1, f1, r1, c1 = _texel_coords(got.flat[pix], offsets, res)
        k2, f2, r2, c2 = _texel_coords(ref.flat[pix], offsets, res)
        assert k1 == k2
        if f1 == f2:
            assert abs(r1 - r2) <= 1 and abs(c1 - c2) <= 1
        else:  # across a seam: both on their face's border
            last = res[k1] - 1
            assert min(r1, c1) == 0 or max(r1, c1) == last
            assert min(r2, c2) == 0 or max(r2, c2) == last


@pytest.mark.parametrize("name,frame,adaptive", [("default", 2, False), ("default", 2, True), ("room", 0, False),
                                                 ("extreme_mirror_floor", 0, False)])
def test_read_tables_match_numpy(device, name, frame, adaptive):
    """read_sat_rows + read_sat_cols turn cube_lookups' marks into each face's summed-area table."""
    r = epr.Renderer(_scene(name), technique="epr", cube_res=48, adaptive=adaptive, size=SIZE, device=device)
    f = r.render(frame, read_cubemaps=False)
    assert "read_mask_ms" in f.stats
    n = f.stats["texels"]
    got = _device_array(r, r.read_mask.buffer, n, np.uint32)
    looks = r.eye.read_lookups().reshape(-1)
    marks = np.zeros(n, np.uint64)
    marks[looks[looks != NO_LOOKUP]] = 1
    res = np.asarray(f.stats["cube_res"], np.int64)
    want = np.zeros(n, np.uint64)
    for k, o in enumerate(_offsets(res)):
        m = int(res[k])
        if m:
            faces = marks[o:o + 6 * m * m].reshape(6, m, m)
            want[o:o + 6 * m * m] = faces.cumsum(axis=1).cumsum(axis=2).reshape(-1)
    assert 0 < marks.sum() < n
    assert np.array_equal(got.astype(np.uint64), want)


KNOBS = [{}, {"fused": True}, {"atomics": "fallback"}, {"splat_lanes": 1}, {"direct_centers": 0},
         {"reach_cull": False}, {"lod": False}]
MASK_CASES = [("default", 0, 1, False), ("default", 0, 2, False), ("default", 0, 32, False),
              ("default", 3, 64, True), ("room", 0, 16, False), ("room", 2, 64, True), ("inside", 1, 32, False),
              ("outside", 0, 64, False), ("mirrored", 0, 32, True), ("points_wall", 0, 64, False),
              ("extreme_cube_room", 0, 32, False), ("extreme_mirror_floor", 0, 32, True)]


@pytest.mark.parametrize("knobs", KNOBS, ids=lambda k: ",".join(f"{a}={b}" for a, b in k.items()) or "defaults")
@pytest.mark.parametrize("name,frame,res,adaptive", MASK_CASES)
def test_read_mask_keeps_the_image_bitwise(device, name, frame, res, adaptive, knobs):
    """EPR with the read mask draws fewer texels, yet the eye's image is the same bits, and so is
    every texel a pixel reads."""
    scene = _scene(name)
    kw = dict(technique="epr", cube_res=res, adaptive=adaptive, size=SIZE, device=device, **knobs)
    on, off = epr.Renderer(scene, **kw), epr.Renderer(scene, read_mask=False, **kw)
    a, b = on.render(frame, read_cubemaps=False), off.render(frame, read_cubemaps=False)
    assert ("read_mask_ms" in a.stats) == (a.stats["texels"] > 0) and "read_mask_ms" not in b.stats
    assert np.array_equal(a.image, b.image)
    looks = on.eye.read_lookups().reshape(-1)
    assert np.array_equal(looks, off.eye.read_lookups().reshape(-1))
    read = np.unique(looks[looks != NO_LOOKUP])
    n = a.stats["texels"]
    assert np.array_equal(on.atlas.read(0, n)[read], off.atlas.read(0, n)[read])
    assert a.stats["empty_lookups"] == b.stats["empty_lookups"]
    assert a.stats["points"] <= b.stats["points"]
    assert a.stats["texels_written"] <= b.stats["texels_written"]
    if len(read) < n // 4:  # most texels unread: the mask must have saved writes
        assert a.stats["texels_written"] < b.stats["texels_written"]


@pytest.mark.parametrize("name,res,adaptive,budget", [("default", 64, False, 1 << 20), ("default", 32, True, 1 << 13)])
def test_read_mask_with_chunked_clouds(device, name, res, adaptive, budget):
    """A cloud made and splatted in chunks (memory budget) gives the same image with the mask."""
    kw = dict(technique="epr", cube_res=res, adaptive=adaptive, size=SIZE, device=device, memory_budget=budget,
              fused=False, **points_path())  # the fused kernel keeps no cloud to chunk
    a = epr.Renderer(_scene(name), **kw).render(0, read_cubemaps=False)
    b = epr.Renderer(_scene(name), read_mask=False, **kw).render(0, read_cubemaps=False)
    assert a.stats["chunks"] > 1 and b.stats["chunks"] > 1
    assert np.array_equal(a.image, b.image)


@pytest.mark.parametrize("technique", ["epr", "vir", "mvr"])
def test_cube_maps_read_back_are_whole(device, technique):
    """A frame whose cube maps are read back draws them whole (the mask is EPR's, and only for
    frames nobody reads the cube maps of)."""
    scene = _scene("default")
    kw = dict(technique=technique, cube_res=32, size=SIZE, device=device)
    on, off = epr.Renderer(scene, **kw), epr.Renderer(scene, read_mask=False, **kw)
    a, b = on.render(1), off.render(1)
    assert "read_mask_ms" not in a.stats
    for x, y in zip(a.cubemaps, b.cubemaps):
        assert np.array_equal(x, y)
    assert ("read_mask_ms" in on.render(1, read_cubemaps=False).stats) == (technique == "epr")


def test_read_mask_option_is_validated():
    from epr.config import RenderConfig
    from epr.errors import InputError

    with pytest.raises(InputError, match="read_mask"):
        RenderConfig(read_mask="yes").validated()
