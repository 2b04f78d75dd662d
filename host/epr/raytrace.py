"""References through Intel Embree (`embreex`, an optional extra): exact one-bounce reflections,
and the ideal cube map.

- `raytrace` makes the image itself: a ray per pixel from the eye; a diffuse hit is shaded as epr
  shades it (per-vertex diffuse + ambient from the scene's one point light, as kernels/shade.cl,
  interpolated with the hit's barycentrics, as kernels/composite.cl); a mirror hit reflects the
  ray once about the interpolated normal and shows what the reflected ray hits, shaded the same
  diffuse way (a mirror seen in a mirror shows its diffuse color, as epr's one-bounce cube maps
  do), tinted by the mirror's color; a miss shows the background. The reflected ray starts at the
  mirror's surface, so there is no parallax, and a non-convex mirror sees itself.
- `ideal` is a cube-map technique: every texel of every cube map is an exact ray cast from the
  cube's center through the texel's center (the reflector itself left out and only front faces
  seen, as the rasterized maps do), its color the same diffuse shade quantized to RGBA8; epr's own
  lookups and composite then make the image. Against `raytrace` it measures cube mapping's own
  error; a technique against it measures only that technique's.

Both are references: nothing here uses epr's kernels or its cube-face code (the GL cube-map table
and the shading formulas are written out again). Everything is float64 on the host, relative to
the eye (or to the cube's center), handed to Embree in float32. Only front faces are hit
(counter-clockwise seen from the ray's origin), as epr culls back faces.
"""

from __future__ import annotations

import time

import numpy as np

from .errors import InputError
from .techniques import Technique, register

EXTRA = "embreex"
MAX_BACK_FACES = 32  # back faces a reflected ray may pass through before it counts as a miss


def _embree():
    try:
        import embreex.mesh_construction as mc
        import embreex.rtcore_scene as rs
    except ImportError:
        raise InputError("--technique", "raytrace and ideal need Intel Embree through the optional "
                                        f"'{EXTRA}' package: pip install {EXTRA} (it is in the 'test' extra: "
                                        "pip install -e '.[test]')") from None
    return mc, rs


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 0, v / np.where(n > 0, n, 1.0), 0.0)


class WorldGeometry:
    """One frame's triangles in float64 world space about `origin`: positions (T, 3, 3), vertex
    normals (T, 3, 3), shaded vertex colors (T, 3, 3), object per triangle, front normals (T, 3)."""

    def __init__(self, scene, models, vertices, origin):
        origin = np.asarray(origin, np.float64)
        light = scene.light
        lpos = np.asarray(light.position, np.float64) - origin
        lcol = np.asarray(light.color, np.float64)
        amb = float(light.ambient)
        pos, nrm, col, obj = [], [], [], []
        for i, o in enumerate(scene.objects):
            m = np.asarray(models[i], np.float64)
            lin = m[:3, :3]
            local = np.asarray(vertices[i], np.float64) if i in vertices else o.mesh.vertices
            faces = o.mesh.faces
            if i in vertices:  # a deformed object: its normals made again from its positions
                fn = np.cross(local[faces[:, 1]] - local[faces[:, 0]], local[faces[:, 2]] - local[faces[:, 0]])
                if o.mesh.smooth:
                    ln = np.zeros_like(local)
                    for k in range(3):
                        np.add.at(ln, faces[:, k], fn)
                    ln = _unit(ln)
                else:
                    ln = _unit(np.repeat(fn, 3, axis=0)) if len(local) == 3 * len(faces) else _unit(local)
            else:
                ln = o.mesh.normals
            wv = local @ lin.T + (m[:3, 3] - origin)
            wn = _unit(ln @ np.linalg.inv(lin))  # the inverse transpose, row vectors
            if np.linalg.det(lin) < 0:
                faces = faces[:, ::-1]  # a mirroring pose: keep fronts counter-clockwise
            # shade.cl's per-vertex shade: albedo * light * (ambient + (1 - ambient) * lambert)
            to_light = lpos - wv
            dist = np.linalg.norm(to_light, axis=1)
            lam = np.where(dist > 0, np.maximum((wn * to_light).sum(axis=1) / np.where(dist > 0, dist, 1.0), 0.0), 0.0)
            vc = np.asarray(o.color, np.float64)[None, :3] * lcol[None] * (amb + (1.0 - amb) * lam)[:, None]
            pos.append(wv[faces])
            nrm.append(wn[faces])
            col.append(vc[faces])
            obj.append(np.full(len(faces), i, np.int64))
        self.pos = np.concatenate(pos) if pos else np.zeros((0, 3, 3))
        self.nrm = np.concatenate(nrm) if nrm else np.zeros((0, 3, 3))
        self.col = np.concatenate(col) if col else np.zeros((0, 3, 3))
        self.obj = np.concatenate(obj) if obj else np.zeros(0, np.int64)
        self.front = np.cross(self.pos[:, 1] - self.pos[:, 0], self.pos[:, 2] - self.pos[:, 0])
        self.reflective = np.array([o.reflective for o in scene.objects], bool)
        self.tint = np.array([np.asarray(o.color, np.float64)[:3] for o in scene.objects]).reshape(-1, 3)

    def facing(self, point) -> np.ndarray:
        """Triangles (indices) whose front faces `point` (relative to the origin), nonzero area."""
        d = self.pos[:, 0] - np.asarray(point, np.float64)
        return np.nonzero(((self.front * d).sum(axis=1) < 0) & (np.linalg.norm(self.front, axis=1) > 0))[0]

    def shade(self, tri, u, v) -> np.ndarray:
        """Diffuse color at barycentrics (u, v) of triangles `tri` (composite.cl's blend)."""
        c = self.col[tri]
        return (1.0 - u - v)[:, None] * c[:, 0] + u[:, None] * c[:, 1] + v[:, None] * c[:, 2]


