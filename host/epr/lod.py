"""Levels of detail for the point techniques: fewer triangles where a cube map cannot tell.

A reflection in a 16² cube map shows an object a metre away at a few centimetres a texel, yet
the object may be tessellated to millimetres: every triangle still costs a point (and a point
costs a splat per cube map), so the point techniques become bound by the triangle count, not by
the resolution they need. Each smooth mesh with enough faces is welded by position (files arrive
as STL soups or split along UV seams) and gets coarser versions made by quadric edge-collapse
decimation (`fast_simplification`), each about a quarter of the faces of the one before. Each
level is measured against the full mesh on the surface, both ways (dense samples on the faces,
each to the nearest part of the other surface facing the same way), and kept only while its
area stays within AREA_TOLERANCE of the full mesh's: a level that dropped a surface is rejected
with every coarser one. Every frame each object takes, for each cube map it can reach, the
coarsest level whose error is within `lod_tolerance` of the smallest texel it can land in there
(texel size grows with the distance from the cube map's center); the distinct (object, level)
pairs in use are the frame's sampling groups, each splatted only into the maps that chose it
(or, with `lod_per_map` off, one level per object: the finest any of its maps needs). The eye's
own pass and MVR always draw the full meshes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

LOD_MIN_FACES = 256  # meshes with fewer faces keep only their full level
LOD_RATIO = 4        # each level has about a quarter of the faces of the one before
LOD_COARSEST = 32    # no level with fewer faces than this
# A cube map's smallest texel, at a face corner, subtends a third of the face-center texel's
# angle 2/res (the gnomonic projection's squeeze, as in VIR's spacing).
SMALLEST_TEXEL = 2.0 / 3.0
# fast_simplification's aggressiveness (its default, 7, left errors of a mesh's own radius on the
# finely turned lathes of the full-size breakfast room: 58 mm on a 4 cm table leg; 3 gave 2 mm)
LOD_AGGRESSION = 3.0
# Meshes are decimated scaled to this radius, so they get the same levels whatever the file's
# units. (At 0.1, the size of the breakfast room's objects, the levels are coarser: 22.7K
# triangles sampled on Table 1's frame instead of 36.3K, but a 114-texel sphere then loses a
# silhouette texel at 64^2 at tolerance 0.1, which the coverage tests forbid.)
LOD_UNIT_RADIUS = 1.0
# A level may differ from the full mesh's area by at most this fraction (decimation moves a
# smooth surface's area by far less; a level that dropped faces loses far more).
AREA_TOLERANCE = 0.05
SAMPLE_DENSITY = 1      # surface samples per face of the full mesh, about (plus its vertices)
MAX_SUBDIVISION = 64    # the finest subdivision one face is sampled at
NEIGHBORS = 8           # nearest samples of the other surface whose faces a sample is measured against
WIDE_NEIGHBORS = 96     # ... for a sample none of whose NEIGHBORS' faces faces its way
CANDIDATE_EPS = 1.0     # the nearest-sample search may return samples up to (1 + eps) x farther: candidates only


@dataclass(frozen=True)
class Level:
    vertices: np.ndarray  # (V, 3) float64, the mesh's local frame
    faces: np.ndarray     # (F, 3) int32
    normals: np.ndarray   # (V, 3) float64 unit vertex normals
    error: float          # local units: the largest distance from a point of either surface to the other (SurfaceSamples)
    area_ratio: float = 1.0  # its area over the full mesh's


def mesh_levels(mesh, device) -> list[Level]:
    """The coarser levels of `mesh` (finest first; empty if it gets none), made once per mesh
    (their errors measured on `device`)."""
    cached = getattr(mesh, "_lod_levels", None)
    if cached is None:
        cached = mesh._lod_levels = build_levels(mesh.vertices, mesh.faces, device, getattr(mesh, "smooth", True))
    return cached


def weld(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    """One vertex per distinct position (exact float64 equality; -0.0 is 0.0), and the faces that
    still span three vertices. Meshes arrive split along UV seams and normal creases (OBJ, GLB)
    or as unconnected triangle soups (STL): decimation needs the surface's connectivity, which
    the split copies hide, while the attributes that split them are the full mesh's own."""
    v = np.asarray(vertices, np.float64) + 0.0
    f = np.asarray(faces, np.int64)
    uniq, inverse = np.unique(v, axis=0, return_inverse=True)
    f = inverse.reshape(-1)[f]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return uniq, f[keep]


