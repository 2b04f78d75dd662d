"""Stage 1 of a frame: the scene's geometry on the device, transformed and shaded once.

The static mesh data (object-local vertices and normals, triangles with their object id) is
uploaded once. Each frame the host composes every object's model matrix relative to the frame
origin (the eye) in float64, and `transform_shade` produces world positions, normals and shaded
colors that every later stage of the frame reads.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from . import structs
from .device import event_ms, write
from .lod import LodTable, mesh_levels

MF = cl.mem_flags


def _f4(a) -> np.ndarray:
    out = np.zeros((len(a), 4), np.float32)
    out[:, :3] = a
    return out


NO_ITEM_OBJECT = 0xFFFFFFFF


def _item_spheres(local_pos, tris):
    """Per group of eight consecutive triangles (the rasterizer's work items): the bounding
    sphere (center, radius) of their vertices' float32 local positions in their object's frame,
    widened by a millionth, and the object; a group spanning objects gets an infinite radius
    (never culled) and no object."""
    n = len(tris)
    n_items = (n + 7) // 8
    pad = np.concatenate([tris, np.repeat(tris[-1:], n_items * 8 - n, axis=0)]).reshape(n_items, 8, 4)
    v = local_pos[pad[:, :, :3].astype(np.int64)][..., :3].astype(np.float64).reshape(n_items, 24, 3)
    lo, hi = v.min(axis=1), v.max(axis=1)
    center = (lo + hi) / 2.0
    radius = np.sqrt(((v - center[:, None, :]) ** 2).sum(axis=2)).max(axis=1)
    spheres = np.zeros((n_items, 4), np.float32)
    spheres[:, :3] = center
    # the float32 center is not the float64 one: the radius covers the difference too
    err = np.sqrt(((spheres[:, :3].astype(np.float64) - center) ** 2).sum(axis=1))
    spheres[:, 3] = (radius + err) * (1.0 + 1e-6) + 1e-30
    owner = pad[:, :, 3]
    mixed = (owner != owner[:, :1]).any(axis=1)
    spheres[mixed, 3] = np.inf
    objects = np.where(mixed, NO_ITEM_OBJECT, owner[:, 0]).astype(np.uint32)
    return spheres, objects


# widening of every group's cone angle (radians): what item_cones and group_backface's float32 work
# can turn a normal by (a matrix a similarity to CONE_SIMILAR: <= 3 of it; the float32 axis and
# cos/sin: a few 1e-7), with room to spare
CONE_SLACK = 1e-4
CONE_SIMILAR = 1e-5


def _item_cones(local_pos, tris, flip, centers):
    """Per group of eight consecutive triangles, like _item_spheres (whose float32 centers are
    `centers`): its normal cone in its object's frame, two float4s (item_cones, shade.cl, reads
    them): (axis, sin(A/2)), (k1, k2, E, T). The exact normals n = cross(l1 - l0, l2 - l0) of the
    float32 local vertices, in float64 (exact to ~1e-16), negated for the objects `flip` names
    (uploaded wound for a mirroring matrix, so that the matrix turns the axis with the fronts); the
    axis is their unit vectors' normalized sum (rounded to float32), A the largest angle from it
    plus CONE_SLACK; k1 and k2 the largest L / |n| and L^2 / |n| of its triangles (L: a triangle's
    longest edge), E the vertices' largest distance from the object's origin, T their largest
    distance from the plane through the center normal to the axis (a flat group: ~0); all rounded
    up. All zero (never culled): a group spanning objects, with a degenerate triangle, or A >= 80
    degrees (not worth the test)."""
    n = len(tris)
    n_items = (n + 7) // 8
    pad = np.concatenate([tris, np.repeat(tris[-1:], n_items * 8 - n, axis=0)]).reshape(n_items, 8, 4)
    v = local_pos[pad[:, :, :3].astype(np.int64)][..., :3].astype(np.float64)  # (items, 8, 3 vertices, 3)
    nrm = np.cross(v[:, :, 1] - v[:, :, 0], v[:, :, 2] - v[:, :, 0])
    owner = pad[:, :, 3]
    nrm *= np.where(flip[owner[:, :1].astype(np.int64)], -1.0, 1.0)[:, :, None]
    length = np.sqrt((nrm ** 2).sum(axis=2))
    edge = np.stack([np.sqrt(((v[:, :, (k + 1) % 3] - v[:, :, k]) ** 2).sum(axis=2)) for k in range(3)]).max(axis=0)
    safe = np.where(length > 0, length, 1.0)
    k1, k2 = (edge / safe).max(axis=1), (edge ** 2 / safe).max(axis=1)
    unit = nrm / safe[:, :, None]
    axis = unit.sum(axis=1)
    alen = np.sqrt((axis ** 2).sum(axis=1))
    axis = (axis / np.where(alen > 0, alen, 1.0)[:, None]).astype(np.float32).astype(np.float64)
    alen2 = np.sqrt((axis ** 2).sum(axis=1))
    cos_a = np.clip(np.einsum("gij,gj->gi", unit, axis).min(axis=1) / np.where(alen2 > 0, alen2, 1.0), -1.0, 1.0)
    angle = np.arccos(cos_a) + CONE_SLACK
    ok = ((length > 0).all(axis=1) & (alen > 0) & (angle < np.radians(80.0))
          & ~(owner != owner[:, :1]).any(axis=1) & (k2 < 1e30))
    extent = np.sqrt((v ** 2).sum(axis=3)).reshape(n_items, 24).max(axis=1)
    rel = v.reshape(n_items, 24, 3) - centers[:, None, :3].astype(np.float64)
    thick = np.abs(np.einsum("gvj,gj->gv", rel, axis)).max(axis=1) / np.where(alen2 > 0, alen2, 1.0)
    cones = np.zeros((n_items, 2, 4), np.float32)
    cones[:, 0, :3] = axis  # the kernel normalizes what the matrix makes of it
    sh = np.sin(angle / 2.0)
    s32 = sh.astype(np.float32)
    cones[:, 0, 3] = np.where(s32.astype(np.float64) < sh, np.nextafter(s32, np.float32(2)), s32)
    for k, x in enumerate((k1, k2, extent, thick)):
        cones[:, 1, k] = (x * (1.0 + 1e-6)).astype(np.float32)
    cones[~ok] = 0.0
    return cones.reshape(n_items * 2, 4)


class SceneGeometry:
    """Device copies of a scene's meshes and the per-frame transformed vertices."""

    def __init__(self, device, scene, options, local_size=None, lod=False, view_cull=True, group_backface=False):
        """lod: also upload every mesh's coarser levels (see lod.py), after all the full meshes,
        for the point techniques to sample; `n_triangles` counts the full meshes only. view_cull:
        keep each frame's bounding spheres of the rasterizer's groups of eight triangles
        (`item_spheres`) for its views' frustum cull. group_backface: also each group's normal
        cone (`item_cones`) for the rasterizer's group back-face cull (with the spheres)."""
        self.device = device
        self.local_size = local_size
        self.scene = scene
        ctx = device.ctx
        objs = scene.objects
        # (object, vertices, normals, faces) of every full mesh, then of every coarser level
        parts = [(i, o.mesh.vertices, o.mesh.normals, o.mesh.faces) for i, o in enumerate(objs)]
        levels = [mesh_levels(o.mesh, device) if lod else [] for o in objs]
        parts += [(i, lv.vertices, lv.normals, lv.faces) for i, lvs in enumerate(levels) for lv in lvs]
        nv = [len(v) for _, v, _, _ in parts]
        vbase = np.concatenate([[0], np.cumsum(nv)]).astype(np.int64)
        self.vertex_base = vbase[:len(objs) + 1]
        self.n_vertices = int(vbase[-1])             # with every level's
        self.n_full_vertices = int(vbase[len(objs)])  # the full meshes' (shaded every frame)
        tris = []
        for k, (i, _, _, faces) in enumerate(parts):
            t = np.empty((len(faces), 4), np.uint32)
            if np.linalg.det(objs[i].model_matrix()[:3, :3]) < 0:
                faces = faces[:, ::-1]  # a mirroring transform flips the winding; keep fronts CCW
            t[:, :3] = faces + vbase[k]
            t[:, 3] = i
            tris.append(t)
        self.tris_host = np.concatenate(tris) if tris else np.zeros((0, 4), np.uint32)
        tbase = np.concatenate([[0], np.cumsum([len(f) for _, _, _, f in parts])]).astype(np.int64)
        self.triangle_base = tbase[:len(objs) + 1]
        self.n_triangles = int(self.triangle_base[-1])
        # where each object's levels are (only its full mesh without lod); (object, level >= 1) ->
        # its vertices' (first, count), shaded only in frames that sample it
        starts = [[int(tbase[i])] for i in range(len(objs))]
        counts = [[len(o.mesh.faces)] for o in objs]
        errors = [[0.0] for _ in objs]
        self.level_vertices = {}
        for k, (i, v, _, faces) in enumerate(parts[len(objs):], start=len(objs)):
            self.level_vertices[(i, len(starts[i]))] = (int(vbase[k]), len(v))
            starts[i].append(int(tbase[k]))
            counts[i].append(len(faces))
        radii = [[o.mesh.bounding_radius] for o in objs]
        for i, lvs in enumerate(levels):
            errors[i] += [lv.error for lv in lvs]
            radii[i] += [float(np.sqrt((lv.vertices ** 2).sum(axis=1).max())) for lv in lvs]
        self._level_list = None  # (key, uploaded vertex list, its length)
        self.lod = LodTable(starts, counts, errors, np.array([o.mesh.bounding_radius for o in objs]), radii)
        self.models = np.zeros((0, 4, 4))  # this frame's model matrices (world), set by transform
        self.scales = np.zeros(0)          # ... and each one's largest singular value
        self._last_linear = None           # the last frame's 3x3 parts (bits) and what was made of them
        local_pos = _f4(np.concatenate([v for _, v, _, _ in parts])) if parts else np.zeros((0, 4), np.float32)
        local_nrm = _f4(np.concatenate([n for _, _, n, _ in parts])) if parts else np.zeros((0, 4), np.float32)
        self._local_pos_host = local_pos  # the item spheres of a deformed object are remade from it
        # per object: whether its uploaded triangles are wound for a mirroring (det < 0) transform
        self._mirrored = np.array([np.linalg.det(o.model_matrix()[:3, :3]) < 0 for o in objs], bool)
        self._deformed = set()  # objects whose uploaded vertices are not their meshes' (deform)
        self._rest_lod = {}     # ... and their own levels' (errors, radii), to restore
        vobj = np.repeat(np.array([i for i, _, _, _ in parts], np.uint32), nv)
        self.albedo_host = _f4(np.array([o.color for o in objs], np.float64).reshape(-1, 3))
        self.local_pos = cl.Buffer(ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=local_pos)
        self.local_nrm = cl.Buffer(ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=local_nrm)
        self.vertex_object = cl.Buffer(ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=vobj)
        self.tris = cl.Buffer(ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=self.tris_host)
        self.albedo = cl.Buffer(ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=self.albedo_host)
        n_obj = len(objs)
        self.xform = cl.Buffer(ctx, MF.READ_ONLY, 3 * 16 * max(n_obj, 1))
        self.nxform = cl.Buffer(ctx, MF.READ_ONLY, 3 * 16 * max(n_obj, 1))
        size = 16 * max(self.n_vertices, 1)
        self.pos = cl.Buffer(ctx, MF.READ_WRITE, size)
        self.nrm = cl.Buffer(ctx, MF.READ_WRITE, size)
        self.color = cl.Buffer(ctx, MF.READ_WRITE, size)
        self._options = options
        self._kernel = device.kernel("shade.cl", "transform_shade", options)
        self._list_kernel = device.kernel("shade.cl", "transform_shade_list", options)
        self.n_items = 0
        self.items = device.placeholder()  # per eight full-mesh triangles: this frame's bounding sphere
        self.cones = device.placeholder()  # per eight full-mesh triangles: this frame's normal cone (two float4s)
        self._cone_kernel = None
        if (view_cull or group_backface) and self.n_triangles:
            spheres, owners = _item_spheres(local_pos, self.tris_host[:self.n_triangles])
            self.n_items = len(spheres)
            self._item_local = cl.Buffer(ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=spheres)
            self._item_object = cl.Buffer(ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=owners)
            self.items = cl.Buffer(ctx, MF.READ_WRITE, 16 * self.n_items)
            self._scale = cl.Buffer(ctx, MF.READ_ONLY, 4 * max(n_obj, 1))
            self._item_kernel = device.kernel("shade.cl", "item_spheres", options)
            if group_backface:
                cones = _item_cones(local_pos, self.tris_host[:self.n_triangles], self._mirrored, spheres)
                self._cone_local = cl.Buffer(ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=cones)
                self.cones = cl.Buffer(ctx, MF.READ_WRITE, cones.nbytes)
                self._cone_scale = cl.Buffer(ctx, MF.READ_ONLY, 4 * max(n_obj, 1))
                self._cone_kernel = device.kernel("shade.cl", "item_cones", options)
                # per object the 3x3 part (float64 bits) its world cones were last turned by (NaN:
                # not yet, or its local cones changed): only the objects whose part changed are redone
                self._cone_linear = np.full((n_obj, 3, 3), np.nan)
        # scene extent, for near planes and bounds that must scale with the scene: the radius of
        # a sphere about the center of the objects' bounding spheres' box, so it does not grow
        # with the scene's distance from the world origin (a translated scene renders the same)
        centers, radii = [], []
        for o in objs:
            m = o.model_matrix()
            scale = np.abs(np.linalg.svd(m[:3, :3], compute_uv=False)).max()
            centers.append(m[:3, 3])
            radii.append(scale * o.mesh.bounding_radius)
        radius = 0.0
        if objs:
            centers, radii = np.array(centers), np.array(radii)
            mid = ((centers - radii[:, None]).min(axis=0) + (centers + radii[:, None]).max(axis=0)) / 2.0
            radius = float((np.linalg.norm(centers - mid, axis=1) + radii).max())
        self.scene_radius = max(radius, 1e-30)

    def transform(self, frame: int, origin, models=None) -> list:
        """Transform and shade the full meshes' vertices for `frame` relative to `origin`;
        returns the kernels' events (not waited for: the frame reads its times at its end).
        `models`: this frame's (N, 4, 4) model matrices of the objects' centered local frames
        (None: the scene's animation at `frame`). Levels of detail wait for
        shade_levels, once the frame knows which it uses."""
        scene = self.scene
        n_obj = len(scene.objects)
        if n_obj == 0:
            return []
        if models is None:
            models = scene.model_matrices(frame)
        models = np.array(models, np.float64).reshape(n_obj, 4, 4)
        self.models = models
        mirrored, self.scales, normal_m = self._linear_parts(models[:, :3, :3])
        self.lod.frame_scales = (models, self.scales)  # choose's scales for these very matrices
        self._wind(mirrored)
        if self.n_vertices == 0:
            return []
        rel = models.copy()
        rel[:, :3, 3] -= np.asarray(origin, np.float64)
        x = np.zeros((n_obj, 3, 4), np.float32)
        x[:] = rel[:, :3, :4]
        nx = np.zeros((n_obj, 3, 4), np.float32)
        nx[:, :, :3] = normal_m
        q = self.device.queue
        # not waited for (the queue is in order); the events keep x and nx alive until the next frame's
        self._copies = [write(q, self.xform, x), write(q, self.nxform, nx)]
        light = scene.light
        self._shade = structs.make(structs.SHADE_PARAMS,
                                   light_pos=np.asarray(light.position, np.float64) - np.asarray(origin, np.float64),
                                   light_color=light.color, ambient=light.ambient, n_vertices=self.n_full_vertices)
        if self.n_full_vertices == 0:
            return []
        # eight vertices a work item (shade.cl)
        ev = [self.device.launch(self._kernel, (self.n_full_vertices + 7) // 8, p=self._shade, **self._shade_args(),
                                 local_size=self.local_size)]
        if self.n_items:
            self._copies.append(write(q, self._scale, self.scales.astype(np.float32)))
            ev.append(self.device.launch(self._item_kernel, self.n_items, n_items=np.uint32(self.n_items),
                                         in_object=self._item_local, item_object=self._item_object, xform=self.xform,
                                         scale=self._scale, out=self.items, local_size=self.local_size))
        if self._cone_kernel is not None:
            ev += self._turn_cones(models[:, :3, :3], x)
        return ev

    def _linear_parts(self, lin):
        """Per object: whether its 3x3 part mirrors (det < 0), its largest singular value and its
        normal matrix (inverse transpose). Most objects do not move: only the rows that differ
        from the last frame's are factored again (the same per-matrix LAPACK calls, the same bits)."""
        bits = np.ascontiguousarray(lin).view(np.uint64)  # bitwise: -0.0 and NaN are changes too
        last = self._last_linear
        if last is None or last[0].shape != bits.shape:
            changed = np.arange(len(lin))
            mirrored, scales, normal_m = np.zeros(len(lin), bool), np.zeros(len(lin)), np.zeros(lin.shape)
        else:
            changed = np.nonzero((bits != last[0]).any(axis=(1, 2)))[0]
            mirrored, scales, normal_m = (a.copy() for a in last[1:])
        if len(changed):
            part = lin[changed]
            mirrored[changed] = np.linalg.det(part) < 0
            scales[changed] = np.linalg.svd(part, compute_uv=False).max(axis=1)
            normal_m[changed] = np.linalg.inv(part).transpose(0, 2, 1)
        self._last_linear = (bits.copy(), mirrored, scales, normal_m)
        return mirrored, scales, normal_m

    def _shade_args(self) -> dict:
        """transform_shade's and transform_shade_list's buffers: the meshes in, this frame's vertices out."""
        return dict(local_pos=self.local_pos, local_nrm=self.local_nrm, vertex_object=self.vertex_object,
                    xform=self.xform, nxform=self.nxform, albedo=self.albedo, out_pos=self.pos, out_nrm=self.nrm,
                    out_color=self.color)

    def positions_about(self, point, all_vertices=False) -> tuple:
        """This frame's vertex positions (the full meshes', or with all_vertices every level's
        too) and the rasterizer's group spheres, relative to world `point` (a cube map's center),
        composed in float64 and rounded once: (positions, spheres, device ms). Geometry near the
        point is then placed to float32 precision about it, whatever its distance from the eye.
        The buffers are reused by the next call (the queue is in order)."""
        n = self.n_vertices if all_vertices else self.n_full_vertices
        ctx, q = self.device.ctx, self.device.queue
        if getattr(self, "_about_pos", None) is None:
            self._about_pos = cl.Buffer(ctx, MF.READ_WRITE, 16 * max(self.n_vertices, 1))
            self._about_xform = cl.Buffer(ctx, MF.READ_ONLY, 3 * 16 * max(len(self.scene.objects), 1))
            self._about_items = cl.Buffer(ctx, MF.READ_WRITE, 16 * self.n_items) if self.n_items else self.items
            self._about_kernel = self.device.kernel("shade.cl", "transform_positions", self._options)
        rel = np.array(self.models, np.float64)
        rel[:, :3, 3] -= np.asarray(point, np.float64)
        cl.enqueue_copy(q, self._about_xform, np.ascontiguousarray(rel[:, :3, :4], np.float32))
        ev = []
        if n:
            ev.append(self.device.launch(self._about_kernel, n, n_vertices=np.uint32(n), local_pos=self.local_pos,
                                         vertex_object=self.vertex_object, xform=self._about_xform,
                                         out_pos=self._about_pos, local_size=self.local_size))
        if self.n_items:
            ev.append(self.device.launch(self._item_kernel, self.n_items, n_items=np.uint32(self.n_items),
                                         in_object=self._item_local, item_object=self._item_object,
                                         xform=self._about_xform, scale=self._scale, out=self._about_items,
                                         local_size=self.local_size))
        return self._about_pos, self._about_items, event_ms(ev)

    def _turn_cones(self, lin, x) -> list:
        """item_cones over the groups of the objects whose 3x3 part `lin` changed since their cones
        were last turned (a world cone depends on nothing else: most objects keep theirs from frame
        to frame); one launch per run of consecutive such objects. x: the float32 matrices the
        kernels use. Returns the events."""
        changed = ~(np.ascontiguousarray(lin).view(np.uint64) == np.ascontiguousarray(self._cone_linear).view(np.uint64)).all(axis=(1, 2))
        if not changed.any():
            return []
        # per object 1 / its float32 matrix's smallest singular value squared where that matrix is a
        # similarity (else 0: its groups are not culled)
        sv = np.linalg.svd(x[:, :, :3].astype(np.float64), compute_uv=False)
        similar = (sv[:, 0] <= sv[:, -1] * (1.0 + CONE_SIMILAR)) & (sv[:, -1] > 1e-15)
        cs = np.where(similar, (1.0 + 1e-6) / np.where(similar, sv[:, -1], 1.0) ** 2, 0.0).astype(np.float32)
        q = self.device.queue
        self._copies.append(write(q, self._cone_scale, cs))
        ev = []
        idx = np.nonzero(changed)[0]
        runs = np.split(idx, np.nonzero(np.diff(idx) > 1)[0] + 1)
        for run in runs:
            g0 = int(self.triangle_base[run[0]]) // 8
            g1 = min((int(self.triangle_base[run[-1] + 1]) + 7) // 8, self.n_items)
            if g1 > g0:
                ev.append(self.device.launch(self._cone_kernel, g1 - g0, first=np.uint32(g0), n_items=np.uint32(g1),
                                             in_cone=self._cone_local, item_object=self._item_object, xform=self.xform,
                                             scale=self._scale, inv_sigma2=self._cone_scale, out=self.cones,
                                             local_size=self.local_size))
        self._cone_linear[changed] = lin[changed]
        return ev

    def _wind(self, mirrored) -> None:
        """Rewind the triangles (every level) of each object whose transform changed between
        mirroring and not since they were uploaded, so fronts stay counter-clockwise."""
        changed = np.nonzero(mirrored != self._mirrored)[0]
        if not len(changed):
            return
        q = self.device.queue
        for i in changed:
            for start, count in zip(self.lod.starts[i], self.lod.counts[i]):
                rows = self.tris_host[start:start + count]
                rows[:, :3] = rows[:, 2::-1].copy()
                if count:
                    cl.enqueue_copy(q, self.tris, np.ascontiguousarray(rows), dst_offset=16 * start)
        self._mirrored = np.array(mirrored, bool)

    def deform(self, vertices) -> None:
        """This frame's vertices of deforming objects: {object index: (V, 3) float64 positions in
        its centered local frame, V and order its mesh's}; every object not named gets its mesh's
        own again. A deformed object's normals are remade (smooth: area-weighted vertex normals;
        faceted: face normals), its levels of detail are not used (only its full mesh is sampled)
        and its bounding radius and view-cull spheres follow the new positions. Call before
        transform."""
        from .scene import face_normals, vertex_normals

        objs = self.scene.objects
        for i in sorted(self._deformed - set(vertices)):  # back to the rest shape
            m = objs[i].mesh
            self._upload_vertices(i, m.vertices, m.normals)
            lv = self._rest_lod.pop(i)
            self.lod.errors[i], self.lod.level_radius[i] = lv
            self.lod.local_radius[i] = m.bounding_radius
        for i, v in sorted(vertices.items()):
            m = objs[i].mesh
            v = np.asarray(v, np.float64)
            if m.smooth:
                n = vertex_normals(v, m.faces)
            else:
                n = np.repeat(face_normals(v, m.faces), 3, axis=0)  # unmerged: three vertices a face
            self._upload_vertices(i, v, n)
            if i not in self._rest_lod:
                self._rest_lod[i] = (self.lod.errors[i], self.lod.level_radius[i])
            r = float(np.sqrt((v ** 2).sum(axis=1).max()))
            self.lod.errors[i], self.lod.level_radius[i] = [0.0], [r]
            self.lod.local_radius[i] = r
        if self._deformed or vertices:
            self.lod.changed()  # what was made of the levels' errors and radii is stale
        self._deformed = set(vertices)

    def _upload_vertices(self, i, v, n) -> None:
        """Object i's full-mesh local positions and normals, and its view-cull spheres."""
        q = self.device.queue
        a, b = int(self.vertex_base[i]), int(self.vertex_base[i + 1])
        pos = _f4(v)
        self._local_pos_host[a:b] = pos
        if b > a:
            cl.enqueue_copy(q, self.local_pos, pos, dst_offset=16 * a)
            cl.enqueue_copy(q, self.local_nrm, _f4(n), dst_offset=16 * a)
        if self.n_items:
            # the groups of eight triangles that hold any of object i's (a group spanning objects
            # is never culled, but remade the same way)
            t0, t1 = int(self.triangle_base[i]), int(self.triangle_base[i + 1])
            g0, g1 = t0 // 8, min((t1 + 7) // 8, self.n_items)
            if g1 > g0:
                rows = self.tris_host[8 * g0:min(8 * g1, self.n_triangles)]
                spheres, _ = _item_spheres(self._local_pos_host, rows)
                cl.enqueue_copy(q, self._item_local, spheres, dst_offset=16 * g0)
                if self._cone_kernel is not None:
                    cones = _item_cones(self._local_pos_host, rows, self._mirrored, spheres)
                    cl.enqueue_copy(q, self._cone_local, cones, dst_offset=32 * g0)
                    self._cone_linear[i] = np.nan  # its world cones are turned again this frame

    def shade_levels(self, objects, levels) -> tuple[int, list]:
        """Transform and shade, with this frame's matrices (after transform), the vertices of
        level levels[g] of object objects[g] where that is a coarser level; (vertices, the
        events: not waited for)."""
        ranges = sorted(self.level_vertices[(int(o), int(v))] for o, v in zip(objects, levels) if v > 0)
        if not ranges:
            return 0, []
        key = tuple(ranges)
        if self._level_list is None or self._level_list[0] != key:
            ids = np.concatenate([np.arange(a, a + n, dtype=np.uint32) for a, n in ranges])
            buf = cl.Buffer(self.device.ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=ids)
            self._level_list = (key, buf, len(ids))
        _, buf, n = self._level_list
        p = self._shade.copy()
        p["n_vertices"] = n
        ev = self.device.launch(self._list_kernel, n, p=p, list=buf, **self._shade_args(), local_size=self.local_size)
        return n, [ev]

    def read_positions(self) -> np.ndarray:
        """Every vertex's transformed position; a level's are from the last frame that sampled it."""
        out = np.empty((self.n_vertices, 4), np.float32)
        cl.enqueue_copy(self.device.queue, out, self.pos)
        return out[:, :3]