class _Caster:
    """An Embree scene of some triangles (indices into a WorldGeometry) about a point."""

    def __init__(self, geo, keep, about=(0.0, 0.0, 0.0)):
        mc, rs = _embree()
        self.keep = np.asarray(keep, np.int64)
        self.about = np.asarray(about, np.float64)
        self.scene = None
        if len(self.keep):
            self.scene = rs.EmbreeScene()
            mc.TriangleMesh(self.scene, (geo.pos[self.keep] - self.about).astype(np.float32))

    def cast(self, origins, dirs):
        """(triangle index or -1, t, u, v) of the nearest hit of each ray (origins about the origin)."""
        n = len(dirs)
        tri = np.full(n, -1, np.int64)
        t, u, v = np.full(n, np.inf), np.zeros(n), np.zeros(n)
        if self.scene is None or n == 0:
            return tri, t, u, v
        o = (np.asarray(origins, np.float64) - self.about).astype(np.float32)
        out = self.scene.run(np.ascontiguousarray(o), np.ascontiguousarray(dirs.astype(np.float32)), output=1)
        hit = out["primID"] >= 0
        tri[hit] = self.keep[out["primID"][hit]]
        t[hit] = out["tfar"][hit]
        u[hit], v[hit] = out["u"][hit], out["v"][hit]
        return tri, t, u, v


def _front_hits(geo, caster, origins, dirs, skip):
    """The nearest front-facing hit of each ray, passing through back faces and the triangle
    `skip` it starts on (as epr culls back faces); (triangle or -1, u, v)."""
    n = len(dirs)
    tri = np.full(n, -1, np.int64)
    u, v = np.zeros(n), np.zeros(n)
    todo = np.arange(n)
    org = np.asarray(origins, np.float64).copy()
    last = np.asarray(skip, np.int64).copy()
    for _ in range(MAX_BACK_FACES):
        if not len(todo):
            break
        h, t, hu, hv = caster.cast(org[todo], dirs[todo])
        hit = h >= 0
        front = np.zeros(len(todo), bool)
        front[hit] = (geo.front[h[hit]] * dirs[todo[hit]]).sum(axis=1) < 0
        good = front & (h != last[todo])
        tri[todo[good]], u[todo[good]], v[todo[good]] = h[good], hu[good], hv[good]
        again = hit & ~good
        idx = todo[again]
        # go on from just past the point hit (Embree's float32 hit can land on either side of the
        # triangle: a step of a few float32 ulps of the point's coordinates along the ray)
        hp = geo.pos[h[again]]
        p = (1.0 - hu[again] - hv[again])[:, None] * hp[:, 0] + hu[again, None] * hp[:, 1] \
            + hv[again, None] * hp[:, 2]
        step = 1e-6 * (np.abs(p).max(axis=1) + np.abs(caster.about).max()) + 1e-30
        org[idx] = p + step[:, None] * dirs[idx]
        last[idx] = h[again]
        todo = idx
    return tri, u, v


