"""EPR's cluster read cull (points_groups.h cluster_reads, points_spacing.h): each run of
2**CLUSTER_SHIFT consecutive listed triangles gets a bounding sphere, tested against each cube map's
read mask; count_points takes the maps a cluster's sphere misses last, as the group rule does.

What is checked, against what:
- the spheres: against float64 numpy from the triangles' vertices (box center; the radius holds
  every vertex, and is at most 2e-4 + 2e-5 |c| wider than the float64 one: the kernel's widening).
- the maps a cluster drops: each one's group serves and reads it, and no vertex of the cluster
  looks (float64 cube-face lookup, written here) into a texel the eye reads.
- the counts with the cull against without it: spacing and counts bitwise, the direct texels
  bitwise, the reach masks bitwise wherever a triangle has points (a triangle without points has
  no use for its reach mask, and the cull leaves the maps it took last unvisited there). The cluster
  buffers start poisoned (no map read, spheres far off), and a run that leaves them so must differ.
- whole renders with the cull on and off (the knob PointTechnique.cluster_cull): the image and
  every atlas word bitwise, with the cluster buffers poisoned before the frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import epr
from epr import points as P
from epr.cubemap import FACE_AXES
from knobs import points_path
from test_points import META, REFL, Batch, random_triangles

F32 = np.float32
SCENES = Path(__file__).resolve().parent / "scenes"
SIZE = (96, 64)


def _coherent_batch(seed, clumps=48):
    """Clumps of 64 small triangles (each its own three vertices, random size and facing) about
    random centers, clump by clump in the four objects' sampling groups, plus the random mix's
    own-reflector triangles: the groups' spheres are wide, each cluster's one clump's. Some clumps
    are 1.5x the cluster size, so that clusters also straddle clumps and groups."""
    rng = np.random.default_rng(seed)
    pos, tris, obj = [], [], []
    for i in range(clumps):
        n = 64 if i % 3 else 96
        c = rng.uniform(-3, 3, 3)
        a = c + rng.normal(size=(n, 1, 3)) * rng.uniform(0.02, 0.3)
        v = a + rng.normal(size=(n, 3, 3)) * rng.uniform(0.002, 0.05)
        v[:, 0] = a[:, 0]
        pos.append(v.reshape(-1, 3))
        obj += [i % 4] * n
    pos = np.concatenate(pos)
    order = np.argsort(np.asarray(obj), kind="stable")  # groups consecutive, as the renderer lists them
    tris = np.zeros((len(obj), 4), np.uint32)
    tris[:, :3] = (3 * order[:, None] + np.arange(3)).astype(np.uint32)
    tris[:, 3] = np.asarray(obj)[order]
    own_pos, own_tris, kinds = random_triangles(seed, n_each=20)
    own = own_tris[kinds == "own"].copy()
    own[:, :3] += len(pos)
    pos = np.concatenate([pos, own_pos.astype(np.float64)])
    return Batch(pos, np.concatenate([tris, own]), REFL, META, eye=(0.1, -0.05, 0.2), eye_angle=0.004,
                 max_points=4096)


def _read_mask(b, density):
    if isinstance(density, str) and density.startswith("face"):  # every texel of face f of each map
        f = int(density[4:])
        read = np.zeros(b.n_texels, np.uint32)
        for o, m in zip(b.offsets, META[:, 0].astype(np.int64)):
            read[o + f * m * m:o + (f + 1) * m * m] = 1
        return read
    if isinstance(density, str):  # every texel of map k only
        k = int(density[3:])
        read = np.zeros(b.n_texels, np.uint32)
        read[b.offsets[k]:b.offsets[k] + 6 * int(META[k, 0]) ** 2] = 1
        return read
    return (np.random.default_rng(int(density * 1e4)).uniform(size=b.n_texels) < density).astype(np.uint32)


def _texel(d, res):
    """float64 cube-map texel (face, row, col) that direction d falls in (the GL table)."""
    a = np.abs(d)
    axis = 0 if a[0] >= a[1] and a[0] >= a[2] else (1 if a[1] >= a[2] else 2)
    face = 2 * axis + int(d[axis] < 0)
    sc, tc, ma = FACE_AXES[face] @ d
    col = min(max(int(np.floor(0.5 * (sc / ma + 1) * res)), 0), res - 1)
    row = min(max(int(np.floor(0.5 * (tc / ma + 1) * res)), 0), res - 1)
    return face, row, col


@pytest.mark.parametrize("density", [0.0005, 0.01, "face0", "face3", "map0"])
def test_cluster_spheres_and_reads(device, density):
    b = _coherent_batch(77)
    b.run(device, 1, emit=False, read=_read_mask(b, density))
    c = b.clusters
    n, shift = len(b.tris), P.CLUSTER_SHIFT
    assert len(c["spheres"]) == (n + (1 << shift) - 1) >> shift
    dropped = 0
    for ci, (sphere, bits) in enumerate(zip(c["spheres"].astype(np.float64), c["reads"])):
        rows = np.arange(ci << shift, min((ci + 1) << shift, n))
        v = b.pos[b.tris[rows, :3].ravel()].astype(np.float64)
        lo, hi = v.min(axis=0), v.max(axis=0)
        c64 = 0.5 * (lo + hi)
        r64 = np.linalg.norm(v - c64, axis=1).max()
        scale = np.linalg.norm(c64) + r64
        assert np.linalg.norm(sphere[:3] - c64) <= 1e-6 * scale
        assert np.linalg.norm(v - sphere[:3], axis=1).max() <= sphere[3]  # every vertex inside
        assert sphere[3] <= r64 * (1 + 2e-4) + 2e-5 * scale  # and not much wider
        groups = np.unique(c["groups"][rows])
        may = np.bitwise_or.reduce(c["masks"][groups] & c["group_reads"][groups], axis=0)
        assert not (bits & ~may).any()  # only maps one of its groups serves and reads
        for k in range(len(META)):
            w, bit = k >> 5, np.uint32(1 << (k & 31))
            if not (may[w] & bit) or (bits[w] & bit):
                continue
            dropped += 1
            res, base = int(META[k, 0]), int(b.offsets[k])
            for d in v - REFL[k, :3].astype(np.float64):
                if np.any(d):
                    face, row, col = _texel(d, res)
                    assert _read_at(c["sat"], base, res, face, row, col) == 0, (ci, k)
    if density != "map0":  # (there the groups' rule leaves the cluster nothing: map 0 is read whole)
        assert dropped > 0  # the cull had maps to drop


def _read_at(sat, base, res, face, row, col):
    """The read mark of one texel from its face's summed-area table."""
    t = sat[base + face * res * res:base + (face + 1) * res * res].astype(np.int64).reshape(res, res)
    v = t[row, col]
    if row:
        v -= t[row - 1, col]
    if col:
        v -= t[row, col - 1]
    if row and col:
        v += t[row - 1, col - 1]
    return v


