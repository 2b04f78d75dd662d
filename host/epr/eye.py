"""The eye's stages: the eye pass (depth | triangle id), the lookups and the composite (deferred
shading).

The eye pass rasterizes every triangle with the same rasterizer as MVR, keeping the nearest
triangle id per pixel. The lookups re-intersect each mirror pixel's ray with its triangle for
exact barycentrics and choose the cube-map texel along the reflection of the view ray about the
interpolated normal; they need only the frame's cube-map layout, so they run before the cube maps
are drawn (and can mark the texels read: readmask.py). The composite then shades diffuse pixels
from the vertex colors and mirror pixels from their chosen texels.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from . import structs
from .device import Uploads
from .texels import TexelTarget
from .views import eye_rows

MF = cl.mem_flags
NO_OBJECT = 0xFFFFFFFF


class EyeStage:
    def __init__(self, device, plan, geometry, width: int, height: int):
        self.device = device
        self.plan = plan
        self.config = plan.config
        self.geometry = geometry
        self.width, self.height = int(width), int(height)
        self.target = TexelTarget(device, plan, "the eye buffer", "--size")
        self.target.ensure(self.width * self.height)
        ctx = device.ctx
        self._upload = Uploads(device)
        self.image = cl.Buffer(ctx, MF.WRITE_ONLY, 12 * self.width * self.height)  # packed rgb: read as is
        self.counters = cl.Buffer(ctx, MF.READ_WRITE, 8)
        self.lookup = cl.Buffer(ctx, MF.READ_WRITE, 4 * self.width * self.height)
        self._bilinear = np.uint32(self.config.lookup_filter == "bilinear")
        # the bilinear filter blends about each lookup's direction, which the lookups keep per pixel
        self.lookup_dir = cl.Buffer(ctx, MF.READ_WRITE, 16 * self.width * self.height) if self._bilinear else None
        self._seen = None
        self._raster = [device.kernel("raster.cl", "raster_id", plan.options("raster", p)) for p in self.target.passes]
        self._composite = device.kernel("composite.cl", "composite", plan.options("composite"))
        self._lookups = device.kernel("composite.cl", "cube_lookups", plan.options("composite"))
        self._distance = self.config.lookup == "distance"
        if self._distance:  # the distance search after the cube maps, and its read mask (composite.cl)
            self._search = device.kernel("composite.cl", "distance_lookups", plan.options("composite"))
            self._mark_arcs = device.kernel("composite.cl", "mark_arcs", plan.options("composite"))

    def _tables(self, layout):
        """Per object its reflector slot (-1: none); per slot its tint and cube map (offset, res)."""
        n = len(layout.objects)
        obj_ref = np.full(max(len(self.geometry.scene.objects), 1), -1, np.int32)
        obj_ref[layout.objects] = np.arange(n, dtype=np.int32)
        tint = np.zeros((max(n, 1), 4), np.float32)
        cube = np.zeros((max(n, 1), 2), np.uint32)
        center = np.zeros((max(n, 1), 4), np.float32)  # cube centers relative to the eye (the distance search)
        if n:
            tint[:n, :3] = self.geometry.albedo_host[layout.objects, :3]
            cube[:n, 0] = layout.offsets
            cube[:n, 1] = layout.res
            center[:n, :3] = layout.centers_rel
        self._centers = self._upload("center", center) if self._distance else None
        return self._upload("object_reflector", obj_ref), self._upload("tint", tint), self._upload("cube", cube)

    def eye_pass(self, camera, basis, near) -> list:
        """Rasterize the eye's view (depth along the view axis | triangle id); returns the events (not
        waited for). It needs no cube map, so it runs first and tells which reflectors the eye sees."""
        g = self.geometry
        right, up, forward = basis
        rx, ry, rw, self._tan = eye_rows(right, up, forward, camera.fov, self.width, self.height)
        self._basis = basis
        t = self.target
        ev = t.clear()
        v = structs.make(structs.VIEW_PARAMS, row_x=rx, row_y=ry, row_w=rw, origin=(0, 0, 0),
                         width=self.width, height=self.height, near=near, skip_object=NO_OBJECT,
                         n_triangles=g.n_triangles, out_offset=0, n_texels=t.n_texels)
        ls = self.plan.work_group
        if g.n_triangles:
            for kern in self._raster:
                ev.append(self.device.launch(kern, self.plan.raster_items(g.n_triangles), v=v, pos=g.pos, tris=g.tris,
                                             out=t.draw_buffer, items=g.items, cones=g.cones,
                                             local_size=ls))
        ev += t.finish()
        return ev

    def seen_objects(self, objects) -> tuple[np.ndarray, list]:
        """Whether the last eye pass shows each of `objects` (reflector object indices; nonzero:
        some pixel does); the events (the read waits for them)."""
        n_obj = max(len(self.geometry.scene.objects), 1)
        if self._seen is None:
            self._seen = cl.Buffer(self.device.ctx, MF.READ_WRITE, 4 * n_obj)
        q = self.device.queue
        ev = [cl.enqueue_fill_buffer(q, self._seen, np.uint32(0), 0, 4 * n_obj)]
        k = self.device.kernel("composite.cl", "objects_seen", self.plan.options("composite"))
        ev.append(self.device.launch(k, self.width * self.height, eye=self.target.words, tris=self.geometry.tris,
                                     seen=self._seen, n_pixels=np.uint32(self.width * self.height),
                                     local_size=self.plan.work_group))
        seen = np.empty(n_obj, np.uint32)
        cl.enqueue_copy(q, seen, self._seen)
        return seen[np.asarray(objects, np.int64)], ev

    def _params(self, background=(0.0, 0.0, 0.0)):
        right, up, forward = self._basis
        tan_x, tan_y = self._tan
        return structs.make(structs.COMPOSITE_PARAMS, right=right * tan_x, up=up * tan_y, forward=forward,
                            background=background, width=self.width, height=self.height,
                            n_reflectors=self._n_reflectors)

    def lookups(self, layout, read=None) -> list:
        """Choose the cube-map texel of every mirror pixel of the last eye pass under this frame's
        `layout`; with `read` (a zeroed uint per atlas texel), also mark the texels chosen. The
        events (not waited for)."""
        g = self.geometry
        self._n_reflectors = len(layout.objects)
        self.layout = layout  # the frame's cube-map layout, as these lookups had it
        self._frame_tables = self._tables(layout)
        object_reflector, _, cube = self._frame_tables
        ev = self.device.launch(self._lookups, (self.width, self.height), p=self._params(), eye=self.target.words,
                                pos=g.pos, nrm=g.nrm, tris=g.tris, object_reflector=object_reflector, cube=cube,
                                lookup=self.lookup, lookup_dir=self._lookup_dir(),
                                read=read if read is not None else self.device.placeholder(),
                                mark=np.uint32(read is not None), bilinear=self._bilinear,
                                local_size=self.plan.work_group)
        ev = [ev]
        if self._distance and read is not None:  # every texel the distance search can read
            ev.append(self.device.launch(self._mark_arcs, (self.width, self.height), p=self._params(),
                                         eye=self.target.words, pos=g.pos, nrm=g.nrm, tris=g.tris,
                                         object_reflector=object_reflector, cube=cube, center=self._centers,
                                         lookup=self.lookup, read=read, bilinear=self._bilinear,
                                         local_size=self.plan.work_group))
        return ev

    def _lookup_dir(self):
        return self.lookup_dir if self.lookup_dir is not None else self.device.placeholder()

    def read_lookup_dirs(self) -> np.ndarray:
        """With the bilinear filter: the last lookups' direction per pixel (H, W, 3), float32 (valid
        where read_lookups has a texel)."""
        out = np.empty((self.height, self.width, 4), np.float32)
        cl.enqueue_copy(self.device.queue, out, self.lookup_dir)
        return out[:, :, :3].copy()

    @property
    def cube_table(self):
        """The last lookups' per-slot (atlas offset, res) table on the device."""
        return self._frame_tables[2]

    def composite(self, atlas, background) -> list:
        """Shade every pixel of the last eye pass from the texels `lookups` chose; `atlas` holds
        the frame's finished cube maps. Returns the events (not waited for); its counters are read
        without blocking, for `composite_counts` once the image is read."""
        g = self.geometry
        q = self.device.queue
        object_reflector, tint, cube = self._frame_tables
        cl.enqueue_fill_buffer(q, self.counters, np.uint32(0), 0, 8)
        atlas_words = atlas.words if atlas.words is not None else self.device.placeholder()
        ev = []
        if self._distance and self._n_reflectors and atlas.words is not None:
            # the distance search rewrites each mirror pixel's texel (lookup) from the drawn maps
            ev.append(self.device.launch(
                self._search, (self.width, self.height), p=self._params(), eye=self.target.words, pos=g.pos, nrm=g.nrm,
                tris=g.tris, object_reflector=object_reflector, cube=cube, center=self._centers, atlas=atlas_words,
                lookup=self.lookup, lookup_dir=self._lookup_dir(), steps=np.uint32(self.config.lookup_steps),
                bilinear=self._bilinear, local_size=self.plan.work_group))
        # eight pixels of a row a work item
        ev.append(self.device.launch(self._composite, ((self.width + 7) // 8, self.height), p=self._params(background),
                                 eye=self.target.words, pos=g.pos, color=g.color, tris=g.tris,
                                 object_reflector=object_reflector, tint=tint, lookup=self.lookup,
                                 lookup_dir=self._lookup_dir(), cube=cube, bilinear=self._bilinear, atlas=atlas_words,
                                 image=self.image, counters=self.counters, local_size=self.plan.work_group))
        self._counted = np.empty(2, np.uint32)
        self._counted_read = cl.enqueue_copy(q, self._counted, self.counters, is_blocking=False)
        return ev

    def composite_counts(self) -> dict:
        """The last composite's counters: mirror pixels, and those of them reading an empty texel."""
        self._counted_read.wait()
        return {"reflective_pixels": int(self._counted[0]), "empty_lookups": int(self._counted[1])}

    def read_lookups(self) -> np.ndarray:
        """The last lookups' atlas texel per pixel (H, W), 0xFFFFFFFF where none."""
        out = np.empty((self.height, self.width), np.uint32)
        cl.enqueue_copy(self.device.queue, out, self.lookup)
        return out

    def read_image(self) -> np.ndarray:
        out = np.empty((self.height, self.width, 3), np.float32)
        cl.enqueue_copy(self.device.queue, out, self.image)
        return out

    def read_words(self) -> np.ndarray:
        return self.target.read(0, self.width * self.height).reshape(self.height, self.width)
