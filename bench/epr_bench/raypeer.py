"""The CPU peer of `epr bench peer --raytrace`: Embree (through `embreex`) ray-tracing the same
pixels, the way a CPU user would without epr.

`embreex` has no instancing, and building a scene through it is slow (~0.5 s for the 89K
reflector triangles of Table 1's scene on this CPU), so the fastest honest setup is instancing by
hand: the static objects (everything that does not reflect) in one Embree scene in world
coordinates, and every reflector in a scene of its own in its local frame, all built once. Each
frame a ray is cast against the static scene, and, for every reflector whose bounding sphere it
meets, moved into that reflector's local frame (the inverse of its model matrix; the direction is
not renormalized, so the hit distance is the world one) and cast there; the nearest hit wins. The shading, reflection and back-face rules are epr.raytrace's (its WorldGeometry shades
the triangles; its _front_hits passes rays through back faces and their starting triangle);
nothing here is copied from it. Whole cube maps are cast the same way from each cube's center
(epr.raytrace.texel_directions), its own reflector left out and only front faces seen, as epr's
rasterized maps are.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from epr import raytrace as rt
from epr.inputs import animation_input


class _Joined:
    """Indexing two arrays as one (the first's rows, then the second's), without copying them."""

    def __init__(self, a, b):
        self.a, self.b, self.n = a, b, len(a)

    def __getitem__(self, idx):
        idx = np.asarray(idx, np.int64)
        first = idx < self.n
        out = np.empty((len(idx), *self.a.shape[1:]), self.a.dtype)
        out[first] = self.a[idx[first]]
        out[~first] = self.b[idx[~first] - self.n]
        return out


class _Both:
    """The static scene and this frame's reflectors as one geometry and one caster for
    epr.raytrace's _front_hits: triangle indices run over the static triangles, then the
    reflectors'."""

    def __init__(self, static, static_caster, refl, refl_caster):
        self.static, self.refl = static, refl
        self.casters = (static_caster, refl_caster)
        self.about = np.zeros(3)
        self.pos = _Joined(static.pos, refl.pos)
        self.nrm = _Joined(static.nrm, refl.nrm)
        self.front = _Joined(static.front, refl.front)
        self.col = _Joined(static.col, refl.col)
        self.obj = _Joined(static.obj, refl.obj)

    def cast(self, origins, dirs):
        (ta, sa, ua, va), (tb, sb, ub, vb) = (c.cast(origins, dirs) for c in self.casters)
        take_b = (tb >= 0) & (sb < sa)
        tri = np.where(take_b, tb + len(self.static.pos), ta)
        return tri, np.where(take_b, sb, sa), np.where(take_b, ub, ua), np.where(take_b, vb, va)

    def shade(self, tri, u, v):
        c = self.col[tri]
        return (1.0 - u - v)[:, None] * c[:, 0] + u[:, None] * c[:, 1] + v[:, None] * c[:, 2]


