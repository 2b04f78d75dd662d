"""The point techniques (VIR, EPR): count -> scan -> emit against the float64 port in
points_reference.py, the lattice's guarantees (caps, sliver cost, watertight footprints), and the
splatted cube maps against MVR's.

Tolerances (why):
- counts: exact, except where the float64 computation comes within its borderline margin of a
  discrete decision (a floor/ceil argument within 1e-4 + 2e-5|x| + 16 float32 ulps of the
  coordinates of an integer, two longest edges within 1e-5, a cube center within 1e-5 of the
  triangle's plane); such triangles are counted and must be rare (< 5% of the batch, both at the
  port's own spacing and at the kernel's spacing, where only 1e-6|x| is allowed; measured 1.9%:
  the huge and the near-reflector triangles have ~100 rows each).
- spacing: relative 1e-5 (float32 length/closest-point arithmetic is ~1e-7; 1e-5 leaves room for
  cancellation in closest_on_triangle). Capped triangles' spacing comes out of an iterated
  multiplicative search whose integer estimates can flip, so it is checked by its contract instead
  (its rectangle estimate fits the cap, and it is never finer than asked).
- point positions: |gpu - ref| <= 64 float32 ulps of (|A| + L + s): each coordinate is
  A + x u + y v with x, y up to L, a few roundings each.
- cube maps vs MVR: distance relative 1e-2 (the same surface sampled at the same texel-center ray
  agrees to ~1e-6; 1e-2 separates "same surface" from "another surface" at every depth gap here).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pyopencl as cl
import pytest

import points_reference as R

import epr
from epr import structs
from epr.tuning import DIRECT_ALL, DIRECT_SMALL
from knobs import batch_plan
from epr.cubemap import decode
from epr.lod import sampling_groups
from epr.plan import POCL_DRIVER_GROUP
from epr.points import MAX_POINTS_PER_TRIANGLE, POINT, POINTS_PARAMS

MF = cl.mem_flags
HERE = Path(__file__).resolve().parent
SCENES = HERE / "scenes"
F32 = np.float32


# ---------------------------------------------------------------------------------------------
# direct kernel calls on our own buffers
# ---------------------------------------------------------------------------------------------

class Batch:
    """Triangles, reflector tables and the kernels' outputs for one count + emit run."""

    def __init__(self, pos, tris, refl, meta, eye=(0.0, 0.0, 0.0), eye_angle=0.004, density=1.0,
                 max_points=4096, colors=None):
        self.pos = np.ascontiguousarray(pos, F32).reshape(-1, 3)
        self.tris = np.ascontiguousarray(tris, np.uint32).reshape(-1, 4)
        self.refl = np.ascontiguousarray(refl, F32).reshape(-1, 4)
        self.meta = np.ascontiguousarray(meta, np.uint32).reshape(-1, 4)
        self.eye = np.asarray(eye, F32)
        self.eye_angle = F32(eye_angle)
        self.density = F32(density)
        self.max_points = int(max_points)
        self.colors = (np.full((len(self.pos), 3), 0.5, F32) if colors is None
                       else np.ascontiguousarray(colors, F32))
        self.reach = {}  # per technique: count_points' reach masks of the last run
        self.atlas = {}  # per technique: count_points' direct texel writes (a cube map per slot, poisoned)
        self.direct = {}  # per technique: the texels it counted as written
        # the kernel's own atlas offsets (the tables' are all 0: one cube map after another here)
        sizes = 6 * self.meta[:, 0].astype(np.int64) ** 2
        self.offsets = np.concatenate([[0], np.cumsum(sizes)])[:-1]
        self.n_texels = int(sizes.sum())

    def run(self, device, is_epr, emit=True, extra=(), read=None):
        """count (+ emit) over the batch; `read` (0/1 per atlas texel, EPR): with that read mask
        (its face tables made here, each group's bounding sphere from its triangles)."""
        ctx, q = device.ctx, device.queue
        self.int64_atomics = device.caps.int64_atomics
        self.plan = batch_plan(device, is_epr)
        opts = (*self.plan.options("points"), *extra)
        tech = "epr" if is_epr else "vir"
        program = f"points_{tech}.cl"
        n = len(self.tris)

        def buf(a, flags=MF.READ_ONLY):
            return cl.Buffer(ctx, flags | MF.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(a))

        p4 = np.zeros((len(self.pos), 4), F32)
        p4[:, :3] = self.pos
        c4 = np.zeros((len(self.pos), 4), F32)
        c4[:, :3] = self.colors
        bpos, bcol, btri, brefl, bmeta = buf(p4), buf(c4), buf(self.tris), buf(self.refl), buf(self.meta)
        counts = np.zeros(n, np.uint32)
        spacing = np.zeros(n, F32)
        capped = np.zeros(4, np.uint32)
        bcount, bsp, bcap = (buf(a, MF.READ_WRITE) for a in (counts, spacing, capped))
        # every triangle in order, each in its object's sampling group, which serves every cube map
        # this frame but the object's own (as the renderer makes them without LOD); the reference
        # applies that rule itself, from the tables
        objs = self.tris[:, 3].astype(np.int64)
        n_obj = int(objs.max()) + 1 if n else 1
        serves = (self.meta[None, :, 0] > 0) & (self.meta[None, :, 2] != np.arange(n_obj)[:, None])
        assert serves.any(axis=1).all()  # so group i is object i's
        _, _, masks = sampling_groups(np.where(serves, 0, -1))
        entries = np.zeros((max(n, 1), 2), np.uint32)
        entries[:n, 0] = np.arange(n)
        entries[:n, 1] = objs
        params = structs.make(POINTS_PARAMS, eye=self.eye, eye_angle=self.eye_angle, density_scale=self.density,
                              n_triangles=n, n_reflectors=len(self.meta), max_points=self.max_points,
                              mask_words=masks.shape[1], n_texels=self.n_texels, read_mask=int(read is not None))
        blist, bmasks = buf(entries), buf(masks)
        meta = self.meta.copy()
        meta[:, 1] = self.offsets
        bmeta = buf(meta)
        # poisoned: every texel the kernel does not write stays empty (all ones)
        atlas = np.full(self.n_texels, np.iinfo(np.uint64).max, np.uint64)
        batlas = buf(atlas, MF.READ_WRITE)
        k = device.kernel(program, f"{tech}_count_points", opts)
        breach = cl.Buffer(ctx, MF.READ_WRITE, 4 * max(n, 1) * masks.shape[1])
        # without a read mask (params.read_mask 0) its three table arguments are placeholders
        bsat, breads, bspheres = buf(np.zeros(4, np.uint32)), buf(np.zeros(4, np.uint32)), buf(np.zeros(4, F32))
        if read is not None:
            sat = np.zeros(self.n_texels, np.uint32)
            for o, m in zip(self.offsets, self.meta[:, 0].astype(np.int64)):
                faces = np.asarray(read[o:o + 6 * m * m], np.uint32).reshape(6, m, m)
                sat[o:o + 6 * m * m] = faces.cumsum(axis=1).cumsum(axis=2).reshape(-1)
            spheres = np.zeros((len(masks), 4), F32)
            for gi in range(len(masks)):
                v = self.pos[self.tris[objs == gi, :3].ravel()].astype(np.float64)
                if len(v):
                    c = v.mean(axis=0)
                    r = np.linalg.norm(v - c, axis=1).max()
                    spheres[gi] = (*c, r * (1 + 1e-5) + 1e-5 * (np.linalg.norm(c) + r))
            bsat, bspheres = buf(sat), buf(spheres)
            breads = buf(np.zeros(len(masks) * masks.shape[1], np.uint32), MF.READ_WRITE)
            gk = device.kernel(program, "epr_group_reads", opts)
            device.launch(gk, (len(masks), len(self.meta)), p=params, spheres=bspheres, refl=brefl, meta=bmeta,
                          read_sat=bsat, reads=breads, n_groups=np.uint32(len(masks)))
        bcapped = cl.Buffer(ctx, MF.READ_WRITE, 4 * max(n, 1))  # the entries over the cap
        device.launch(k, n, p=params, tri_list=blist, pos=bpos, color=bcol, tris=btri, refl=brefl, meta=bmeta,
                      group_masks=bmasks, counts=bcount, spacing=bsp, reach=breach, atlas=batlas, counters=bcap,
                      read_sat=bsat, group_reads=breads, group_spheres=bspheres, capped_list=bcapped)
        reach = np.zeros((max(n, 1), masks.shape[1]), np.uint32)
        for host, dev in ((counts, bcount), (spacing, bsp), (capped, bcap), (reach, breach), (atlas, batlas)):
            cl.enqueue_copy(q, host, dev)
        self.reach[is_epr] = reach[:n]
        self.atlas[is_epr], self.direct[is_epr] = atlas, int(capped[1])
        offsets = np.concatenate([[0], np.cumsum(counts, dtype=np.int64)])
        total = int(offsets[-1]) if emit else 0
        points = np.zeros(total, POINT)
        if total:
            bpts = cl.Buffer(ctx, MF.READ_WRITE, total * POINT.itemsize)
            e = device.kernel(program, f"{tech}_emit_points", opts)
            device.launch(e, n, p=params, tri_list=blist, pos=bpos, color=bcol, tris=btri,
                          offsets=buf(offsets.astype(np.uint32)), spacing=bsp, points=bpts)
            cl.enqueue_copy(q, points, bpts)
        return counts, spacing, int(capped[0]), offsets, points

    def reference(self, t, is_epr, spacing=None):
        meta = self.meta.astype(np.int64)
        meta[:, 1] = self.offsets
        cfg = self.plan  # as run() builds the kernels
        return R._count_points(self.pos, self.tris[t], self.refl, meta, self.eye, self.eye_angle,
                               self.density, self.max_points, bool(is_epr), spacing=spacing,
                               texel_clamp=cfg.texel_clamp, reach_cull=cfg.reach_cull,
                               direct_centers=cfg.direct_centers, color=self.colors)