def eye_directions(basis, fov, width, height) -> np.ndarray:
    """(H, W, 3) unit rays through the pixel centers (row 0 at the top), float64."""
    right, up, forward = (np.asarray(a, np.float64) for a in basis)
    tan_y = np.tan(np.radians(fov) / 2.0)
    tan_x = tan_y * width / height
    fx = 2.0 * (np.arange(width) + 0.5) / width - 1.0
    fy = 2.0 * (np.arange(height) + 0.5) / height - 1.0
    d = forward[None, None] + fx[None, :, None] * (tan_x * right)[None, None] \
        - fy[:, None, None] * (tan_y * up)[None, None]
    return _unit(d)


def mirror_reflections(geo, dirs):
    """The exact one-bounce reflections of eye rays `dirs` (N, 3) (the eye at the origin): every
    ray's primary hit (triangle or -1, u, v) and, for the rays that hit a mirror, a dict of their
    indices (`pixels`), mirror triangle, hit point, reflected direction and the reflected ray's
    front hit (`hit`: triangle or -1, `u`, `v`)."""
    tri, _, u, v = _Caster(geo, geo.facing((0.0, 0.0, 0.0))).cast(np.zeros_like(dirs), dirs)
    hit = np.nonzero(tri >= 0)[0]
    mirror = hit[geo.reflective[geo.obj[tri[hit]]]]
    t, mu, mv = tri[mirror], u[mirror], v[mirror]
    b = np.stack([1.0 - mu - mv, mu, mv], axis=1)
    point = (b[:, :, None] * geo.pos[t]).sum(axis=1)
    n = _unit((b[:, :, None] * geo.nrm[t]).sum(axis=1))
    d = dirs[mirror]
    n = np.where((np.linalg.norm(n, axis=1) > 0)[:, None], n, -d)
    n = np.where(((n * d).sum(axis=1) > 0)[:, None], -n, n)  # seen from behind: its visible side
    r = _unit(d - 2.0 * (d * n).sum(axis=1)[:, None] * n)
    rt, ru, rv = np.full(len(mirror), -1, np.int64), np.zeros(len(mirror)), np.zeros(len(mirror))
    if len(mirror):
        everything = _Caster(geo, np.nonzero(np.linalg.norm(geo.front, axis=1) > 0)[0])
        rt, ru, rv = _front_hits(geo, everything, point, r, t)
    refl = {"pixels": mirror, "mirror": t, "point": point, "dir": r, "hit": rt, "u": ru, "v": rv}
    return (tri, u, v), refl


def trace_image(scene, models, vertices, eye, basis, fov, size):
    """Exact one-bounce reflections with epr's shading; (image (H, W, 3) float32, stats)."""
    width, height = size
    geo = WorldGeometry(scene, models, vertices, eye)
    dirs = eye_directions(basis, fov, width, height).reshape(-1, 3)
    bg = np.asarray(scene.background, np.float64)[:3]
    image = np.tile(bg, (len(dirs), 1))
    (tri, u, v), refl = mirror_reflections(geo, dirs)
    hit = np.nonzero(tri >= 0)[0]
    diffuse = hit[~geo.reflective[geo.obj[tri[hit]]]]
    image[diffuse] = geo.shade(tri[diffuse], u[diffuse], v[diffuse])
    mirror, rt = refl["pixels"], refl["hit"]
    if len(mirror):
        c = np.tile(bg, (len(mirror), 1))
        got = rt >= 0
        c[got] = geo.shade(rt[got], refl["u"][got], refl["v"][got])
        image[mirror] = c * geo.tint[geo.obj[refl["mirror"]]]
    stats = {"rays": int(len(dirs) + len(mirror)), "reflective_pixels": int(len(mirror)),
             "empty_lookups": 0}
    return image.reshape(height, width, 3).astype(np.float32), stats


# ---- the GL cube-map table, written out again (OpenGL 4.6, table 8.19) ----
# texel (face, row t, column s) -> direction: the face's point at |ma| = 1 with sc, tc at its center
_FACE_POINT = (
    lambda sc, tc, one: (one, -tc, -sc), lambda sc, tc, one: (-one, -tc, sc),
    lambda sc, tc, one: (sc, one, tc), lambda sc, tc, one: (sc, -one, -tc),
    lambda sc, tc, one: (sc, -tc, one), lambda sc, tc, one: (-sc, -tc, -one),
)


def texel_directions(res: int) -> np.ndarray:
    """(6, res, res, 3) unit directions through every texel center, float64."""
    c = (np.arange(res) + 0.5) / res * 2.0 - 1.0
    tc, sc = np.meshgrid(c, c, indexing="ij")
    one = np.ones_like(sc)
    return _unit(np.stack([np.stack(f(sc, tc, one), axis=-1) for f in _FACE_POINT]))


