"""Levels of detail for the point techniques: fewer triangles where a cube map cannot tell.

A reflection in a 16² cube map shows an object a metre away at a few centimetres a texel, yet
the object may be tessellated to millimetres: every triangle still costs a point (and a point
costs a splat per cube map), so the point techniques become bound by the triangle count, not by
the resolution they need. Each smooth mesh with enough faces gets coarser versions made by
quadric edge-collapse decimation (`fast_simplification`), each about a quarter of the faces of
the one before, with a measured geometric error. Every frame each object takes, for each cube
map it can reach, the coarsest level whose error is within `lod_tolerance` of the smallest
texel it can land in there (texel size grows with the distance from the cube map's center);
the distinct (object, level) pairs in use are the frame's sampling groups, each splatted only
into the maps that chose it (or, with `lod_per_map` off, one level per object: the finest any
of its maps needs). The eye's own pass and MVR always draw the full meshes.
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
NEAREST = 3  # nearest vertices of the other mesh whose faces each vertex is measured against


@dataclass(frozen=True)
class Level:
    vertices: np.ndarray  # (V, 3) float64, the mesh's local frame
    faces: np.ndarray     # (F, 3) int32
    normals: np.ndarray   # (V, 3) float64 unit vertex normals
    error: float          # local units: the largest distance from a vertex of either mesh to the other's surface


def mesh_levels(mesh, device) -> list[Level]:
    """The coarser levels of `mesh` (finest first; empty if it gets none), made once per mesh
    (their errors measured on `device`)."""
    cached = getattr(mesh, "_lod_levels", None)
    if cached is None:
        cached = mesh._lod_levels = _build(mesh, device)
    return cached


def _build(mesh, device) -> list[Level]:
    import fast_simplification

    from .scene import vertex_normals

    v, f = mesh.vertices, np.asarray(mesh.faces, np.int64)
    if not getattr(mesh, "smooth", True) or len(f) < LOD_MIN_FACES:
        return []
    levels, target = [], len(f) // LOD_RATIO
    full = _Surface(device, v, f)            # what every level's error is measured against
    src_v, src_f = v, f                       # each level is decimated from the one before (cheaper)
    to_src = np.arange(len(v), dtype=np.int64)  # original vertex -> vertex of src
    while target >= LOD_COARSEST:
        try:
            pts, faces, collapses = fast_simplification.simplify(src_v, src_f, target_count=target,
                                                                 agg=LOD_AGGRESSION, return_collapses=True)
        except (ValueError, RuntimeError, MemoryError) as e:  # a mesh it cannot take: keep what we have
            import warnings
            warnings.warn(f"no coarser level of detail below {len(src_f)} faces for a mesh of {len(f)}: {e}",
                          RuntimeWarning, stacklevel=2)
            break
        if len(faces) == 0 or len(faces) * 3 > len(src_f) * 2:
            break  # it no longer simplifies: stop before making near-copies
        # which vertex of the level each vertex of src collapsed into (the numbering of `faces`)
        _, _, step = fast_simplification.replay_simplification(src_v, src_f, collapses)
        step = np.asarray(step, np.int64)
        to_src = np.where(to_src >= 0, step[np.maximum(to_src, 0)], -1)
        faces = np.asarray(faces, np.int64)
        # the error is always measured against the original mesh, not the level before
        err = hausdorff_at_vertices(full, _Surface(device, np.asarray(pts, np.float64), faces), to_src)
        levels.append(Level(np.asarray(pts, np.float64), faces.astype(np.int32), vertex_normals(pts, faces), err))
        src_v, src_f = np.asarray(pts, np.float64), faces
        target = len(faces) // LOD_RATIO
    return levels


def _incident(faces, n_vertices):
    """CSR of vertex -> incident faces: faces incident to vertex i are face_of[start[i]:start[i+1]]."""
    flat = np.asarray(faces).ravel()
    order = np.argsort(flat, kind="stable")
    start = np.searchsorted(flat[order], np.arange(n_vertices + 1))
    return start, order // 3


class _Surface:
    """A mesh as the distance kernel and the nearest-vertex queries need it, built once: its
    vertices' k-d tree, its vertex -> faces CSR and its device buffers."""

    def __init__(self, device, verts, faces):
        from scipy.spatial import cKDTree

        self.device, self.verts, self.tree = device, verts, cKDTree(verts)
        self.used = np.unique(faces)  # vertices some face uses
        start, face_of = _incident(faces, len(verts))
        f4 = np.zeros((len(faces), 4), np.uint32)
        f4[:, :3] = faces
        self._bufs = [self._buf(start, np.uint32), self._buf(face_of, np.uint32), self._buf(f4, np.uint32),
                      self._buf(_float4(verts), np.float32)]

    def _buf(self, a, dtype):
        a = np.ascontiguousarray(a, dtype)
        return cl.Buffer(self.device.ctx, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                         hostbuf=a if a.size else np.zeros(1, dtype))

    def nearest(self, points) -> np.ndarray:
        """(n, k): the indices of the NEAREST vertices of this mesh to each point."""
        _, idx = self.tree.query(points, k=min(NEAREST, len(self.verts)))
        return idx.reshape(len(points), -1)

    def distance(self, points, keys) -> np.ndarray:
        """Per point i: the distance to the nearest face around any vertex in row keys[i] (inf if
        none), computed by lod.cl's kernel in float32."""
        dev = self.device
        n, k = keys.shape
        out = np.empty(n, np.float32)
        dist = cl.Buffer(dev.ctx, cl.mem_flags.WRITE_ONLY, max(4 * n, 4))
        kern = dev.kernel("lod.cl", "vertex_surface_distance")
        dev.launch(kern, n, np.uint32(n), np.uint32(k), self._buf(_float4(points), np.float32),
                   self._buf(keys, np.uint32), *self._bufs, dist)
        cl.enqueue_copy(dev.queue, out, dist)
        return out.astype(np.float64)