# The reflectors of the random batches: objects 100..103 (103 disabled this frame: res 0).
REFL = np.array([[0.3, 0.2, -0.1, 0.2], [1.5, -1.0, 0.5, 0.1], [-2.0, 1.0, 1.0, 0.3], [0.0, 0.0, 2.0, 0.2]], F32)
META = np.array([[64, 0, 100, 0], [32, 0, 101, 0], [128, 0, 102, 0], [0, 0, 103, 0]], np.uint32)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_triangles(seed, n_each=60):
    """(pos (3n, 3) float32, tris (n, 4), kinds (n,) str): a mix of the cases the sampler must
    survive. Every triangle has its own three vertices."""
    rng = np.random.default_rng(seed)
    tris, kinds = [], []

    def add(a, b, c, kind, obj=None):
        tris.append((a, b, c, rng.integers(0, 4) if obj is None else obj))
        kinds.append(kind)

    for _ in range(n_each):
        a = rng.uniform(-3, 3, 3)
        add(a, a + rng.normal(size=3) * 0.5, a + rng.normal(size=3) * 0.5, "regular")
        # needle / sliver: aspect 1e-4 (third vertex anywhere along the long edge, also beyond it)
        d, p = _unit(rng.normal(size=3)), _unit(rng.normal(size=3))
        p = _unit(p - d * np.dot(p, d))
        L = rng.uniform(0.2, 3.0)
        add(a, a + L * d, a + rng.uniform(-0.2, 1.2) * L * d + 1e-4 * L * p, "sliver")
        # tiny (far below one cell) and huge (capped)
        add(a, a + rng.normal(size=3) * 1e-5, a + rng.normal(size=3) * 1e-5, "tiny")
        add(a * 10, a * 10 + rng.normal(size=3) * 40, a * 10 + rng.normal(size=3) * 40, "huge")
        # degenerate: repeated vertices, all three equal, exactly collinear (power-of-two steps)
        add(a, a, a + rng.normal(size=3), "repeated")
        add(a, a, a, "point")
        step = np.ldexp(np.round(rng.normal(size=3) * 64), -6)
        a0 = np.round(a * 64) / 64
        add(a0, a0 + step, a0 + 2 * step, "collinear")
        # the reflector's own triangles: facing its center, right next to it
        k = rng.integers(0, 3)
        c = REFL[k, :3].astype(np.float64)
        q = c + _unit(rng.normal(size=3)) * 0.25
        e1 = _unit(np.cross(q - c, rng.normal(size=3)))
        e2 = np.cross(_unit(q - c), e1)  # (e1, e2, q - c) right-handed: e2 x e1 faces the center
        x1, y1, x2 = rng.uniform(0.05, 0.15, 3)
        add(q, q + x2 * e2 + rng.uniform(-0.05, 0.05) * e1, q + x1 * e1 + 0.01 * y1 * e2, "own", obj=int(META[k, 2]))
    P = np.array([[t[0], t[1], t[2]] for t in tris], np.float64).reshape(-1, 3)
    # facing away from every center: flip any regular triangle so its normal points away from all
    T = np.zeros((len(tris), 4), np.uint32)
    T[:, :3] = np.arange(3 * len(tris)).reshape(-1, 3)
    T[:, 3] = [t[3] for t in tris]
    return P.astype(F32), T, np.array(kinds)


