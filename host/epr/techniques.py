"""The three ways to fill a frame's cube maps, side by side behind one interface.

A technique gets the frame's state (transformed geometry, the cube-map layout, the eye) and a
cleared texel target holding every cube map of the frame; it draws into it and returns its
stats (device milliseconds per stage, points made, ...). MVR lives here; the point techniques
VIR and EPR register from `points.py`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import structs
from .device import event_ms
from .views import cube_face_rows

NO_OBJECT = 0xFFFFFFFF


@dataclass
class CubeLayout:
    """Where each reflector's cube map lives this frame (slots in scene reflector order)."""

    objects: np.ndarray      # (K,) object index of each reflector
    centers: np.ndarray      # (K, 3) float64 world position of each cube map's center
    centers_rel: np.ndarray  # (K, 3) float64 center relative to the frame origin
    radii: np.ndarray        # (K,) float64 bounding-sphere radius about the center
    res: np.ndarray          # (K,) int texels a side; 0: no cube map this frame
    offsets: np.ndarray      # (K,) int first texel in the atlas
    n_texels: int

    @classmethod
    def build(cls, objects, centers, origin, radii, res):
        res = np.asarray(res, np.int64)
        sizes = 6 * res * res
        offsets = np.concatenate([[0], np.cumsum(sizes)])[:-1].astype(np.int64)
        centers = np.asarray(centers, np.float64).reshape(-1, 3)
        return cls(np.asarray(objects, np.int64), centers, centers - np.asarray(origin, np.float64),
                   np.asarray(radii, np.float64), res, offsets, int(sizes.sum()))

    @property
    def active(self) -> np.ndarray:
        return np.nonzero(self.res > 0)[0]


class HostWork:
    """A frame's host work that needs no device result (stats, the next frame's input): done at
    the frame's first wait for the device, so it runs while the device does rather than while the
    device sits idle. Each job runs once; `run` is called again at every later wait (a no-op then)."""

    def __init__(self):
        self._jobs = []

    def add(self, job) -> None:
        self._jobs.append(job)

    def run(self, queue) -> None:
        """Flush `queue` (an implementation may hold what was enqueued until then, PoCL does), then
        do the jobs while the device works through it."""
        queue.flush()
        jobs, self._jobs = self._jobs, []
        for job in jobs:
            job()


@dataclass
class FrameState:
    geometry: object          # SceneGeometry, transformed for this frame
    layout: CubeLayout
    origin: np.ndarray        # float64 world position all device coordinates are relative to (the eye)
    eye_rel: np.ndarray       # eye position relative to origin (zero: the eye is the origin)
    eye_pixel_angle: float    # smallest angle one eye pixel subtends (radians)
    near: float               # near plane distance of every view (scene units)
    read_sat: object = None   # EPR: the read mask's per-face summed-area tables (readmask.py), or None: draw all
    host_work: HostWork = field(default_factory=HostWork)  # run before a technique blocks on the device


class Technique:
    name = ""

    def __init__(self, device, plan, geometry):
        self.device = device
        self.plan = plan            # the kernel plan (epr.plan): the knobs' values on this device
        self.config = plan.config   # the user's intent
        self.geometry = geometry

    def render(self, state: FrameState, target) -> dict:
        raise NotImplementedError


class MVR(Technique):
    """Classic multiview rasterization: every triangle, once per face of every cube map."""

    name = "mvr"

    def render(self, state, target):
        g = self.geometry
        ms = raster_cube_maps(self, state, target, state.layout.active, g.tris, g.n_triangles)
        return {"raster_ms": ms, "points": 0, "views": 6 * len(state.layout.active)}


def raster_cube_maps(technique, state, target, slots, tris, n_triangles, items=None, passes=None,
                     all_vertices=False) -> float:
    """Rasterize triangles `tris` (n_triangles of them, the geometry's vertices; with all_vertices
    levels of detail among them) into all six faces of the cube maps of `slots`, each pass of the
    target's (or those of `passes`, in order); returns device ms. Each map's views take the
    vertices relative to its own center (SceneGeometry.positions_about), so geometry near a cube
    map is placed to float32 precision about it. MVR draws the whole scene this way; the point
    techniques draw the triangles too large for points (points.py) this way. `items`: per eight
    triangles, the view cull's bounding sphere (None: the geometry's, about each center); the
    group back-face cull reads the geometry's cones only where a sphere is finite, so `items` of
    another triangle list must have infinite radii."""
    g, dev, plan = technique.geometry, technique.device, technique.plan
    layout = state.layout
    kernels = [dev.kernel("raster.cl", "raster_color", plan.options("raster", p))
               for p in (target.passes if passes is None else passes)]
    events, ms = [], 0.0
    for k in slots:
        if not n_triangles:
            continue
        res = int(layout.res[k])
        pos, spheres, about_ms = g.positions_about(layout.centers[k], all_vertices)
        ms += about_ms
        for face in range(6):
            rx, ry, rw = cube_face_rows(face, res)
            v = structs.make(structs.VIEW_PARAMS, row_x=rx, row_y=ry, row_w=rw, origin=(0.0, 0.0, 0.0),
                             width=res, height=res, near=state.near, skip_object=int(layout.objects[k]),
                             n_triangles=n_triangles, out_offset=int(layout.offsets[k]) + face * res * res,
                             n_texels=target.n_texels)
            for kern in kernels:
                events.append(dev.launch(kern, plan.raster_items(n_triangles), v=v, pos=pos, color=g.color, tris=tris,
                                         out=target.draw_buffer, items=spheres if items is None else items,
                                         cones=g.cones, local_size=plan.work_group))
    return ms + event_ms(events)


TECHNIQUES = {"mvr": MVR}


def register(cls):
    TECHNIQUES[cls.name] = cls
    return cls