class _Instanced:
    """The reflectors as hand-made instances: one Embree scene per reflector in its local frame
    (built once), cast into with the rays moved by the inverse of this frame's model matrix.
    Triangle indices run over the reflectors' triangles in scene order (WorldGeometry's)."""

    def __init__(self, scene, ids, models):
        self.casters, self.first, self.radius, self.flipped = [], [], [], []
        first = 0
        for i in ids:
            mesh = scene.objects[i].mesh
            lin = np.asarray(models[i], np.float64)[:3, :3]
            faces = mesh.faces[:, ::-1] if np.linalg.det(lin) < 0 else mesh.faces  # WorldGeometry's order
            local = SimpleNamespace(pos=mesh.vertices[faces])
            self.casters.append(rt._Caster(local, np.arange(len(faces))))
            self.first.append(first)
            self.radius.append(mesh.bounding_radius)
            self.flipped.append(np.linalg.det(lin) < 0)
            first += len(faces)
        self.ids = np.asarray(ids, np.int64)
        self.models = None

    def pose(self, models):
        """This frame's model matrices (the full scene's)."""
        m = np.asarray(models, np.float64)[self.ids]
        if any((np.linalg.det(x[:3, :3]) < 0) != f for x, f in zip(m, self.flipped)):
            raise ValueError("a reflector's pose changed between mirroring and not: its instance is wound the other way")
        self.models = m
        self.inverse = np.linalg.inv(m[:, :3, :3])
        self.scale = np.linalg.svd(m[:, :3, :3], compute_uv=False).max(axis=1)

    def cast(self, origins, dirs):
        n = len(dirs)
        tri, t, u, v = np.full(n, -1, np.int64), np.full(n, np.inf), np.zeros(n), np.zeros(n)
        skip = getattr(self, "skip", None)  # a reflector left out (a cube map's own)
        origins = np.asarray(origins, np.float64)
        ox, oy, oz = (np.ascontiguousarray(origins[:, j]) for j in range(3))  # columns: fast elementwise
        dx, dy, dz = (np.ascontiguousarray(dirs[:, j]) for j in range(3))
        dd = dx * dx + dy * dy + dz * dz
        for k, caster in enumerate(self.casters):
            if k == skip:
                continue
            c, r = self.models[k, :3, 3], self.radius[k] * self.scale[k]
            cx, cy, cz = ox - c[0], oy - c[1], oz - c[2]
            b = cx * dx + cy * dy + cz * dz
            cc = cx * cx + cy * cy + cz * cz - r * r
            # rays that meet the bounding sphere ahead of their origin (or start inside it)
            near = np.nonzero((b * b >= dd * cc) & ((b <= 0) | (cc <= 0)))[0]
            if not len(near):
                continue
            o_local = (origins[near] - c) @ self.inverse[k].T
            d_local = dirs[near] @ self.inverse[k].T
            h, ht, hu, hv = caster.cast(o_local, d_local)
            better = (h >= 0) & (ht < t[near])
            sel = near[better]
            tri[sel], t[sel], u[sel], v[sel] = h[better] + self.first[k], ht[better], hu[better], hv[better]
        return tri, t, u, v


def _subscene(scene, indices):
    """What WorldGeometry reads of a scene, for some of its objects."""
    return SimpleNamespace(objects=[scene.objects[i] for i in indices], light=scene.light)