def away_triangles(seed, n=80):
    """Triangles whose plane has every reflector center strictly behind it."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        a = rng.uniform(-3, 3, 3)
        b, c = a + rng.normal(size=3) * 0.4, a + rng.normal(size=3) * 0.4
        nrm = np.cross(b - a, c - a)
        side = (REFL[:, :3] - a) @ nrm
        if np.all(side < -1e-3 * np.linalg.norm(nrm) * np.linalg.norm(REFL[:, :3] - a, axis=1)):
            out.append((a, b, c))
    P = np.array(out).reshape(-1, 3).astype(F32)
    T = np.zeros((n, 4), np.uint32)
    T[:, :3] = np.arange(3 * n).reshape(-1, 3)
    return P, T


@pytest.fixture(scope="module")
def batches(device):
    """The random batch run through both techniques once (shared by the tests below)."""
    pos, tris, kinds = random_triangles(1234)
    b = Batch(pos, tris, REFL, META, eye=(0.1, -0.05, 0.2), eye_angle=0.004, max_points=4096,
              colors=np.random.default_rng(5).uniform(0, 1, (len(pos), 3)))
    out = {}
    for is_epr in (0, 1):
        gpu = b.run(device, is_epr)
        refs = [b.reference(t, is_epr) for t in range(len(tris))]
        at_s = [b.reference(t, is_epr, spacing=gpu[1][t]) for t in range(len(tris))]
        out[is_epr] = (gpu, refs, at_s)
    return b, kinds, out


TECH = pytest.mark.parametrize("is_epr", [0, 1], ids=["vir", "epr"])


@TECH
def test_counts_match_reference(batches, is_epr):
    b, kinds, out = batches
    (counts, spacing, capped, offsets, points), refs, at_s = out[is_epr]
    n = len(counts)
    # (1) at the kernel's own spacing: only float32 arithmetic of the lattice walk differs
    rc = np.array([r.count for r in at_s])
    safe = np.array([r.margin.value >= 1 for r in at_s])
    bad = np.nonzero(safe & (rc != counts))[0]
    assert len(bad) == 0, [(int(t), kinds[t], int(counts[t]), int(rc[t])) for t in bad[:10]]
    assert (~safe).sum() <= 0.05 * n, f"{(~safe).sum()} borderline of {n}"
    # (2) the whole pipeline in float64, where not capped and not borderline
    rc = np.array([r.count for r in refs])
    capped_ref = np.array([r.capped for r in refs])
    safe = np.array([r.margin.value >= 1 for r in refs]) & ~capped_ref
    bad = np.nonzero(safe & (rc != counts))[0]
    assert len(bad) == 0, [(int(t), kinds[t], int(counts[t]), int(rc[t]), refs[t].margin) for t in bad[:10]]
    borderline = (~np.array([r.margin.value >= 1 for r in refs])).sum()
    assert borderline <= 0.05 * n, f"{borderline} borderline of {n}"
    # capped triangles: the kernel's counter agrees with the port (no borderline in this batch's caps)
    assert capped == int(capped_ref.sum())


@TECH
def test_emit_lanes_match_the_scalar_code(device, batches, is_epr):
    """emit_points' rows in float8 lanes write the same points, bit for bit, as lattice_point one
    cell at a time (forced with -DEPR_VECTOR_EXACT=0), on the random batch."""
    b = batches[0]
    lanes = b.run(device, is_epr)[4]
    scalar = b.run(device, is_epr, extra=("-DEPR_VECTOR_EXACT=0",))[4]
    assert len(lanes) > 1000
    assert np.array_equal(lanes.view(np.uint8), scalar.view(np.uint8))


@TECH
def test_reach_masks_match_reference(batches, is_epr):
    """count_points' reach mask per triangle: exactly the slots the float64 port keeps (the
    group's, less, for EPR, those whose texel centers cannot see the triangle and those the count
    writes itself), where no decision was borderline; and for EPR the cull has something to do in
    this batch."""
    b, kinds, out = batches
    refs = out[is_epr][1]
    checked = dropped = 0
    written = [t for t, r in enumerate(refs) if r.reach is not None]  # degenerate ones write none
    for t in written:
        r = refs[t]
        if r.margin.value < 1:
            continue
        got = [k for k in range(len(b.meta)) if (b.reach[is_epr][t, k >> 5] >> (k & 31)) & 1]
        assert got == r.reach, (t, kinds[t], got, r.reach)
        served = [k for k in range(len(b.meta)) if b.meta[k, 0] > 0 and b.meta[k, 2] != b.tris[t, 3]]
        dropped += len(served) - len(got)
        checked += 1
    assert checked >= 0.9 * len(written)
    cfg = b.plan
    assert (dropped > 0) == bool(is_epr and (cfg.reach_cull or cfg.direct_centers))


@pytest.mark.parametrize("density", [0.0, 0.003, 0.03, 0.3, 1.0, "map0", "map1", "map2"])
def test_read_mask_keeps_the_spacing(device, density):
    """With a read mask (random texels read, or every texel of one cube map and none of the
    others), a triangle that still gets points gets exactly the spacing, count and (within it)
    reach mask it gets without one: the maps that are read get the same points. Each non-own
    triangle is its own sampling group here, so the groups' spheres are tight and the maps whose
    masks they miss are left for last (triangle_spacing); with one map read, a triangle nearer
    another map takes its spacing from that unread one."""
    pos, tris, _ = random_triangles(4321)
    tris = tris.copy()
    own = tris[:, 3] >= 100
    tris[~own, 3] = 4 + np.arange(int((~own).sum()))  # objects 4.. (below the reflectors' 100..103)
    b = Batch(pos, tris, REFL, META, eye=(0.1, -0.05, 0.2), eye_angle=0.004, max_points=4096)
    c0, s0, _, _, _ = b.run(device, 1, emit=False)
    r0 = b.reach[1].copy()
    if isinstance(density, str):  # every texel of map k, none of the others'
        k = int(density[3:])
        read = np.zeros(b.n_texels, np.uint32)
        read[b.offsets[k]:b.offsets[k] + 6 * int(META[k, 0]) ** 2] = 1
    else:
        read = (np.random.default_rng(int(density * 1e4)).uniform(size=b.n_texels) < density).astype(np.uint32)
    c1, s1, _, _, _ = b.run(device, 1, emit=False, read=read)
    r1 = b.reach[1]
    kept = c1 > 0
    assert np.array_equal(s1[kept].view(np.uint32), s0[kept].view(np.uint32))
    assert np.array_equal(c1[kept], c0[kept])
    assert not (r1[kept] & ~r0[kept]).any()
    if density == 0.0:
        assert not c1.any() and b.direct[1] == 0
    elif density == 1.0:  # every texel read: the same points (a wide pair with no center leaves its reach mask)
        if b.plan.direct_centers:
            assert np.array_equal(c1, c0)
        else:
            # wide pairs (a sphere over REACH_BIG_TEXELS, 4 texels without direct texels) skip the box
            # test without a mask: a triangle all of whose maps are such pairs with no texel center
            # keeps its points (which write nothing) without one and is dropped only with it
            assert not (c1 > c0).any()
    elif isinstance(density, str) or density < 0.1:
        assert 0 < kept.sum() < (c0 > 0).sum()  # the mask left some triangles out, not all


def test_direct_texels_match_reference(batches):
    """The texels EPR's count_points writes itself (pairs within a box of direct_centers texel
    centers): exactly the float64 port's set wherever no triangle touching a texel was borderline,
    at its distance (relative 1e-5) and its color at the hit (one 8-bit step, float32 rounding of
    the barycentrics); nothing else in the poisoned atlas is written. VIR writes nothing here."""
    b, kinds, out = batches
    if b.plan.direct_centers == 0:
        pytest.skip("direct texels turned off for this run (--epr-config)")
    if not b.plan.use64:
        pytest.skip("the batch's atlas holds 64-bit words (the fallback's planes are tested by the renders)")
    refs = out[1][1]
    assert b.direct[0] == 0 and np.all(b.atlas[0] == np.iinfo(np.uint64).max)
    best: dict = {}   # texel -> (dist, color) of the nearest reference write
    unsure = set()    # texels a borderline triangle may or may not write
    for t, r in enumerate(refs):
        if r.margin.value < 1:
            # the kernel may take other pairs for direct ones: any pair the size test would skip, and
            # boxes a row or column over the limit (a box edge at a borderline floor/ceil)
            meta = b.meta.astype(np.int64)
            meta[:, 1] = b.offsets
            every = R._count_points(b.pos, b.tris[t], b.refl, meta, b.eye, b.eye_angle, b.density, b.max_points,
                                    True, direct_centers=2 * b.plan.direct_centers + 64, color=b.colors,
                                    big_texels=math.inf)
            unsure.update(dt.index for dt in every.direct)
        for dt in r.direct:
            if not dt.sure or r.margin.value < 1:
                unsure.add(dt.index)
            elif dt.index not in best or dt.dist < best[dt.index][0]:
                best[dt.index] = (dt.dist, dt.color, best.get(dt.index, (np.inf,))[0])
            else:
                best[dt.index] = (*best[dt.index][:2], min(best[dt.index][2], dt.dist))
    atlas = b.atlas[1]
    written = np.nonzero(atlas != np.iinfo(np.uint64).max)[0]
    assert len(best) >= 50, "the batch must exercise the direct writes"
    assert b.direct[1] >= len(written)  # every write counted (a texel may be written more than once)
    got = set(written.tolist()) - unsure
    assert got == set(best) - unsure, (sorted(got ^ (set(best) - unsure))[:10])
    dist = (atlas[written] >> np.uint64(32)).astype(np.uint32).view(np.float32)
    color = (atlas[written] & np.uint64(0xFFFFFFFF)).astype(np.uint32)
    checked = 0
    for i, d, c in zip(written.tolist(), dist, color):
        if i in unsure:
            continue
        ref_d, ref_c, second = best[i]
        assert abs(float(d) - ref_d) <= 1e-5 * ref_d, (i, float(d), ref_d)
        if second - ref_d > 1e-4 * ref_d:  # the nearest surface is not in doubt: its color
            q = np.rint(np.clip(ref_c, 0, 1) * 255)
            got_c = np.array([c & 255, (c >> 8) & 255, (c >> 16) & 255], float)
            assert np.abs(got_c - q).max() <= 1, (i, got_c, q)
            checked += 1
    assert checked >= 0.9 * len(best)


@TECH
def test_spacing_matches_reference(batches, is_epr):
    b, kinds, out = batches
    (counts, spacing, *_), refs, _ = out[is_epr]
    rs = np.array([r.spacing for r in refs])
    capped = np.array([r.capped for r in refs])
    assert np.array_equal(rs > 0, spacing > 0)
    m = (rs > 0) & ~capped
    rel = np.abs(spacing[m] - rs[m]) / rs[m]
    assert rel.max() <= 1e-5, (rel.max(), kinds[m][np.argmax(rel)])
    # over the cap: no points at all (the renderer rasterizes it), never a coarser lattice
    assert capped.any(), "the batch's huge triangle is over the cap"
    for t in np.nonzero(capped)[0]:
        assert spacing[t] == 0 and counts[t] == 0
    assert counts.max() <= b.max_points


@TECH
def test_point_positions_match_reference(batches, is_epr):
    b, kinds, out = batches
    (counts, spacing, capped, offsets, points), _, at_s = out[is_epr]
    checked = 0
    for t in range(len(counts)):
        r = at_s[t]
        if r.margin.value < 1 or r.count != counts[t] or counts[t] == 0:
            continue
        P, C, cells = R._emit_points(b.pos, b.colors, r, bool(is_epr))
        got = points[offsets[t]:offsets[t + 1]]
        f = r.lattice
        tol = 64 * R.F32_EPS * (np.abs(f.A).max() + f.L + r.spacing)
        err = np.abs(got["pos"][:, :3] - P).max()
        assert err <= tol, (t, kinds[t], err, tol)
        assert np.all(got["pos"][:, 3] == spacing[t])
        # the float32 cross product of a sliver's edges is good to ~eps |AB| |AC| = eps L^2 / (L h)
        # of its length: the normal's error grows with the aspect L/h
        assert np.abs(got["normal"][:, :3] - f.n).max() <= 64 * R.F32_EPS * (1 + f.L / f.h)
        assert np.abs(got["axis_u"][:, :3] - f.u).max() <= 64 * R.F32_EPS
        assert np.all(got["triangle"] == t) and np.all(got["object"] == b.tris[t, 3])
        # colors: RGBA8 of the interpolated color, within one step of rounding
        gc = np.stack([(got["color"] >> (8 * i)) & 255 for i in range(4)], -1).astype(int)
        rc = np.stack([(R.pack_rgba8(C) >> (8 * i)) & 255 for i in range(4)], -1).astype(int)
        assert np.abs(gc - rc).max() <= 1, (t, kinds[t])
        checked += 1
    assert checked >= 0.5 * np.count_nonzero(counts)


@TECH
def test_degenerate_give_at_most_one_point_and_no_nan(batches, is_epr):
    b, kinds, out = batches
    counts, spacing, capped, offsets, points = out[is_epr][0]
    for kind in ("repeated", "point", "collinear"):
        m = kinds == kind
        assert counts[m].max() <= 1, kind
        assert np.all(spacing[m] >= 0) and np.all(np.isfinite(spacing[m])), kind
    # below one cell: one point, not zero (they may still be the only sample of something visible)
    tiny = (kinds == "tiny") & (spacing > 0)
    assert np.all(counts[tiny] == 1)
    for name in ("pos", "axis_u", "normal"):
        assert np.all(np.isfinite(points[name])), name
    assert np.all(counts <= b.max_points)
    assert np.all(points["triangle"] < len(counts))


@TECH
def test_own_and_facing_away_triangles_get_no_points(device, batches, is_epr):
    b, kinds, out = batches
    counts, spacing, *_ = out[is_epr][0]
    refs = out[is_epr][1]
    # an 'own' triangle sits 0.25 from its reflector, facing it: without the own-object skip it
    # would get that reflector's (fine) spacing. Its spacing must be exactly what the others give.
    for t in np.nonzero(kinds == "own")[0]:
        assert spacing[t] == 0 or spacing[t] >= 0.999 * refs[t].spacing
    P, T = away_triangles(77)
    c, s, *_ = Batch(P, T, REFL, META).run(device, is_epr, emit=False)
    assert np.all(c == 0) and np.all(s == 0)
    # the same triangles wound the other way face every center: they get points
    T2 = T.copy()
    T2[:, [1, 2]] = T[:, [2, 1]]
    b2 = Batch(P, T2, REFL, META)
    c2, s2, *_ = b2.run(device, is_epr, emit=False)
    # (EPR: or the count wrote every map's texels itself, leaving no map to its points; either: or
    # it is over the cap, no points and its maps kept, for the renderer to rasterize it)
    over_cap = (c2 == 0) & (s2 == 0) & (b2.reach[is_epr] != 0).any(axis=1)
    assert np.all((c2 > 0) | (is_epr & (b2.reach[is_epr] == 0).all(axis=1)) | over_cap)
    assert np.mean(c2 > 0) > 0.5
    # the object of the nearest reflector only: skipped for it, sampled for the others (EPR: or
    # not at all, when the count writes every other map's texels itself)
    own = T2.copy()
    own[:, 3] = 100
    c3, s3, *_ = Batch(P, own, REFL, META).run(device, is_epr, emit=False)
    assert np.all((s3 >= s2) | (is_epr & (s3 == 0)))
    assert np.mean(s3 > 0) > 0.5


@TECH
def test_sliver_cost_bound(batches, is_epr):
    """count <= area/s^2 + L/s + 2 rows, rows = max(ceil(h/s), 1).

    Row j's cells are [floor(ul/s), ceil(ur/s)): fewer than w_j/s + 2 of them (w_j = ur - ul, the
    width at the bottom of the strip), and max(., 1) <= w_j/s + 2 too. The widths shrink with v,
    so sum_j w_j s (a left Riemann sum of the width) is at most area + L s. Summing,
    count < area/s^2 + L/s + 2 rows."""
    b, kinds, out = batches
    counts, spacing, *_ = out[is_epr][0]
    refs = out[is_epr][2]
    worst = 0.0
    for t in np.nonzero(counts)[0]:
        f, s = refs[t].lattice, float(spacing[t])
        rows = max(math.ceil(f.h / s), 1)
        bound = 0.5 * f.L * f.h / s ** 2 + f.L / s + 2 * rows
        assert counts[t] <= bound * (1 + 1e-5) + 1e-3, (t, kinds[t], int(counts[t]), bound)
        if kinds[t] == "sliver":
            worst = max(worst, counts[t] / (f.L / s + 2 * rows))
    # a sliver costs its length, not its length squared
    assert worst <= 1.01


def _square_cover(samples, pts, s, tol):
    """Per sample: is it inside some point's footprint square (side s, axes u and n x u)?"""
    P = pts["pos"][:, :3].astype(np.float64)
    u = pts["axis_u"][:, :3].astype(np.float64)
    v = np.cross(pts["normal"][:, :3].astype(np.float64), u)
    d = samples[:, None, :] - P[None, :, :]
    du = np.abs(np.einsum("spk,pk->sp", d, u))
    dv = np.abs(np.einsum("spk,pk->sp", d, v))
    half = 0.5 * s + tol
    return np.any((du <= half) & (dv <= half), axis=1)