def ideal_cubemap(geo, center, skip_object: int, res: int) -> np.ndarray:
    """(6, res, res) packed words of the exact ray cast per texel center from `center` (about the
    geometry's origin), object `skip_object` left out: distance bits << 32 | RGBA8 of the diffuse
    shade (round half to even), all ones where nothing is hit."""
    center = np.asarray(center, np.float64)
    keep = geo.facing(center)
    keep = keep[geo.obj[keep] != skip_object]
    dirs = texel_directions(res).reshape(-1, 3)
    tri, t, u, v = _Caster(geo, keep, about=center).cast(np.broadcast_to(center, dirs.shape), dirs)
    words = np.full(len(dirs), np.uint64(0xFFFFFFFFFFFFFFFF), np.uint64)
    hit = tri >= 0
    rgb = np.rint(np.clip(geo.shade(tri[hit], u[hit], v[hit]), 0.0, 1.0) * 255.0).astype(np.uint64)
    color = rgb[:, 0] | (rgb[:, 1] << np.uint64(8)) | (rgb[:, 2] << np.uint64(16)) | np.uint64(255 << 24)
    dist = t[hit].astype(np.float32).view(np.uint32).astype(np.uint64)
    words[hit] = (dist << np.uint64(32)) | color
    return words.reshape(6, res, res)


class Ideal(Technique):
    """The ideal cube map: an exact Embree ray per texel from each cube's center (host, float64
    geometry), through epr's own lookups and composite."""

    name = "ideal"

    def __init__(self, device, plan, geometry):
        super().__init__(device, plan, geometry)
        _embree()

    def render(self, state, target):
        import pyopencl as cl
        t0 = time.perf_counter()
        g, layout = self.geometry, state.layout
        scene = g.scene
        # the posed meshes (a caller's deformed vertices are not seen here: the ideal maps use the rest shape)
        geo = WorldGeometry(scene, g.models, {}, state.origin)
        q = self.device.queue
        rays = 0
        for k in layout.active:
            res = int(layout.res[k])
            words = ideal_cubemap(geo, layout.centers_rel[k], int(layout.objects[k]), res).ravel()
            rays += words.size
            off = int(layout.offsets[k])
            if target.use64:
                cl.enqueue_copy(q, target.words, words, dst_offset=8 * off)
            else:  # the fallback's planes: distances, then the payloads
                cl.enqueue_copy(q, target.planes, (words >> np.uint64(32)).astype(np.uint32), dst_offset=4 * off)
                cl.enqueue_copy(q, target.planes, (words & np.uint64(0xFFFFFFFF)).astype(np.uint32),
                                dst_offset=4 * (target.n_texels + off))
        q.finish()
        return {"trace_ms": (time.perf_counter() - t0) * 1e3, "points": 0, "rays": rays}


class RayTrace(Technique):
    """Exact one-bounce reflections (Embree, host); makes the image, not cube maps."""

    name = "raytrace"
    makes_image = True  # Renderer hands it the frame's input and takes its Frame

    def __init__(self, device, plan, geometry):
        super().__init__(device, plan, geometry)
        _embree()

    def frame(self, renderer, frame: int, inp, t0: float):
        from .renderer import Frame
        scene = renderer.scene
        eye = np.asarray(inp.camera.eye, np.float64)
        models = np.array(inp.models, np.float64).reshape(len(scene.objects), 4, 4)
        t1 = time.perf_counter()
        image, st = trace_image(scene, models, inp.vertices or {}, eye, inp.camera.basis(), inp.fov, inp.size)
        trace_ms = (time.perf_counter() - t1) * 1e3
        refl = list(scene.reflectors)
        centers = models[refl, :3, 3] if refl else np.zeros((0, 3))
        stats = {"frame": int(frame), "technique": self.name, "device": "Embree (host CPU)",
                 "triangles": int(scene.triangle_count), "reflectors": len(refl), "cube_res": [0] * len(refl),
                 "texels": 0, "points": 0, **st, "trace_ms": trace_ms, "total_ms": trace_ms,
                 "wall_ms": (time.perf_counter() - t0) * 1e3}
        return Frame(index=int(frame), image=image, cubemaps=[np.zeros((6, 0, 0), np.uint64)] * len(refl),
                     cube_centers=centers, stats=stats)


register(Ideal)
register(RayTrace)