class EmbreeTracer:
    """One-bounce ray-traced frames of `scene`'s animation at `size` (W, H): every BVH built once."""

    def __init__(self, scene, size, frame: int = 0):
        self.scene, self.size = scene, tuple(size)
        self.static_ids = np.array([i for i, o in enumerate(scene.objects) if not o.reflective], np.int64)
        self.refl_ids = np.array([i for i, o in enumerate(scene.objects) if o.reflective], np.int64)
        models = np.asarray(scene.model_matrices(frame), np.float64)
        self._static_models = models[self.static_ids].copy()
        self.static = rt.WorldGeometry(_subscene(scene, self.static_ids), self._static_models, {}, np.zeros(3))
        self.static.obj = self.static_ids[self.static.obj]  # scene object indices
        self.static_caster = rt._Caster(self.static, np.nonzero(np.linalg.norm(self.static.front, axis=1) > 0)[0])
        self.instances = _Instanced(scene, self.refl_ids, models)
        self.reflective = np.array([o.reflective for o in scene.objects], bool)
        self.tint = np.array([np.asarray(o.color, np.float64)[:3] for o in scene.objects]).reshape(-1, 3)

    def frame(self, frame: int):
        """(image (H, W, 3) float32, rays cast) of the animation's `frame`."""
        scene = self.scene
        inp = animation_input(scene, frame)
        models = np.asarray(inp.poses.matrices, np.float64)
        if not np.array_equal(models[self.static_ids], self._static_models):
            raise ValueError("the Embree peer keeps the static objects' BVH: they must not move")
        refl = rt.WorldGeometry(_subscene(scene, self.refl_ids), models[self.refl_ids], {}, np.zeros(3))
        refl.obj = self.refl_ids[refl.obj]
        self.instances.pose(models)
        both = _Both(self.static, self.static_caster, refl, self.instances)
        eye = np.asarray(inp.camera.eye, np.float64)
        width, height = self.size
        dirs = rt.eye_directions(inp.camera.basis(), scene.camera.fov, width, height).reshape(-1, 3)
        bg = np.asarray(scene.background, np.float64)[:3]
        image = np.tile(bg, (len(dirs), 1))
        origins = np.broadcast_to(eye, dirs.shape)
        tri, u, v = rt._front_hits(both, both, origins, dirs, np.full(len(dirs), -1))
        hit = np.nonzero(tri >= 0)[0]
        on_mirror = self.reflective[both.obj[tri[hit]]]
        mirror, diffuse = hit[on_mirror], hit[~on_mirror]
        image[diffuse] = both.shade(tri[diffuse], u[diffuse], v[diffuse])
        if len(mirror):
            t, mu, mv = tri[mirror], u[mirror], v[mirror]
            b = np.stack([1.0 - mu - mv, mu, mv], axis=1)
            point = (b[:, :, None] * both.pos[t]).sum(axis=1)
            n = rt._unit((b[:, :, None] * both.nrm[t]).sum(axis=1))
            d = dirs[mirror]
            n = np.where((np.linalg.norm(n, axis=1) > 0)[:, None], n, -d)
            n = np.where(((n * d).sum(axis=1) > 0)[:, None], -n, n)
            r = rt._unit(d - 2.0 * (d * n).sum(axis=1)[:, None] * n)
            rt_tri, ru, rv = rt._front_hits(both, both, point, r, t)
            c = np.tile(bg, (len(mirror), 1))
            got = rt_tri >= 0
            c[got] = both.shade(rt_tri[got], ru[got], rv[got])
            image[mirror] = c * self.tint[both.obj[t]]
        return image.reshape(height, width, 3).astype(np.float32), int(len(dirs) + len(mirror))

    def cube_maps(self, frame: int, res_list) -> tuple[list, int]:
        """Every texel of every reflector's cube map at `res_list` (0: none) for `frame`: a ray
        from the cube's center through each texel center, its own reflector left out and only
        front faces seen (rays pass through back faces), as epr's maps are drawn. Returns (per
        reflector (6, res, res) hit distance, inf where none; diffuse color (6, res, res, 3)),
        and the rays cast."""
        models = np.asarray(animation_input(self.scene, frame).poses.matrices, np.float64)
        refl = rt.WorldGeometry(_subscene(self.scene, self.refl_ids), models[self.refl_ids], {}, np.zeros(3))
        refl.obj = self.refl_ids[refl.obj]
        self.instances.pose(models)
        both = _Both(self.static, self.static_caster, refl, self.instances)
        maps, rays = [], 0
        for k, (i, res) in enumerate(zip(self.refl_ids, res_list)):
            if not res:
                maps.append(None)
                continue
            center = models[i, :3, 3]
            dirs = rt.texel_directions(int(res)).reshape(-1, 3)
            self.instances.skip = k
            try:
                tri, u, v = rt._front_hits(both, both, np.broadcast_to(center, dirs.shape), dirs, np.full(len(dirs), -1))
            finally:
                self.instances.skip = None
            hit = tri >= 0
            dist = np.full(len(dirs), np.inf)
            b = np.stack([1.0 - u[hit] - v[hit], u[hit], v[hit]], axis=1)
            dist[hit] = np.linalg.norm((b[:, :, None] * both.pos[tri[hit]]).sum(axis=1) - center, axis=1)
            color = np.zeros((len(dirs), 3))
            color[hit] = both.shade(tri[hit], u[hit], v[hit])
            maps.append((dist.reshape(6, res, res), color.reshape(6, res, res, 3)))
            rays += len(dirs)
        return maps, rays