def _dense_samples(a, b, c, n=24):
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    m = i + j <= n
    w1, w2 = i[m] / n, j[m] / n
    inner = a + w1[:, None] * (b - a) + w2[:, None] * (c - a)
    t = np.linspace(0, 1, 4 * n)[:, None]
    edges = np.concatenate([a + t * (b - a), b + t * (c - b), c + t * (a - c)])
    return np.concatenate([inner, edges])


def test_epr_footprints_tile_the_triangle(batches):
    """Watertight: every point of the triangle lies in the footprint of one of its EPR points."""
    b, kinds, out = batches
    counts, spacing, capped, offsets, points = out[1][0]
    checked = 0
    for t in np.nonzero((counts > 0) & (counts <= 1500))[0]:
        a, bb, c = (b.pos[i].astype(np.float64) for i in b.tris[t, :3])
        pts = points[offsets[t]:offsets[t + 1]]
        s = float(spacing[t])
        tol = 1e-4 * s + 32 * R.F32_EPS * (np.abs(a).max() + np.linalg.norm(bb - a) + np.linalg.norm(c - a))
        smp = _dense_samples(a, bb, c)
        ok = _square_cover(smp, pts, s, tol)
        assert ok.all(), (t, kinds[t], int((~ok).sum()))
        # and the footprints are in the triangle's plane (float64 normal of the float32 vertices)
        nrm = out[1][2][t].lattice.n
        assert np.abs((pts["pos"][:, :3] - a) @ nrm).max() <= tol + 1e-6 * s
        checked += 1
    assert checked > 60  # triangles the count writes wholly itself (across faces too) have no points


