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
from .device import event_ms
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


class SceneGeometry:
    """Device copies of a scene's meshes and the per-frame transformed vertices."""

    def __init__(self, device, scene, options, local_size=None, lod=False, view_cull=True):
        """lod: also upload every mesh's coarser levels (see lod.py), after all the full meshes,
        for the point techniques to sample; `n_triangles` counts the full meshes only. view_cull:
        keep each frame's bounding spheres of the rasterizer's groups of eight triangles
        (`item_spheres`) for its views' frustum cull."""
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
        local_pos = _f4(np.concatenate([v for _, v, _, _ in parts])) if parts else np.zeros((0, 4), np.float32)
        local_nrm = _f4(np.concatenate([n for _, _, n, _ in parts])) if parts else np.zeros((0, 4), np.float32)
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
        self._kernel = device.kernel("shade.cl", "transform_shade", options)
        self._list_kernel = device.kernel("shade.cl", "transform_shade_list", options)
        self.n_items = 0
        self.items = device.placeholder()  # per eight full-mesh triangles: this frame's bounding sphere
        if view_cull and self.n_triangles:
            spheres, owners = _item_spheres(local_pos, self.tris_host[:self.n_triangles])
            self.n_items = len(spheres)
            self._item_local = cl.Buffer(ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=spheres)
            self._item_object = cl.Buffer(ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=owners)
            self.items = cl.Buffer(ctx, MF.READ_WRITE, 16 * self.n_items)
            self._scale = cl.Buffer(ctx, MF.READ_ONLY, 4 * max(n_obj, 1))
            self._item_kernel = device.kernel("shade.cl", "item_spheres", options)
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

    def transform(self, frame: int, origin) -> float:
        """Transform and shade the full meshes' vertices for `frame` relative to `origin`;
        returns ms. Levels of detail wait for shade_levels, once the frame knows which it uses."""
        scene = self.scene
        n_obj = len(scene.objects)
        if n_obj == 0:
            return 0.0
        models = np.array(scene.model_matrices(frame), np.float64).reshape(n_obj, 4, 4)
        self.models = models
        self.scales = np.linalg.svd(models[:, :3, :3], compute_uv=False).max(axis=1)
        if self.n_vertices == 0:
            return 0.0
        rel = models.copy()
        rel[:, :3, 3] -= np.asarray(origin, np.float64)
        normal_m = np.linalg.inv(models[:, :3, :3]).transpose(0, 2, 1)
        x = np.zeros((n_obj, 3, 4), np.float32)
        x[:] = rel[:, :3, :4]
        nx = np.zeros((n_obj, 3, 4), np.float32)
        nx[:, :, :3] = normal_m
        q = self.device.queue
        cl.enqueue_copy(q, self.xform, x)
        cl.enqueue_copy(q, self.nxform, nx)
        light = scene.light
        self._shade = structs.make(structs.SHADE_PARAMS,
                                   light_pos=np.asarray(light.position, np.float64) - np.asarray(origin, np.float64),
                                   light_color=light.color, ambient=light.ambient, n_vertices=self.n_full_vertices)
        if self.n_full_vertices == 0:
            return 0.0
        # eight vertices a work item (shade.cl)
        ev = [self.device.launch(self._kernel, (self.n_full_vertices + 7) // 8, self._shade, self.local_pos,
                                 self.local_nrm, self.vertex_object, self.xform, self.nxform, self.albedo,
                                 self.pos, self.nrm, self.color, local_size=self.local_size)]
        if self.n_items:
            cl.enqueue_copy(q, self._scale, self.scales.astype(np.float32))
            ev.append(self.device.launch(self._item_kernel, self.n_items, np.uint32(self.n_items), self._item_local,
                                         self._item_object, self.xform, self._scale, self.items,
                                         local_size=self.local_size))
        return event_ms(ev)

    def shade_levels(self, objects, levels) -> tuple[int, float]:
        """Transform and shade, with this frame's matrices (after transform), the vertices of
        level levels[g] of object objects[g] where that is a coarser level; (vertices, ms)."""
        ranges = sorted(self.level_vertices[(int(o), int(v))] for o, v in zip(objects, levels) if v > 0)
        if not ranges:
            return 0, 0.0
        key = tuple(ranges)
        if self._level_list is None or self._level_list[0] != key:
            ids = np.concatenate([np.arange(a, a + n, dtype=np.uint32) for a, n in ranges])
            buf = cl.Buffer(self.device.ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=ids)
            self._level_list = (key, buf, len(ids))
        _, buf, n = self._level_list
        p = self._shade.copy()
        p["n_vertices"] = n
        ev = self.device.launch(self._list_kernel, n, p, buf, self.local_pos, self.local_nrm, self.vertex_object,
                                self.xform, self.nxform, self.albedo, self.pos, self.nrm, self.color,
                                local_size=self.local_size)
        return n, event_ms([ev])

    def read_positions(self) -> np.ndarray:
        """Every vertex's transformed position; a level's are from the last frame that sampled it."""
        out = np.empty((self.n_vertices, 4), np.float32)
        cl.enqueue_copy(self.device.queue, out, self.pos)
        return out[:, :3]