def build_levels(vertices, faces, device, smooth=True) -> list[Level]:
    """Levels of a mesh, each about a quarter of the faces of the one before, decimated from the
    welded surface. Each is measured against the full mesh on its surface both ways
    (`SurfaceSamples.distance_to`) and kept only while its area stays within AREA_TOLERANCE of the full
    mesh's and every sample of either surface finds the other facing the same way: a level that
    dropped a surface (a face whose corners survived on neighbours, one of two opposite-winding
    twins) is rejected with every coarser one."""
    import fast_simplification

    from .scene import vertex_normals

    f_full = np.asarray(faces, np.int64)
    if not smooth or len(f_full) < LOD_MIN_FACES:
        return []
    v_full = np.asarray(vertices, np.float64)
    full = SurfaceSamples(v_full, f_full)
    src_v, src_f = weld(v_full, f_full)
    unit = max(float(np.abs(v_full).max()), 1e-300) / LOD_UNIT_RADIUS
    levels, target = [], len(f_full) // LOD_RATIO
    while target >= LOD_COARSEST:
        try:
            # at a fixed size: the decimator's thresholds are absolute, the levels must not depend
            # on the file's units
            pts, lf = fast_simplification.simplify(src_v / unit, src_f, target_count=target, agg=LOD_AGGRESSION)
        except (ValueError, RuntimeError, MemoryError) as e:  # a mesh it cannot take: keep what we have
            import warnings
            warnings.warn(f"no coarser level of detail below {len(src_f)} faces for a mesh of {len(f_full)}: {e}",
                          RuntimeWarning, stacklevel=2)
            break
        pts, lf = np.asarray(pts, np.float64) * unit, np.asarray(lf, np.int64)
        if len(lf) == 0 or len(lf) * 3 > len(src_f) * 2:
            break  # it no longer simplifies: stop before making near-copies
        level = SurfaceSamples(pts, lf, full.spacing)
        area = level.area / full.area if full.area > 0 else 0.0
        # always against the full mesh, not the level before
        err = max(full.distance_to(level, device), level.distance_to(full, device))
        if not np.isfinite(err) or abs(area - 1.0) > AREA_TOLERANCE:
            break  # it lost (or folded over) part of the surface: neither it nor a coarser one
        levels.append(Level(pts, lf.astype(np.int32), vertex_normals(pts, lf), err, area))
        src_v, src_f = pts, lf
        target = len(lf) // LOD_RATIO
    return levels


class SurfaceSamples:
    """Dense points on a mesh's surface, each with its face: the mesh's vertices, and per face
    the centroids of its m x m subdivision, m its longest edge over twice `spacing` (the
    default spacing gives about SAMPLE_DENSITY samples per face of this mesh in all)."""

    def __init__(self, vertices, faces, spacing=None):
        from scipy.spatial import cKDTree

        self.v, self.f = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
        tri = self.v[self.f]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        twice = np.linalg.norm(cross, axis=1)
        self.area = float(twice.sum() / 2.0)
        self.normals = np.divide(cross, twice[:, None], out=np.zeros_like(cross), where=twice[:, None] > 0)
        if spacing is None:
            spacing = np.sqrt(max(self.area, 1e-300) / (SAMPLE_DENSITY * max(len(self.f), 1)))
        self.spacing = float(spacing)
        edge = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
        m = np.clip(np.ceil(edge / (2.0 * self.spacing)), 1, MAX_SUBDIVISION).astype(np.int64)
        pts, owner = [], []
        for k in np.unique(m):
            sel = np.nonzero(m == k)[0]
            bary = _subdivision_centroids(int(k))  # (m^2, 3)
            pts.append(np.einsum("sk,fkc->fsc", bary, tri[sel]).reshape(-1, 3))
            owner.append(np.repeat(sel, len(bary)))
        used = np.unique(self.f)
        corner = np.full(len(self.v), -1, np.int64)  # a face of each vertex
        corner[self.f.ravel()] = np.repeat(np.arange(len(self.f)), 3)
        self.points = np.concatenate(pts + [self.v[used]])
        self.face_of = np.concatenate(owner + [corner[used]])
        self.point_normals = self.normals[self.face_of]
        self.tree = cKDTree(self.points)

    def distance_to(self, other: "SurfaceSamples", device) -> float:
        """The largest distance from a sample of this surface to the part of `other` that faces
        the same way (within 90 degrees), inf if some sample finds none among its candidates: the
        faces of its NEIGHBORS nearest samples of `other` (WIDE_NEIGHBORS for a sample whose
        nearest all face the other way: a thin wall's far side). Each distance is to part of that
        surface, so never below the true one (to float32 rounding: lod.cl's kernel)."""
        out = self._distances(np.arange(len(self.points)), other, NEIGHBORS, device)
        far = np.nonzero(~np.isfinite(out))[0]
        if len(far):
            out[far] = self._distances(far, other, WIDE_NEIGHBORS, device)
        worst = float(out.max()) if len(out) else 0.0
        return worst if np.isfinite(worst) else float("inf")

    def _distances(self, which, other, k, device) -> np.ndarray:
        k = min(k, len(other.points))
        pts = self.points[which]
        _, idx = other.tree.query(pts, k=k, eps=CANDIDATE_EPS, workers=-1)  # candidates only: approximate is enough
        cand = other.face_of[idx.reshape(len(pts), -1)].astype(np.uint32)
        out = np.empty(len(pts), np.float32)
        ctx = device.ctx
        bufs = [_buffer(ctx, _float4(pts)), _buffer(ctx, _float4(self.point_normals[which])), _buffer(ctx, cand),
                _buffer(ctx, _uint4(other.f)), _buffer(ctx, _float4(other.normals)), _buffer(ctx, _float4(other.v))]
        dist = cl.Buffer(ctx, cl.mem_flags.WRITE_ONLY, max(4 * len(out), 4))
        points, normals, candidates, faces, face_normals, verts = bufs
        # a fixed work group: left to the driver, PoCL picked a divisor of each launch's size and
        # compiled the kernel again for each (ten compiles in a cold first render of the default
        # scene, bench/notes/s13_b.md); each item is independent, so the size changes no distance
        device.launch(device.kernel("lod.cl", "surface_distance"), len(out), n_points=np.uint32(len(out)),
                      n_candidates=np.uint32(k), points=points, normals=normals, candidates=candidates, faces=faces,
                      face_normals=face_normals, verts=verts, distances=dist,
                      local_size=min(64, device.caps.max_work_group_size))
        cl.enqueue_copy(device.queue, out, dist)
        return out.astype(np.float64)