def test_vir_points_lie_on_their_triangle(batches):
    b, kinds, out = batches
    counts, spacing, capped, offsets, points = out[0][0]
    for t in np.nonzero(counts)[0][::3]:
        a, bb, c = (b.pos[i].astype(np.float64) for i in b.tris[t, :3])
        pts = points[offsets[t]:offsets[t + 1]]["pos"][:, :3].astype(np.float64)
        scale = np.abs(a).max() + np.linalg.norm(bb - a) + np.linalg.norm(c - a)
        d = [np.linalg.norm(R._closest_on_triangle(p, a, bb, c) - p) for p in pts[:: max(1, len(pts) // 50)]]
        assert max(d) <= 64 * R.F32_EPS * scale, (t, kinds[t])


def test_huge_triangle_respects_the_real_cap(device):
    """A 1e4-unit triangle next to a 512^2 cube map asks for ~1e13 points: it is over the cap,
    so it gets none (the renderer rasterizes it); the reference says the same."""
    P = np.array([[-5e3, -0.05, -5e3], [5e3, -0.05, -5e3], [0.0, -0.05, 5e3]], F32)
    T = np.array([[0, 2, 1, 0]], np.uint32)  # faces +y, toward the center at the origin
    refl = np.array([[0.0, 0.0, 0.0, 0.01]], F32)
    meta = np.array([[512, 0, 9, 0]], np.uint32)
    for is_epr in (0, 1):
        b = Batch(P, T, refl, meta, max_points=MAX_POINTS_PER_TRIANGLE)
        c, s, capped, *_ = b.run(device, is_epr, emit=False)
        assert capped == 1 and c[0] == 0 and s[0] == 0
        assert b.reference(0, is_epr).capped


hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

coord = st.floats(-4, 4, allow_nan=False, width=32)
vec = st.tuples(coord, coord, coord)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tris=st.lists(st.tuples(vec, vec, vec, st.integers(0, 3)), min_size=1, max_size=24),
       scale=st.sampled_from([1e-6, 1e-3, 1.0, 30.0]), is_epr=st.integers(0, 1),
       max_points=st.sampled_from([1, 7, 64, 4096]))
def test_property_counts_exact_and_capped(device, tris, scale, is_epr, max_points):
    """Any triangles (duplicated vertices included): counts within the cap, exact at the
    kernel's spacing except borderline, finite spacing and points."""
    base = np.array([t[0] for t in tris], np.float64)
    P = np.array([[t[0], t[1], t[2]] for t in tris], np.float64)
    P = (base[:, None, :] + (P - base[:, None, :]) * scale).reshape(-1, 3)
    T = np.zeros((len(tris), 4), np.uint32)
    T[:, :3] = np.arange(3 * len(tris)).reshape(-1, 3)
    T[:, 3] = [100 + t[3] for t in tris]
    b = Batch(P, T, REFL, META, max_points=max_points)
    counts, spacing, capped, offsets, points = b.run(device, is_epr)
    assert np.all(counts <= max_points)
    assert np.all(np.isfinite(spacing)) and np.all(spacing >= 0)
    for name in ("pos", "axis_u", "normal"):
        assert np.all(np.isfinite(points[name]))
    for t in range(len(tris)):
        r = b.reference(t, is_epr, spacing=spacing[t])
        if r.margin.value >= 1:
            assert r.count == counts[t], (t, r.margin)


# ---------------------------------------------------------------------------------------------
# the whole renderer
# ---------------------------------------------------------------------------------------------

SIZE = (80, 60)


def _scene(name):
    if name == "default":
        return epr.load_scene("default")
    return epr.load_scene(str(SCENES / f"{name}.toml"))


_frames: dict = {}


def render(device, name, technique, res, frame=0, **kw):
    key = (name, technique, res, frame, tuple(sorted(kw.items())))
    if key not in _frames:
        r = epr.Renderer(_scene(name), technique=technique, cube_res=res, size=SIZE, device=device, **kw)
        _frames[key] = (r, r.render(frame))
    return _frames[key]


def compare_to_mvr(mvr_cube, cube, tol=1e-2, empty_only=False):
    """(agree, holes, covered): texels of MVR's map whose distance the technique matches within
    tol (relative); texels MVR covers that the technique leaves empty or shows farther (empty
    only, with empty_only)."""
    dm, _ = decode(mvr_cube)
    dt, _ = decode(cube)
    cov = np.isfinite(dm)
    agree = cov & (np.abs(dt - dm) <= tol * dm)
    holes = cov & (~np.isfinite(dt) if empty_only else ~(dt <= dm * (1 + tol)))
    return int(agree.sum()), int(holes.sum()), int(cov.sum())


CASES = [("default", 32), ("default", 64), ("points_wall", 64), ("points_wall", 32)]


def compare_frames(mvr, got, empty_only=False):
    agree = holes = covered = 0
    for k in range(len(mvr.cubemaps)):
        a, h, c = compare_to_mvr(mvr.cubemaps[k], got.cubemaps[k], empty_only=empty_only)
        agree, holes, covered = agree + a, holes + h, covered + c
    assert covered > 0
    return agree, holes, covered


@pytest.mark.parametrize("technique", ["vir", "epr"])
@pytest.mark.parametrize("name,res", CASES)
def test_cube_maps_match_mvr(device, name, res, technique):
    """On the full meshes (LOD off: it changes the geometry on purpose, see the next test) the
    point techniques show what MVR shows."""
    _, mvr = render(device, name, "mvr", res)
    _, got = render(device, name, technique, res, lod=False)
    agree, holes, covered = compare_frames(mvr, got)
    assert agree >= 0.99 * covered, f"{technique} agrees on {agree / covered:.4f} of {covered} texels"
    assert holes <= 0.001 * covered, f"{technique}: {holes} holes of {covered}"
    if technique == "epr":
        assert got.stats["empty_lookups"] == 0
        assert got.stats["reflective_pixels"] > 0


@pytest.mark.parametrize("technique", ["vir", "epr"])
@pytest.mark.parametrize("name,res", CASES)
def test_cube_maps_with_lod_match_mvr(device, name, res, technique):
    """With levels of detail (the default) silhouettes may move by the chosen levels' error, at
    most lod_tolerance (1) smallest texels: a texel whose center ray passes that close to an edge
    may show the surface behind. Nothing MVR covers is left empty (the levels are closed), and
    distances agree elsewhere."""
    _, mvr = render(device, name, "mvr", res)
    _, got = render(device, name, technique, res, lod=True, lod_tolerance=1.0)
    agree, _, covered = compare_frames(mvr, got)
    _, empty, _ = compare_frames(mvr, got, empty_only=True)
    assert agree >= 0.98 * covered, f"{technique} agrees on {agree / covered:.4f} of {covered} texels"
    assert empty <= 0.001 * covered, f"{technique}: {empty} empty texels of {covered}"
    if technique == "epr":
        assert got.stats["empty_lookups"] == 0
        assert got.stats["reflective_pixels"] > 0


def same_distances_colors_moved(mvr, off, on):
    """Two EPR frames that must cover the same texels at bit-identical distances (asserted): (texels
    covered, texels whose color moved, mean 8-bit color error against MVR off, on)."""
    moved = covered = 0
    err = {"off": [], "on": []}
    for m, a, b in zip(mvr.cubemaps, off.cubemaps, on.cubemaps):
        assert np.array_equal(a >> np.uint64(32), b >> np.uint64(32))
        dm, cm = decode(m)
        da, ca = decode(a)
        _, cb = decode(b)
        seen = np.isfinite(da)
        covered += int(seen.sum())
        moved += int((ca[seen] != cb[seen]).any(axis=-1).sum())
        both = seen & np.isfinite(dm)
        err["off"].append(np.abs(ca[both].astype(float) - cm[both]).ravel())
        err["on"].append(np.abs(cb[both].astype(float) - cm[both]).ravel())
    e_off, e_on = (float(np.concatenate(v).mean()) for v in (err["off"], err["on"]))
    return covered, moved, e_off, e_on


@pytest.mark.parametrize("name,res", [("default", 16), ("default", 64), ("room", 16), ("outside", 16)])
def test_reach_cull_keeps_coverage_and_distances(device, name, res):
    """EPR's reach cull only drops (triangle, map) pairs that write nothing, and the spacing those
    maps asked for: the same texels are covered at bit-identical distances (the high words);
    colors may move by the cell quantization of the coarser spacing, never away from MVR's."""
    _, mvr = render(device, name, "mvr", res)
    _, off = render(device, name, "epr", res, reach_cull=False)
    _, on = render(device, name, "epr", res, reach_cull=True)
    assert on.stats["points"] <= off.stats["points"]
    covered, moved, e_off, e_on = same_distances_colors_moved(mvr, off, on)
    assert covered > 0
    # (with direct texels off, default 16^2: 64 of 3072 once pairs across faces with no center in
    # any face's box were dropped too)
    assert moved <= 0.03 * covered, f"{moved} of {covered} texels changed color"
    assert e_on <= e_off * 1.01 + 0.01, (e_on, e_off)  # mean 8-bit error against MVR


@pytest.mark.parametrize("direct", [64, DIRECT_ALL], ids=["64", "every-pair"])
@pytest.mark.parametrize("fused", [False, True], ids=["three-kernel", "fused"])
@pytest.mark.parametrize("name,res", [("default", 16), ("default", 64), ("room", 16), ("outside", 32)])
def test_direct_texels_keep_coverage_and_distances(device, name, res, fused, direct):
    """The pairs count_points writes itself (direct_centers; every pair it can, as CPUs run it, with
    long box rows walked between their edge planes' bounds) cover the texels the points would, at
    bit-identical distances (the high words); their colors are the vertex colors at the hit instead
    of at a cell's point, so no farther from MVR's on average. Some texels must move."""
    _, mvr = render(device, name, "mvr", res)
    _, off = render(device, name, "epr", res, direct_centers=0, fused=fused)
    _, on = render(device, name, "epr", res, direct_centers=direct, fused=fused)
    assert off.stats["texels_direct"] == 0 < on.stats["texels_direct"]
    assert on.stats["points"] < off.stats["points"]
    covered, moved, e_off, e_on = same_distances_colors_moved(mvr, off, on)
    assert covered > 0 and moved > 0
    assert e_on <= e_off * 1.01 + 0.01, (e_on, e_off)  # mean 8-bit error against MVR


@pytest.mark.parametrize("fused", [False, True], ids=["three-kernel", "fused"])
@pytest.mark.parametrize("name,res", [("default", 16), ("default", 64), ("points_wall", 32), ("points_shell", 64),
                                      ("room", 16), ("inside", 32), ("outside", 64), ("mirrored", 32)])
@pytest.mark.parametrize("technique", ["epr", "vir"])
def test_splat_lanes_agree_bitwise(device, name, res, fused, technique):
    """The vector splat (runs of eight points in lanes: a triangle's points with its cube maps one
    after another, or, EPR, a lone point with eight maps a pass; the scalar code's expressions lane
    by lane, the rest of the cases handed to the scalar code) writes exactly what the scalar loop
    does."""
    if name != "default" and not (SCENES / f"{name}.toml").exists():
        pytest.skip(f"{name}.toml not there")
    _, one = render(device, name, technique, res, splat_lanes=1, fused=fused)
    _, eight = render(device, name, technique, res, splat_lanes=8, fused=fused)
    assert one.stats["texels_written"] == eight.stats["texels_written"] > 0
    for a, b in zip(one.cubemaps, eight.cubemaps):
        assert np.array_equal(a, b)


ALL_SCENES = [("default", 0), ("default", 7), ("points_wall", 0), ("points_wall", 3), ("points_shell", 0),
              ("room", 0), ("room", 2), ("inside", 1), ("outside", 0), ("mirrored", 0)]


@pytest.mark.parametrize("name,frame", ALL_SCENES)
def test_epr_never_more_points_than_vir(device, name, frame):
    if name not in ("default",) and not (SCENES / f"{name}.toml").exists():
        pytest.skip(f"{name}.toml not there")
    rv, fv = render(device, name, "vir", 32, frame)
    re_, fe = render(device, name, "epr", 32, frame)
    assert fe.stats["points"] <= fv.stats["points"]
    if rv.plan.fused:
        return  # the spacings below live in the three-kernel path's buffers
    _, sv = rv.technique.read_counts()
    _, se = re_.technique.read_counts()
    sampled = se > 0
    assert np.all(se[sampled] >= sv[sampled])  # per triangle: EPR's spacing is never finer
    # a triangle over the cap at VIR's spacing VIR rasterizes (spacing 0), while EPR's coarser
    # spacing may fit it under the cap: EPR samples it (a GPU's plan does so on room's walls)
    vir_capped = np.zeros(len(sv), bool)
    vir_capped[rv.technique.read_capped(fv.stats["capped_triangles"])] = True
    assert not np.any(vir_capped & (sv > 0))
    if re_.plan.reach_cull or re_.plan.direct_centers:
        # EPR also skips the triangles no texel center of any map sees, or whose texels the count wrote
        assert np.all((sv > 0)[sampled] | vir_capped[sampled])
    else:
        assert np.array_equal(sampled & ~vir_capped, sv > 0)


@pytest.mark.parametrize("technique", ["vir", "epr"])
def test_bitwise_deterministic_and_atomics_paths_agree(device, technique):
    if not device.caps.int64_atomics:
        pytest.skip("no 64-bit atomics on this device")
    outs = []
    for atomics in ("64", "64", "fallback", "fallback"):
        r = epr.Renderer(_scene("points_wall"), technique=technique, cube_res=32, size=SIZE, device=device,
                         atomics=atomics)
        outs.append(r.render(1))
    ref = outs[0]
    for f in outs[1:]:
        for a, b in zip(ref.cubemaps, f.cubemaps):
            assert np.array_equal(a, b)
        assert np.array_equal(ref.eye_words, f.eye_words)
        assert np.array_equal(ref.image.view(np.uint32), f.image.view(np.uint32))


def test_capped_triangles_counted_and_rasterized(device, monkeypatch):
    """With the cap lowered to 64 points, the big room walls are over it: the stats count exactly
    the triangles the float64 port caps, those get no points (no triangle is sampled coarser), no
    warning is given, and they are rasterized instead: the cube maps cover every texel the
    uncapped VIR covers."""
    scene = _scene("points_wall")
    full = epr.Renderer(scene, technique="vir", cube_res=32, size=SIZE, device=device, fused=False).render(1)
    monkeypatch.setattr(epr.points, "MAX_POINTS_PER_TRIANGLE", 64)
    r = epr.Renderer(scene, technique="vir", cube_res=32, size=SIZE, device=device, fused=False)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        f0 = r.render(0)
        f1 = r.render(1)
    assert not [x for x in w if issubclass(x.category, RuntimeWarning)]
    assert f0.stats["capped_triangles"] > 0 and f1.stats["capped_triangles"] > 0
    offs, sp = r.technique.read_counts()
    counts = np.diff(offs.astype(np.int64))
    assert counts.max() <= 64
    assert int((counts == 0).sum()) >= f1.stats["capped_triangles"]
    # frame 1 is the last rendered: recount with the port
    pos, tris = r.geometry.read_positions(), r.geometry.tris_host
    refl, meta, _ = R.reflector_tables(scene, 1, [32] * len(scene.reflectors))
    refs = [R._count_points(pos, tris[t], refl.astype(F32), meta, np.zeros(3, F32), F32(r.eye_pixel_angle),
                            F32(1.0), 64, False) for t in range(len(tris))]
    n_capped = sum(x.capped for x in refs)
    border = sum(x.margin.value < 1 for x in refs)
    assert abs(f1.stats["capped_triangles"] - n_capped) <= border
    for a, b in zip(full.cubemaps, f1.cubemaps):
        lost = (a != epr.cubemap.EMPTY) & (b == epr.cubemap.EMPTY)
        assert lost.sum() == 0, lost.sum()


def test_fallback_recount_caps_from_zero(device, monkeypatch):
    """The two-pass fallback runs EPR's count again in its payload pass (for its direct texels); its
    capped triangles go to a list indexed by a counter, which must start from zero there too (it
    was never reset: uninitialized memory, growing frame by frame, it wrote past the list; PoCL
    segfaulted in test_readmask's extreme_mirror_floor case). So each pass caps the same count and
    the cube maps are the 64-bit path's."""
    monkeypatch.setattr(epr.points, "MAX_POINTS_PER_TRIANGLE", 64)
    scene = _scene("points_wall")
    # the recount runs where the count writes texels (direct_centers > 0): 64 leaves the wide pairs to points
    kw = dict(technique="epr", cube_res=32, size=SIZE, device=device, fused=False, direct_centers=DIRECT_SMALL)
    fallback = epr.Renderer(scene, atomics="fallback", **kw)
    for frame in (0, 1, 1):
        f = fallback.render(frame)
        assert f.stats["capped_triangles"] > 0 and fallback.technique._recount is not None
        recounted = np.empty(4, np.uint32)
        cl.enqueue_copy(device.queue, recounted, fallback.technique._recount_buffers()[3])
        assert recounted[0] == f.stats["capped_triangles"], frame
    if device.caps.int64_atomics:
        one_pass = epr.Renderer(scene, atomics="64", **kw).render(1)
        for a, b in zip(one_pass.cubemaps, f.cubemaps):
            assert np.array_equal(a, b)


@pytest.mark.parametrize("platform,kind,runs", [("Portable Computing Language", "cpu", POCL_DRIVER_GROUP),
                                                ("Intel(R) OpenCL", "cpu", 0), ("Portable Computing Language", "gpu", 0)])
def test_pocl_cpu_never_chooses_the_work_group(platform, kind, runs):
    """The plan's device-problem rule: on PoCL's CPU driver the driver's work group (work_group=0)
    becomes POCL_DRIVER_GROUP, said in the plan; elsewhere, and for an explicit size, the value stays."""
    from types import SimpleNamespace

    from epr.config import RenderConfig
    from epr.device import Capabilities, Features
    from epr.plan import KernelPlan

    caps = Capabilities(name="cpu", platform=platform, kind=kind, int64_atomics=True, global_mem_bytes=1 << 30,
                        max_alloc_bytes=1 << 28, max_work_group_size=4096, compute_units=2)
    dev = SimpleNamespace(caps=caps, features=Features(compiler="clang 15", opencl_c=120, clang_math=True,
                                                       clang_vectors=True, clang_cas=True, ctz=True, optimized=True))
    plan = KernelPlan.resolve(RenderConfig(technique="epr", work_group=0, fused=True), dev)
    assert plan.work_group == runs
    knob = plan.describe()["knobs"]["work_group"]
    assert knob["source"] == ("device problem" if runs else "user")
    assert ("work_group" in plan.describe()["device_problems"]) == bool(runs)
    assert KernelPlan.resolve(RenderConfig(technique="epr", work_group=32), dev).work_group == 32


@pytest.mark.parametrize("fused", [False, True], ids=["three-kernel", "fused"])
def test_driver_work_group_renders_the_same_bits(device, fused):
    """work_group=0 (the driver's choice) with EPR's float8 splats: on PoCL the driver chose groups of
    2000-4000 items for epr_splat_points8 / epr_generate_splat8 (3.4 / 7 KB of private data an
    item, all on one 8 MiB worker stack) and segfaulted; the plan's rule gives those launches
    POCL_DRIVER_GROUP. Same bits as groups of 64 (work groups never change them)."""
    kw = dict(technique="epr", cube_res=64, size=SIZE, device=device, fused=fused, splat_lanes=8, direct_centers=0)
    driver = epr.Renderer(_scene("default"), work_group=0, **kw)
    f = driver.render(0)
    assert f.stats["points"] > 0
    if driver.plan.problems:
        assert driver.plan.work_group == POCL_DRIVER_GROUP
    g = epr.Renderer(_scene("default"), work_group=64, **kw).render(0)
    for a, b in zip(f.cubemaps, g.cubemaps):
        assert np.array_equal(a, b)
    assert np.array_equal(f.image.view(np.uint32), g.image.view(np.uint32))


def test_reflector_inside_its_own_closed_box_sees_the_room(device):
    """points_shell: the reflector is an inward-facing box around its own center. Its triangles
    face the center and would hide everything; they must stay out of its own cube map."""
    scene = _scene("points_shell")
    k = scene.reflectors.index(next(i for i, o in enumerate(scene.objects) if o.name == "shell"))
    half_diag = scene.objects[scene.reflectors[k]].mesh.bounding_radius
    _, mvr = render(device, "points_shell", "mvr", 32)
    for technique in ("vir", "epr"):
        r, f = render(device, "points_shell", technique, 32)
        d, _ = decode(f.cubemaps[k])
        assert np.all(np.isfinite(d)), technique  # the room closes around it
        assert d.min() > 1.5 * half_diag, technique  # what it sees is the room, not its own inside
        a, h, c = compare_to_mvr(mvr.cubemaps[k], f.cubemaps[k])
        assert h == 0 and a >= 0.99 * c
        # the point buffer: the only reflector's own triangles get no spacing, hence no points
        if r.plan.fused:
            continue
        _, sp = r.technique.read_counts()
        obj = scene.reflectors[k]
        own = r.geometry.tris_host[r.technique.tri_ids, 3] == obj  # per listed triangle
        if len(scene.reflectors) == 1:
            # it can land in no cube map, so it is not even listed (else it would get no spacing)
            assert not own.any() and np.all(sp[own] == 0)
