"""Independent references for the tests: a float64 ray caster and a literal port of the GL table.

Nothing here uses epr's rasterizer or its cube-face code (`epr.cubemap.FACE_AXES`,
`face_select`): the cube-face convention is written out again from the GL spec's table, and cube
maps are made by casting rays with trimesh's `RayMeshIntersector` (float64, rtree candidates)
from the cube center through every texel center.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# ---------------------------------------------------------------------------------------------
# The GL cube-map table (OpenGL 4.6 core, table 8.19), face order +X, -X, +Y, -Y, +Z, -Z.
# For a direction (rx, ry, rz) the major axis picks the face; then
#   face   sc    tc    ma
#   +X    -rz   -ry    rx
#   -X    +rz   -ry    rx
#   +Y    +rx   +rz    ry
#   -Y    +rx   -rz    ry
#   +Z    +rx   -ry    rz
#   -Z    -rx   -ry    rz
#   s = (sc/|ma| + 1)/2,  t = (tc/|ma| + 1)/2;  s runs along a row, t picks the row.
# ---------------------------------------------------------------------------------------------


def gl_face_coords(face: int, d):
    """(sc, tc, |ma|) of directions d (..., 3) in face `face`'s frame, straight from the table."""
    d = np.asarray(d, np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    if face == 0:
        return -z, -y, np.abs(x)
    if face == 1:
        return z, -y, np.abs(x)
    if face == 2:
        return x, z, np.abs(y)
    if face == 3:
        return x, -z, np.abs(y)
    if face == 4:
        return x, -y, np.abs(z)
    if face == 5:
        return -x, -y, np.abs(z)
    raise ValueError(face)


def gl_face_point(face: int, sc, tc):
    """The point with face coordinates (sc, tc) on face `face` at |ma| = 1 (inverse of the table)."""
    sc = np.asarray(sc, np.float64)
    tc = np.asarray(tc, np.float64)
    one = np.ones(np.broadcast(sc, tc).shape)
    sc, tc = sc * one, tc * one
    table = {
        0: (one, -tc, -sc), 1: (-one, -tc, sc), 2: (sc, one, tc),
        3: (sc, -one, -tc), 4: (sc, -tc, one), 5: (-sc, -tc, -one),
    }
    return np.stack(table[face], axis=-1)


def gl_select(d):
    """(face, s, t) of directions (..., 3): major axis, ties x before y before z, sign >= 0 positive."""
    d = np.asarray(d, np.float64)
    ax, ay, az = np.abs(d[..., 0]), np.abs(d[..., 1]), np.abs(d[..., 2])
    face = np.empty(d.shape[:-1], np.int64)
    xm = (ax >= ay) & (ax >= az)
    ym = ~xm & (ay >= az)
    zm = ~xm & ~ym
    face[xm] = np.where(d[..., 0][xm] >= 0, 0, 1)
    face[ym] = np.where(d[..., 1][ym] >= 0, 2, 3)
    face[zm] = np.where(d[..., 2][zm] >= 0, 4, 5)
    s = np.empty(face.shape)
    t = np.empty(face.shape)
    for f in range(6):
        m = face == f
        sc, tc, ma = gl_face_coords(f, d[m])
        s[m] = 0.5 * (sc / ma + 1.0)
        t[m] = 0.5 * (tc / ma + 1.0)
    return face, s, t


def gl_texel_directions(res: int) -> np.ndarray:
    """(6, res, res, 3) unit directions through texel centers, [face][row t][col s]."""
    c = (np.arange(res) + 0.5) / res * 2.0 - 1.0
    tc, sc = np.meshgrid(c, c, indexing="ij")
    out = np.stack([gl_face_point(f, sc, tc) for f in range(6)])
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def texel_center_sc(res: int, index):
    """Face coordinate (sc or tc, in [-1, 1]) of the center of texel column/row `index`."""
    return (2.0 * np.asarray(index, np.float64) + 1.0 - res) / res


# ---------------------------------------------------------------------------------------------
# Ray-cast cube maps
# ---------------------------------------------------------------------------------------------


@dataclass
class RefCube:
    """A reference cube map: per texel, (6, res, res) arrays."""

    center: np.ndarray      # (3,) float64 world position of the cube center
    dist: np.ndarray        # float64 nearest hit distance of any facing; inf on a miss
    facing: np.ndarray      # int8 facing of that nearest hit: +1 front (faces the center), -1 back, 0 miss
    front_dist: np.ndarray  # float64 nearest front-facing hit (what back-face culling shows); inf if none
    obj: np.ndarray         # int64 object index of the nearest front-facing hit, -1 if none
    tri: np.ndarray         # int64 triangle index (within the scene's concatenated faces) of it, -1 if none
    cos_incidence: np.ndarray = None  # |cos| of the angle between the ray and that triangle's normal (nan if none)

    @property
    def hit(self) -> np.ndarray:
        return np.isfinite(self.dist)

    @property
    def front_hit(self) -> np.ndarray:
        return np.isfinite(self.front_dist)


def scene_triangles(posed, skip=None):
    """(T, 3, 3) float64 world triangles of posed objects (leaving out object `skip`), and their object ids."""
    tris, ids = [], []
    for i, o in enumerate(posed):
        if i == skip:
            continue
        tris.append(np.asarray(o.vertices, np.float64)[np.asarray(o.faces)])
        ids.append(np.full(len(o.faces), i, np.int64))
    if not tris:
        return np.zeros((0, 3, 3)), np.zeros(0, np.int64)
    return np.concatenate(tris), np.concatenate(ids)


def raycast_cube(triangles, obj_ids, center, res: int, near: float = 0.0) -> RefCube:
    """Cast one ray per texel center from `center` against `triangles` (T, 3, 3) world float64.

    Hits nearer than `near` (measured along the ray) are ignored. Triangles with zero area are
    dropped (they cover no texel in any rasterizer either).
    """
    import trimesh
    from trimesh.ray.ray_triangle import RayMeshIntersector

    center = np.asarray(center, np.float64)
    dirs = gl_texel_directions(res).reshape(-1, 3)
    n = len(dirs)
    dist = np.full(n, np.inf)
    facing = np.zeros(n, np.int8)
    front = np.full(n, np.inf)
    fobj = np.full(n, -1, np.int64)
    ftri = np.full(n, -1, np.int64)
    fcos = np.full(n, np.nan)
    shape = (6, res, res)
    tri = np.asarray(triangles, np.float64)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    keep = np.nonzero(np.linalg.norm(normal, axis=1) > 1e-300)[0]
    if len(keep):
        t = tri[keep]
        mesh = trimesh.Trimesh(vertices=t.reshape(-1, 3), faces=np.arange(3 * len(t)).reshape(-1, 3),
                               process=False, validate=False)
        rmi = RayMeshIntersector(mesh)
        origins = np.broadcast_to(center, dirs.shape)
        itri, iray, loc = rmi.intersects_id(origins, dirs, multiple_hits=True, return_locations=True)
        if len(itri):
            d = np.linalg.norm(loc - center, axis=1)
            along = np.einsum("ij,ij->i", loc - center, dirs[iray])
            ok = along > near
            itri, iray, d = itri[ok], iray[ok], d[ok]
            # front face: wound counter-clockwise seen from the center, i.e. normal . (v0 - c) < 0
            nrm = normal[keep][itri]
            fr = np.einsum("ij,ij->i", nrm, t[itri, 0] - center) < 0
            # nearest of any facing (ties: the front face, so a shared silhouette edge is not "back")
            order = np.lexsort((~fr, d))
            first = np.unique(iray[order], return_index=True)[1]
            sel = order[first]
            dist[iray[sel]] = d[sel]
            facing[iray[sel]] = np.where(fr[sel], 1, -1)
            # nearest front-facing hit
            fi = np.nonzero(fr)[0]
            if len(fi):
                order = fi[np.argsort(d[fi], kind="stable")]
                first = np.unique(iray[order], return_index=True)[1]
                sel = order[first]
                front[iray[sel]] = d[sel]
                ftri[iray[sel]] = keep[itri[sel]]
                fobj[iray[sel]] = np.asarray(obj_ids)[keep[itri[sel]]]
                un = nrm[sel] / np.linalg.norm(nrm[sel], axis=1, keepdims=True)
                fcos[iray[sel]] = np.abs(np.einsum("ij,ij->i", un, dirs[iray[sel]]))
    return RefCube(center, dist.reshape(shape), facing.reshape(shape), front.reshape(shape),
                   fobj.reshape(shape), ftri.reshape(shape), fcos.reshape(shape))


def reference_cubemap(scene, frame: int, object_index: int, res: int, near: float = 0.0,
                      cull_backfaces: bool = True) -> RefCube:
    """The cube map of reflector `object_index` at `frame`: the posed scene minus that object.

    With cull_backfaces=False every hit counts as front-facing (front_dist = nearest of all).
    """
    posed = scene.posed(frame)
    tris, ids = scene_triangles(posed, skip=object_index)
    ref = raycast_cube(tris, ids, posed[object_index].center, res, near)
    if not cull_backfaces:
        # redo the selection with every triangle counted as a front face
        both = np.concatenate([tris, tris[:, ::-1]])
        ref2 = raycast_cube(both, np.concatenate([ids, ids]), posed[object_index].center, res, near)
        ref.front_dist, ref.obj, ref.cos_incidence = ref2.front_dist, ref2.obj, ref2.cos_incidence
        ref.tri = np.where(ref2.tri >= 0, ref2.tri % max(len(tris), 1), -1)
    return ref


def silhouette_band(mask: np.ndarray, width: int = 1) -> np.ndarray:
    """Texels within `width` texels (8-neighborhood, same face) of a texel whose mask differs.

    Texels on a face's border count as next to a differing texel only through their own face
    (the neighbor across a seam is on another face; the band is conservative per face).
    """
    m = np.asarray(mask, bool)
    band = np.zeros_like(m)
    f, h, w = m.shape
    for dy in range(-width, width + 1):
        for dx in range(-width, width + 1):
            if dx == 0 and dy == 0:
                continue
            sh = np.pad(m, ((0, 0), (width, width), (width, width)), mode="edge")
            sh = sh[:, width + dy:width + dy + h, width + dx:width + dx + w]
            band |= sh != m
    return band


def distance_tolerance(ref: RefCube, res: int, snap_bits: int = 8, float_rel: float = 2e-5) -> np.ndarray:
    """Per-texel relative distance tolerance of a rasterized cube map against the ray cast.

    The rasterizer snaps projected vertices to 1/2^snap_bits pixel (rounding: at most half a step
    per axis, so a vertex moves at most sqrt(2)/2^(snap_bits+1) pixel) and interpolates the exact
    3D vertices with the snapped triangle's barycentrics: the point it stores lies on the
    triangle's plane but along a ray up to delta = sqrt(2)/2^(snap_bits+1) * (2/res) radians off
    the texel center's (2/res: the largest angle one texel subtends, at a face's center). Moving
    a ray by delta on a plane hit at incidence angle theta changes the distance by about
    d * tan(theta) * delta; we allow twice that, plus float32 rounding (float_rel, ~2^-15).
    """
    delta = np.sqrt(2.0) / 2 ** (snap_bits + 1) * (2.0 / res)
    c = np.clip(ref.cos_incidence, 1e-3, 1.0)
    tan = np.sqrt(1.0 - c * c) / c
    return float_rel + 2.0 * tan * delta