def _float4(a) -> np.ndarray:
    out = np.zeros((len(a), 4), np.float32)
    out[:, :3] = a
    return out


def hausdorff_at_vertices(full: _Surface, level: _Surface, mapping) -> float:
    """Geometric error of a decimated mesh `level` of `full`, where full vertex i collapsed into
    level vertex mapping[i]: the largest distance from a vertex of either mesh to the other's
    surface. Each distance is taken to the faces around a few vertices of the other mesh (the
    one it collapsed into and the nearest ones), i.e. to part of the surface, so it is an upper
    bound at that vertex (to float32 rounding); exact where the nearest face is among them."""
    keep = mapping >= 0
    p0 = full.verts[keep]
    fwd = level.distance(p0, np.column_stack([mapping[keep], level.nearest(p0)]))
    p1 = level.verts[level.used]
    back = full.distance(p1, full.nearest(p1))
    err = max(float(fwd.max()) if len(fwd) else 0.0, float(back.max()) if len(back) else 0.0)
    return err if np.isfinite(err) else float("inf")


@dataclass
class LodTable:
    """Where every object's levels live in the device's triangle array, finest (the full mesh) first."""

    starts: list      # per object: first triangle of each level
    counts: list      # per object: triangles of each level
    errors: list      # per object: geometric error of each level, local units (0 for the full mesh)
    local_radius: np.ndarray  # (N,) bounding radius about the local origin, local units
    level_radius: list = None  # per object: each level's bounding radius about the local origin (full mesh first)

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
        scale = np.linalg.svd(models[:, :3, :3], compute_uv=False).max(axis=1)
        radii = self.local_radius * scale
        dist = np.linalg.norm(models[:, None, :3, 3] - layout.centers[None], axis=2) - radii[:, None]
        texel = np.maximum(dist, 0.0) * (SMALLEST_TEXEL / np.maximum(layout.res, 1)[None, :].astype(np.float64))
        allowed = tolerance * texel
        for i, errs in enumerate(self.errors):
            if len(errs) == 1 or not reach[i].any():
                continue
            ok = (np.asarray(errs)[None, :] * scale[i]) <= allowed[i][:, None]  # (slots, levels)
            level = len(errs) - 1 - np.argmax(ok[:, ::-1], axis=1)  # the coarsest within (level 0 always is)
            if not per_map:
                level[:] = level[reach[i]].min()
            choice[i] = np.where(reach[i], level, -1)
        return choice

    def triangles(self, objects, levels) -> tuple[np.ndarray, np.ndarray]:
        """Device triangle indices of level levels[g] of object objects[g], group after group,
        and the group g of each."""
        starts = np.array([self.starts[o][v] for o, v in zip(objects, levels)], np.int64)
        counts = np.array([self.counts[o][v] for o, v in zip(objects, levels)], np.int64)
        first = np.repeat(starts - (np.cumsum(counts) - counts), counts)
        group = np.repeat(np.arange(len(counts), dtype=np.uint32), counts)
        return (first + np.arange(int(counts.sum()))).astype(np.uint32), group


def sampling_groups(choice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct (object, level) pairs of a `choice` (LodTable.choose), each with the bit
    mask of the reflector slots it is splatted into (slot k: bit k % 32 of word k // 32).
    Returns (objects, levels, masks (groups, words) uint32)."""
    n, k = choice.shape
    words = max((k + 31) // 32, 1)
    objects, levels, masks = [], [], []
    for i in range(n):
        row = choice[i]
        for v in np.unique(row[row >= 0]):
            slots = np.nonzero(row == v)[0]
            m = np.zeros(words, np.uint32)
            np.bitwise_or.at(m, slots // 32, np.left_shift(np.uint32(1), (slots % 32).astype(np.uint32)))
            objects.append(i)
            levels.append(int(v))
            masks.append(m)
    return (np.array(objects, np.int64), np.array(levels, np.int64),
            np.array(masks, np.uint32).reshape(len(masks), words))