def _buffer(ctx, a):
    a = np.ascontiguousarray(a)
    return cl.Buffer(ctx, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=a if a.size else np.zeros(4, a.dtype))


def _float4(a) -> np.ndarray:
    out = np.zeros((len(a), 4), np.float32)
    out[:, :3] = a
    return out


def _uint4(f) -> np.ndarray:
    out = np.zeros((len(f), 4), np.uint32)
    out[:, :3] = f
    return out


def _subdivision_centroids(m: int) -> np.ndarray:
    """Barycentric coordinates of the centroids of the m^2 triangles of a face's m x m
    subdivision."""
    up = [((i + 1 / 3) / m, (j + 1 / 3) / m) for i in range(m) for j in range(m - i)]
    down = [((i + 2 / 3) / m, (j + 2 / 3) / m) for i in range(m - 1) for j in range(m - 1 - i)]
    uv = np.array(up + down, np.float64).reshape(-1, 2)
    return np.column_stack([1.0 - uv.sum(axis=1), uv])


@dataclass
class LodTable:
    """Where every object's levels live in the device's triangle array, finest (the full mesh) first."""

    starts: list      # per object: first triangle of each level
    counts: list      # per object: triangles of each level
    errors: list      # per object: geometric error of each level, local units (0 for the full mesh)
    local_radius: np.ndarray  # (N,) bounding radius about the local origin, local units
    level_radius: list = None  # per object: each level's bounding radius about the local origin (full mesh first)
    frame_scales: tuple = None  # (models, their largest singular values) of the frame, from SceneGeometry.transform
    generation: int = 0  # counts changes to errors / level_radius (a deformed object's levels): caches key on it

    def changed(self) -> None:
        """An object's errors or level radii were replaced (SceneGeometry.deform): drop what was made of them."""
        self.generation += 1
        self._padded = None

    def choose(self, models, layout, tolerance: float, per_map: bool = True) -> np.ndarray:
        """(objects, reflector slots): the level each object is sampled at for each slot's cube
        map this frame, -1 where it cannot land in that map (none this frame, or its own). Per
        map, the coarsest level whose error, at the object's scale, is at most `tolerance`
        smallest texels of that map at the object's nearest approach to its center; with
        `per_map` False every map an object reaches takes the finest of those, so one level
        serves them all. Tolerance 0 means the full meshes."""
        n = len(self.errors)
        reach = (layout.res[None, :] > 0) & (np.arange(n)[:, None] != layout.objects[None, :])
        choice = np.where(reach, 0, -1)
        if n == 0 or not reach.any() or tolerance <= 0:
            return choice
        if self.frame_scales is not None and self.frame_scales[0] is models:
            scale = self.frame_scales[1]  # transform factored these very matrices already
        else:
            scale = np.linalg.svd(models[:, :3, :3], compute_uv=False).max(axis=1)
        radii = self.local_radius * scale
        dist = np.linalg.norm(models[:, None, :3, 3] - layout.centers[None], axis=2) - radii[:, None]
        texel = np.maximum(dist, 0.0) * (SMALLEST_TEXEL / np.maximum(layout.res, 1)[None, :].astype(np.float64))
        allowed = tolerance * texel
        # every object at once: its levels' errors padded (never within) to the most levels any has
        n_levels, padded = self._padded_errors()
        rows = np.nonzero((n_levels > 1) & reach.any(axis=1))[0]
        if len(rows) == 0:
            return choice
        errs = padded[rows, :int(n_levels[rows].max())]
        ok = (errs[:, None, :] * scale[rows, None, None]) <= allowed[rows][:, :, None]  # (rows, slots, levels)
        # the coarsest within (level 0 always is); none within: the coarsest, as argmax of all-False gives
        last = ok.shape[2] - 1 - np.argmax(ok[:, :, ::-1], axis=2)
        level = np.where(ok.any(axis=2), last, (n_levels[rows] - 1)[:, None])
        if not per_map:
            level[:] = np.where(reach[rows], level, np.iinfo(np.int64).max).min(axis=1)[:, None]
        choice[rows] = np.where(reach[rows], level, -1)
        return choice

    def _padded_errors(self):
        """(levels per object, every object's level errors padded with NaN to the most levels),
        made once: the levels never change."""
        if getattr(self, "_padded", None) is None:  # (changed() drops it)
            n_levels = np.array([len(e) for e in self.errors], np.int64)
            padded = np.full((len(self.errors), max(int(n_levels.max(initial=0)), 1)), np.nan)
            for i, e in enumerate(self.errors):
                padded[i, :len(e)] = e
            self._padded = (n_levels, padded)
        return self._padded

    def triangles(self, objects, levels) -> tuple[np.ndarray, np.ndarray]:
        """Device triangle indices of level levels[g] of object objects[g], group after group,
        and the group g of each."""
        starts = np.array([self.starts[o][v] for o, v in zip(objects, levels)], np.int64)
        counts = np.array([self.counts[o][v] for o, v in zip(objects, levels)], np.int64)
        first = np.repeat(starts - (np.cumsum(counts) - counts), counts)
        group = np.repeat(np.arange(len(counts), dtype=np.uint32), counts)
        return (first + np.arange(int(counts.sum()))).astype(np.uint32), group


