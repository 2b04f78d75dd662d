"""The eye's stages: the eye pass (depth | triangle id) and the composite (deferred shading).

The eye pass rasterizes every triangle with the same rasterizer as MVR, keeping the nearest
triangle id per pixel. The composite re-intersects each pixel's ray with its triangle for exact
barycentrics, then shades diffuse pixels from the vertex colors and mirror pixels from their
reflector's cube map along the reflection of the view ray about the interpolated normal.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from . import structs
from .device import Uploads, event_ms
from .texels import TexelTarget
from .views import eye_rows

MF = cl.mem_flags
NO_OBJECT = 0xFFFFFFFF


class EyeStage:
    def __init__(self, device, config, geometry, width: int, height: int):
        self.device = device
        self.config = config
        self.geometry = geometry
        self.width, self.height = int(width), int(height)
        self.target = TexelTarget(device, config, "the eye buffer", "--size")
        self.target.ensure(self.width * self.height)
        ctx = device.ctx
        self._upload = Uploads(device)
        self.image = cl.Buffer(ctx, MF.WRITE_ONLY, 16 * self.width * self.height)
        self.counters = cl.Buffer(ctx, MF.READ_WRITE, 8)
        self._seen = None
        self._raster = [device.kernel("raster.cl", "raster_id", self.target.options(p)) for p in self.target.passes]
        self._composite = device.kernel("composite.cl", "composite", self.target.options(1))

    def _tables(self, layout):
        """Per object its reflector slot (-1: none); per slot its tint and cube map (offset, res)."""
        n = len(layout.objects)
        obj_ref = np.full(max(len(self.geometry.scene.objects), 1), -1, np.int32)
        obj_ref[layout.objects] = np.arange(n, dtype=np.int32)
        tint = np.zeros((max(n, 1), 4), np.float32)
        cube = np.zeros((max(n, 1), 2), np.uint32)
        if n:
            tint[:n, :3] = self.geometry.albedo_host[layout.objects, :3]
            cube[:n, 0] = layout.offsets
            cube[:n, 1] = layout.res
        return self._upload("object_reflector", obj_ref), self._upload("tint", tint), self._upload("cube", cube)

    def eye_pass(self, camera, basis, near) -> float:
        """Rasterize the eye's view (distance | triangle id); returns device ms. It needs no
        cube map, so it runs first and tells which reflectors the eye sees."""
        g = self.geometry
        right, up, forward = basis
        rx, ry, rw, self._tan = eye_rows(right, up, forward, camera.fov, self.width, self.height)
        self._basis = basis
        t = self.target
        ev = t.clear()
        v = structs.make(structs.VIEW_PARAMS, row_x=rx, row_y=ry, row_w=rw, origin=(0, 0, 0),
                         width=self.width, height=self.height, near=near, skip_object=NO_OBJECT,
                         n_triangles=g.n_triangles, out_offset=0, n_texels=t.n_texels)
        ls = self.config.work_group
        if g.n_triangles:
            for kern in self._raster:
                ev.append(self.device.launch(kern, self.config.raster_items(g.n_triangles), v, g.pos, g.tris,
                                             t.draw_buffer, local_size=ls))
        ev += t.finish()
        return event_ms(ev)

    def seen_objects(self, objects) -> tuple[np.ndarray, float]:
        """Whether the last eye pass shows each of `objects` (reflector object indices; nonzero:
        some pixel does); ms."""
        n_obj = max(len(self.geometry.scene.objects), 1)
        if self._seen is None:
            self._seen = cl.Buffer(self.device.ctx, MF.READ_WRITE, 4 * n_obj)
        q = self.device.queue
        ev = [cl.enqueue_fill_buffer(q, self._seen, np.uint32(0), 0, 4 * n_obj)]
        k = self.device.kernel("composite.cl", "objects_seen", self.target.options(1))
        ev.append(self.device.launch(k, self.width * self.height, self.target.words, self.geometry.tris,
                                     self._seen, np.uint32(self.width * self.height),
                                     local_size=self.config.work_group))
        seen = np.empty(n_obj, np.uint32)
        cl.enqueue_copy(q, seen, self._seen)
        return seen[np.asarray(objects, np.int64)], event_ms(ev)

    def composite(self, layout, atlas, background) -> dict:
        """Shade every pixel of the last eye pass; `atlas` holds the frame's finished cube maps."""
        g = self.geometry
        q = self.device.queue
        right, up, forward = self._basis
        tan_x, tan_y = self._tan
        t = self.target
        object_reflector, tint, cube = self._tables(layout)
        cl.enqueue_fill_buffer(q, self.counters, np.uint32(0), 0, 8)
        p = structs.make(structs.COMPOSITE_PARAMS, right=right * tan_x, up=up * tan_y, forward=forward,
                         background=background, width=self.width, height=self.height,
                         n_reflectors=len(layout.objects))
        atlas_words = atlas.words if atlas.words is not None else self._dummy()
        cev = self.device.launch(self._composite, (self.width, self.height), p, t.words, g.pos, g.nrm, g.color,
                                 g.tris, object_reflector, tint, cube, atlas_words, self.image,
                                 self.counters, local_size=self.config.work_group)
        counters = np.empty(2, np.uint32)
        cl.enqueue_copy(q, counters, self.counters)
        return {"composite_ms": event_ms([cev]), "reflective_pixels": int(counters[0]),
                "empty_lookups": int(counters[1])}

    def _dummy(self):
        if not hasattr(self, "_dummy_buf"):
            self._dummy_buf = cl.Buffer(self.device.ctx, MF.READ_ONLY, 8)
        return self._dummy_buf

    def read_image(self) -> np.ndarray:
        out = np.empty((self.height, self.width, 4), np.float32)
        cl.enqueue_copy(self.device.queue, out, self.image)
        return out[:, :, :3].copy()

    def read_words(self) -> np.ndarray:
        return self.target.read(0, self.width * self.height).reshape(self.height, self.width)
