"""An independent cube-map reference: Intel Embree (through `embreex`) casting one ray per texel
center from a cube map's center, in directions written out from the GL cube-map table
(`reference.gl_texel_directions`, not epr's code).

Embree works in float32: the scene is moved so the cube center is the origin (in float64) before
it is handed over, so a scene far from the world origin is cast as precisely as one at it. Like
epr's cube maps, only front faces (wound counter-clockwise seen from the center) are seen: a
planar triangle faces a point or not as a whole, so only the fronts are handed to Embree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reference import gl_texel_directions, scene_triangles


@dataclass
class EmbreeCube:
    """Per texel (6, res, res): the nearest front-facing hit's distance (inf: none) and object
    index (-1: none)."""

    center: np.ndarray
    dist: np.ndarray
    obj: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.obj >= 0


def embree_available() -> bool:
    try:
        import embreex.rtcore_scene  # noqa: F401
    except ImportError:
        return False
    return True


def cast_cube(triangles, obj_ids, center, res: int) -> EmbreeCube:
    """Cast the texel centers of a res^2 cube map at `center` against world triangles (T, 3, 3)."""
    import embreex.mesh_construction as mc
    import embreex.rtcore_scene as rs

    center = np.asarray(center, np.float64)
    tri = np.asarray(triangles, np.float64) - center  # relative to the center, in float64
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    # a planar triangle faces the center (or not) as a whole: keep the fronts, nonzero area
    front = np.einsum("ij,ij->i", normal, tri[:, 0]) < 0
    keep = np.nonzero(front & (np.linalg.norm(normal, axis=1) > 0))[0]
    dirs = gl_texel_directions(res).reshape(-1, 3)
    dist = np.full(len(dirs), np.inf)
    obj = np.full(len(dirs), -1, np.int64)
    if len(keep):
        scene = rs.EmbreeScene()
        mc.TriangleMesh(scene, tri[keep].astype(np.float32))
        out = scene.run(np.zeros((len(dirs), 3), np.float32), dirs.astype(np.float32), output=1)
        hit = out["primID"] >= 0
        dist[hit] = out["tfar"][hit]  # unit directions: the distance
        obj[hit] = np.asarray(obj_ids)[keep[out["primID"][hit]]]
    shape = (6, res, res)
    return EmbreeCube(center, dist.reshape(shape), obj.reshape(shape))


def embree_cubemap(scene, frame: int, object_index: int, res: int) -> EmbreeCube:
    """The cube map of reflector `object_index` at `frame`: the posed scene without it."""
    posed = scene.posed(frame)
    tris, ids = scene_triangles(posed, skip=object_index)
    return cast_cube(tris, ids, posed[object_index].center, res)


def coverage_per_object(ref: EmbreeCube, distance, rel_tol: float) -> dict:
    """Per object the reference shows: its texels, and of them how many epr holds at a distance
    within rel_tol of the reference's (`covered`), and how many it leaves empty (`holes`)."""
    out = {}
    empty = ~np.isfinite(distance)
    for i in np.unique(ref.obj[ref.obj >= 0]):
        sel = ref.obj == i
        close = np.abs(distance[sel] - ref.dist[sel]) <= rel_tol * ref.dist[sel]
        out[int(i)] = {"texels": int(sel.sum()), "covered": int(close.sum()), "holes": int(empty[sel].sum())}
    return out