def lod_report(table: LodTable, choice, names, scales, layout) -> dict:
    """Per object with coarser levels: each level's faces and measured error (scene units at this
    frame's scale), and the level each cube map it lands in sampled this frame (by reflector
    name; maps it cannot land in are left out). For frame.stats["lod"]."""
    out = {}
    slot_names = [names[int(o)] for o in layout.objects]
    rows, scale = choice.tolist(), np.asarray(scales, np.float64).tolist()  # plain Python values, once
    for i, errs in enumerate(table.errors):
        if len(errs) < 2:
            continue
        maps = {name: v for name, v in zip(slot_names, rows[i]) if v >= 0}
        out[names[i]] = {"faces": [int(c) for c in table.counts[i]],
                         "error": [float(e) * scale[i] for e in errs], "maps": maps}
    return out


def sampling_groups(choice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct (object, level) pairs of a `choice` (LodTable.choose), each with the bit
    mask of the reflector slots it is splatted into (slot k: bit k % 32 of word k // 32).
    Returns (objects, levels, masks (groups, words) uint32)."""
    n, k = choice.shape
    words = max((k + 31) // 32, 1)
    # every (object, level) pair at once, object by object and level by level as they sort
    obj, slot = np.nonzero(choice >= 0)
    lev = choice[obj, slot].astype(np.int64)
    span = int(lev.max()) + 1 if len(lev) else 1
    pairs, group = np.unique(obj.astype(np.int64) * span + lev, return_inverse=True)
    masks = np.zeros((len(pairs), words), np.uint32)
    np.bitwise_or.at(masks, (group.reshape(-1), slot // 32), np.left_shift(np.uint32(1), (slot % 32).astype(np.uint32)))
    return pairs // span, pairs % span, masks