@pytest.mark.parametrize("density", [0.01, 0.3, "face0", "face3", "map2"])
def test_cluster_cull_keeps_the_counts(device, density):
    b = _coherent_batch(4242)
    read = _read_mask(b, density)
    c0, s0, cap0, _, _ = b.run(device, 1, emit=False, read=read, clusters=False)
    r0, a0, d0 = b.reach[1].copy(), b.atlas[1].copy(), b.direct[1]
    c1, s1, cap1, _, _ = b.run(device, 1, emit=False, read=read, clusters=True)
    assert np.array_equal(s1.view(np.uint32), s0.view(np.uint32))
    assert np.array_equal(c1, c0) and cap1 == cap0
    assert np.array_equal(b.atlas[1], a0) and b.direct[1] == d0
    kept = s0 > 0  # (the small clumps mostly get direct texels; the larger ones and the own triangles points)
    assert np.array_equal(b.reach[1][kept], r0[kept])
    assert kept.any() or d0 > 0
    # the same buffers left poisoned (cluster_reads not run) must show: the check can fail
    c2, s2, _, _, _ = b.run(device, 1, emit=False, read=read, clusters="poisoned")
    assert not (np.array_equal(s2.view(np.uint32), s0.view(np.uint32)) and np.array_equal(c2, c0)
                and np.array_equal(b.atlas[1], a0))


def _poison(tech):
    """Fill the technique's cluster buffers as no run of cluster_reads leaves them: no map read,
    every sphere a point far off (a missed write would cull maps it must not, and show)."""
    import pyopencl as cl
    q = tech.device.queue
    cl.enqueue_fill_buffer(q, tech._clusters_buf, np.uint32(0), 0, tech._clusters_buf.size)
    far = np.tile(np.array([1e30, 1e30, 1e30, 0], F32), (tech._cluster_spheres_buf.size // 16, 1))
    cl.enqueue_copy(q, tech._cluster_spheres_buf, far)


CASES = [("default", 0, 32, False), ("default", 3, 64, True), ("room", 0, 16, False), ("mirrored", 0, 32, True),
         ("points_wall", 0, 64, False), ("extreme_mirror_floor", 0, 32, True)]


@pytest.mark.parametrize("knobs", [{}, "points", {"fused": True}, {"direct_centers": 0}],
                         ids=lambda k: k if isinstance(k, str) else ",".join(f"{a}={b}" for a, b in k.items()) or "defaults")
@pytest.mark.parametrize("name,frame,res,adaptive", CASES)
def test_cluster_cull_keeps_the_cube_maps(device, name, frame, res, adaptive, knobs):
    scene = epr.load_scene("default" if name == "default" else str(SCENES / f"{name}.toml"))
    knobs = points_path() if knobs == "points" else knobs
    kw = dict(technique="epr", cube_res=res, adaptive=adaptive, size=SIZE, device=device, **knobs)
    on, off = epr.Renderer(scene, **kw), epr.Renderer(scene, **kw)
    off.technique.cluster_cull = False
    on.render(frame + 1, read_cubemaps=False)  # (allocates the cluster buffers)
    _poison(on.technique)
    a, b = on.render(frame, read_cubemaps=False), off.render(frame, read_cubemaps=False)
    assert "read_mask_ms" in a.stats
    assert np.array_equal(a.image, b.image)
    n = a.stats["texels"]
    assert np.array_equal(on.atlas.read(0, n), off.atlas.read(0, n))
    for key in ("points", "texels_written", "texels_direct", "capped_triangles"):
        assert a.stats[key] == b.stats[key], key
