"""The frame pipeline: animate -> transform + shade -> eye pass -> lookups (read mask) -> cube maps -> composite.

`Renderer` owns the device buffers of one scene and one configuration and reuses them frame
after frame; `render(frame)` returns a `Frame` with the linear image, the cube maps and stats.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import autotune, progress
from .config import RenderConfig
from .device import Device, check_struct_layouts, default_device, event_ms, open_device
from .errors import InputError
from .eye import EyeStage
from .geometry import SceneGeometry
from .handover import CubeSlot, DeviceCubemaps
from .inputs import animation_input, eye_angles
from .inputs import resolve as resolve_input
from .plan import KernelPlan
from .readmask import ReadMask
from .scene import Scene
from .techniques import TECHNIQUES, CubeLayout, FrameState
from .texels import TexelTarget

EMPTY_CUBE = np.zeros((6, 0, 0), np.uint64)
EYE_SIZES_KEPT = 3  # eye buffers kept for camera sizes other than the renderer's own


@dataclass
class Frame:
    index: int
    image: np.ndarray                 # (H, W, 3) float32 linear RGB
    cubemaps: list                    # per reflector (scene order): (6, res, res) uint64, res 0 if none
    cube_centers: np.ndarray          # (K, 3) float64 world positions of the cube-map centers
    stats: dict = field(default_factory=dict)
    eye_words: np.ndarray | None = None  # (H, W) uint64 depth (along the view axis) | triangle id of the eye pass
    device_cubemaps: object = None    # DeviceCubemaps: the atlas on the device (no copy) and each map's slot


class Renderer:
    """Renders frames of `scene` with one technique; see RenderConfig for the intent and epr.tuning
    for the knobs."""

    def __init__(self, scene, technique: str | None = None, cube_res: int | None = None, ctx=None, *,
                 device=None, size: tuple[int, int] | None = None, config: RenderConfig | None = None,
                 **knobs):
        """`technique` ("mvr", "vir" or "epr"; default "mvr"), `cube_res` (default 256) and
        `knobs` are RenderConfig fields (adaptive, min_cube_res, max_cube_res, density_scale,
        memory_budget, ...) or tuning knobs (epr.tuning.KNOBS: early_z, work_group, ...);
        `config` a whole RenderConfig. Given both, the arguments you pass win over what `config`
        leaves at its defaults; an argument that contradicts what `config` sets is an InputError.
        `self.config` stays what the user asked for; `self.plan` (epr.plan.KernelPlan) is what
        runs on the device."""
        given = dict(knobs)
        if technique is not None:
            given["technique"] = technique
        if cube_res is not None:
            given["cube_res"] = cube_res
        if config is not None and not isinstance(config, RenderConfig):
            raise InputError("config", f"expected an epr.RenderConfig, got {type(config).__name__}")
        self.config = (config if config is not None else RenderConfig()).merged("Renderer", **given)
        if not hasattr(scene, "objects") or not hasattr(scene, "camera"):
            raise InputError("scene", f"expected a Scene from epr.load_scene, got {type(scene).__name__}")
        if isinstance(device, Device):
            self.device = device
        elif ctx is not None:
            self.device = open_device(ctx=ctx)
        else:
            self.device = default_device(device)
        self.scene = scene
        cam = scene.camera
        wh = size if size is not None else cam.resolution
        if isinstance(wh, (str, bytes)) or not hasattr(wh, "__len__") or len(wh) != 2:
            raise InputError("size", f"expected positive integers (width, height), got {size!r}")
        width, height = wh
        if isinstance(width, bool) or isinstance(height, bool):
            raise InputError("size", f"expected positive integers (width, height), got {size!r}")
        if not (isinstance(width, (int, np.integer)) and isinstance(height, (int, np.integer)) and width >= 1 and height >= 1):
            raise InputError("size", f"expected positive integers (width, height), got {size!r}")
        self.width, self.height = int(width), int(height)
        dev = self.device
        self.plan = plan = KernelPlan.resolve(self.config, dev, measure=measured_tuning)
        use_lod = self.config.lod and self.config.technique in ("vir", "epr")
        if use_lod:
            _build_levels(scene, dev)
        with progress.phase("building kernels", unit="program", kind="kernels"):
            _check_layouts_once(dev, plan)
            self.geometry = SceneGeometry(dev, scene, plan.options("shade"), local_size=plan.work_group, lod=use_lod,
                                          view_cull=plan.view_cull,
                                          group_backface=plan.group_backface and self.config.cull_backfaces)
            self.technique = TECHNIQUES[self.config.technique](dev, plan, self.geometry)
            self.atlas = TexelTarget(dev, plan, "the cube maps",
                                     "--max-cube-res" if self.config.adaptive else "--cube-res")
            self.eye = EyeStage(dev, plan, self.geometry, self.width, self.height)
            self.read_mask = ReadMask(dev, plan)
        self.near = self.config.near * self.geometry.scene_radius
        tan_y = np.tan(np.radians(cam.fov) / 2.0)
        tan_x = tan_y * self.width / self.height
        # the smallest angle a pixel subtends is at the image corners
        corner = np.sqrt(1.0 + tan_x ** 2 + tan_y ** 2)
        self.eye_pixel_angle = (2.0 * tan_y / self.height) / corner ** 2
        self.focal_px = (self.height / 2.0) / tan_y

    # ---- per-frame layout ----
    def cube_resolutions(self, centers_rel, radii, basis, fov=None, size=None) -> np.ndarray:
        """Per reflector: the fixed resolution, or (adaptive) one from its size in the eye's view
        (`fov` degrees and `size` (W, H): the frame's camera; None: the renderer's)."""
        k = len(radii)
        cfg = self.config
        if not cfg.adaptive:
            return np.full(k, cfg.cube_res, np.int64)
        fov = self.scene.camera.fov if fov is None else fov
        width, height = (self.width, self.height) if size is None else size
        focal_px = eye_angles(fov, width, height)[1]
        right, up, forward = basis
        tan_y = np.tan(np.radians(fov) / 2.0)
        tan_x = tan_y * width / height
        # inward normals of the four side planes of the view frustum (through the eye)
        planes = [np.cross(up, forward + right * tan_x), np.cross(forward - right * tan_x, up),
                  np.cross(forward + up * tan_y, right), np.cross(right, forward - up * tan_y)]
        planes = np.array([forward] + [p / np.linalg.norm(p) for p in planes])
        out = np.zeros(k, np.int64)
        if k == 0:
            return out
        c, r = np.asarray(centers_rel, np.float64).reshape(k, 3), np.asarray(radii, np.float64)
        d = np.sqrt(np.einsum("ij,ij->i", c, c))
        inside = d <= r  # the eye is inside the bounding sphere: the reflector fills the view
        # outside the view (behind the eye or beyond a side plane): no cube map this frame
        seen = ~inside & ~(np.einsum("ij,pj->ip", c, planes) < -r[:, None]).any(axis=1)
        # a face spans about 0.8 of the reflector's on-screen radius at its center
        r_px = focal_px * r[seen] / np.sqrt(d[seen] ** 2 - r[seen] ** 2)
        pow2 = np.left_shift(1, np.ceil(np.log2(np.maximum(r_px, 1.0))).astype(np.int64))
        out[seen] = np.clip(pow2, cfg.min_cube_res, cfg.max_cube_res)
        out[inside] = cfg.max_cube_res
        return out

    def render(self, frame: int | None = None, *, camera=None, poses=None, vertices=None,
               read_cubemaps: bool | None = None, whole_cubemaps: bool | None = None) -> Frame:
        """Render one frame; every input goes through one path (inputs.py).

        frame: the scene's animation frame (None: 0); it gives whatever the call does not.
        camera: an `epr.Camera` (eye/target/up or a view matrix, fov, size) for this frame.
        poses: an `epr.Poses`, an (N, 4, 4) array of world matrices (one per object, of the
        vertices as given), or {object name or index: 4x4} for some objects.
        vertices: {object name or index: (V, 3) new positions} for deforming objects (the same
        topology; the frame its pose maps).
        read_cubemaps: read every cube map back into `Frame.cubemaps` (and the eye buffer into
        `Frame.eye_words`); None: only when the call gives none of camera, poses, vertices (the
        scene's own animation, as before), so a caller driving its own frames reads back only on
        request. The cube maps are always handed over on the device (`Frame.device_cubemaps`).
        whole_cubemaps: draw every texel of every cube map (None: when reading them back);
        False lets EPR's read mask draw only the texels this frame's image reads.
        """
        if frame is None:
            frame = 0
        if not isinstance(frame, (int, np.integer)) or isinstance(frame, bool) or frame < 0:
            raise InputError("frame", f"expected a non-negative integer frame index, got {frame!r}")
        caller = camera is not None or poses is not None or vertices is not None
        if read_cubemaps is None:
            read_cubemaps = not caller
        if whole_cubemaps is None:
            whole_cubemaps = bool(read_cubemaps)
        for name, v in (("read_cubemaps", read_cubemaps), ("whole_cubemaps", whole_cubemaps)):
            if not isinstance(v, (bool, np.bool_)):
                raise InputError(name, f"expected True or False, got {v!r}")
        t0 = time.perf_counter()
        # the animation gives what the call does not (nothing to make when it gives a whole frame)
        need_base = camera is None or poses is None or isinstance(poses, dict)
        base = self._animation_input(frame) if need_base else None
        inp = resolve_input(self.scene, base, camera, poses, vertices, self.scene.camera.fov, (self.width, self.height))
        return self._render(int(frame), inp, bool(read_cubemaps), bool(whole_cubemaps), t0, not caller)

    def _animation_input(self, frame):
        """The scene's animation at `frame`: made ahead during the previous frame when that one
        was frame - 1 and nothing the animation reads has changed since (see _make_next_input)."""
        ahead = self.__dict__.pop("_next_input", None)
        if ahead is not None and ahead[0] == frame and ahead[1] is not None \
                and ahead[1] == self.scene.animation_key():
            return ahead[2]
        return self.scene.frame_input(frame) if hasattr(self.scene, "frame_input") else animation_input(self.scene, frame)

    def _make_next_input(self, frame):
        """A sequence asks for frame + 1 next: make its animation input while the device runs this
        frame (HostWork), kept with the key of what it was made from."""
        if type(self.scene) is Scene and frame + 1 < np.iinfo(np.int32).max:  # (a subclass may animate otherwise)
            self._next_input = (frame + 1, self.scene.animation_key(), self.scene.frame_input(frame + 1))

    def _eye_stage(self, size) -> EyeStage:
        """The eye stage of a frame size: the renderer's own, or one made for a camera's size and
        kept for the next frames of that size (the last few sizes only: a window being resized
        does not pile up eye buffers)."""
        stages = self.__dict__.setdefault("_eye_stages", {})
        own = (self.width, self.height)
        stages.setdefault(own, self.eye)  # the first frame's: render has not replaced self.eye yet
        if size not in stages:
            others = [k for k in stages if k != own]
            if len(others) >= EYE_SIZES_KEPT:
                del stages[others[0]]  # the oldest other size
            stages[size] = EyeStage(self.device, self.plan, self.geometry, size[0], size[1])
        return stages[size]

    def _render(self, frame: int, inp, read_cubemaps: bool, whole_cubemaps: bool, t0: float,
                animated: bool = False) -> Frame:
        if getattr(self.technique, "makes_image", False):  # raytrace (raytrace.py): the image itself, no cube maps
            return self.technique.frame(self, frame, inp, t0)
        scene = self.scene
        self._generation = getattr(self, "_generation", 0) + 1  # earlier frames' handed-over buffers go stale
        eye_pos = np.asarray(inp.camera.eye, np.float64)
        basis = inp.camera.basis()
        fov, size = inp.fov, inp.size
        self.eye = eye = self._eye_stage(size)
        eye_pixel_angle = eye_angles(fov, size[0], size[1])[0]
        g = self.geometry
        if inp.vertices or g._deformed:
            g.deform(inp.vertices)
        # each stage's events, their times read once the image is: the host enqueues ahead and waits
        # only where it reads a result (which reflectors the eye sees; the point counts; the image)
        timed = {"shade_ms": g.transform(frame, eye_pos, inp.models)}
        refl = list(scene.reflectors)
        # this frame's model matrices and scales, as transform made them
        centers = g.models[refl, :3, 3] if refl else np.zeros((0, 3))
        radii = np.array([g.lod.local_radius[i] * g.scales[i] for i in refl])
        # the eye pass needs no cube map: run it first, so reflectors the eye does not see
        # (off screen or hidden behind others) get no cube map in adaptive mode
        timed["eye_ms"] = eye.eye_pass(_Fov(fov), basis, self.near)
        # an OpenCL implementation may hold enqueued commands until a flush or a wait (PoCL starts
        # them on an idle device only then): flush where host work follows
        self.device.queue.flush()
        res = self.cube_resolutions(centers - eye_pos, radii, basis, fov, size)
        if self.config.adaptive and self.plan.occlusion_cull and refl:
            seen, seen_events = eye.seen_objects(refl)
            timed["eye_ms"] += seen_events
            res = np.where(seen > 0, res, 0)
        layout = CubeLayout.build(refl, centers, eye_pos, radii, res)
        self.atlas.ensure(layout.n_texels)
        timed["clear_ms"] = self.atlas.clear()
        # the texels the eye reads are known before any cube map is drawn; EPR draws only those
        # (a frame whose cube maps are wanted whole gets them whole)
        use_mask = self.plan.read_mask and self.config.technique == "epr" and not whole_cubemaps \
            and layout.n_texels > 0
        read, timed["read_mask_ms"] = self.read_mask.begin(layout.n_texels) if use_mask else (None, [])
        timed["lookup_ms"] = eye.lookups(layout, read)
        if use_mask:
            timed["read_mask_ms"] += self.read_mask.build(layout, eye.cube_table)
        self.device.queue.flush()  # the lookups run while the technique prepares its work
        state = FrameState(geometry=g, layout=layout, origin=eye_pos, eye_rel=np.zeros(3),
                           eye_pixel_angle=eye_pixel_angle, near=self.near, read_sat=read)
        if animated:  # the scene's own animation drives this frame: the next one is likely frame + 1
            state.host_work.add(lambda: self._make_next_input(frame))
        tstats = self.technique.render(state, self.atlas)
        timed["clear_ms"] += self.atlas.finish()
        timed["composite_ms"] = eye.composite(self.atlas, scene.background)
        state.host_work.run(self.device.queue)  # what no technique's wait ran yet
        image = eye.read_image()
        estats = eye.composite_counts()
        ms = {k: event_ms(v) for k, v in timed.items()}
        slots = [CubeSlot(k, int(i), scene.objects[i].name, int(layout.offsets[k]), int(layout.res[k]),
                          tuple(float(x) for x in centers[k])) for k, i in enumerate(refl)]
        handed = DeviceCubemaps(self, self._generation, self.atlas.words, layout.n_texels, slots)
        cubes = []
        if read_cubemaps:
            for k in range(len(refl)):
                r = int(layout.res[k])
                cubes.append(self.atlas.read(int(layout.offsets[k]), 6 * r * r).reshape(6, r, r) if r else EMPTY_CUBE)
        stage_ms = {"shade_ms": ms["shade_ms"], "clear_ms": ms["clear_ms"]}
        if use_mask:
            stage_ms["read_mask_ms"] = ms["read_mask_ms"]
        stage_ms.update({k: v for k, v in tstats.items() if k.endswith("_ms")})
        stage_ms.update({"eye_ms": ms["eye_ms"], "lookup_ms": ms["lookup_ms"], "composite_ms": ms["composite_ms"]})
        cube_ms = stage_ms["clear_ms"] + ms["read_mask_ms"] + sum(v for k, v in tstats.items() if k.endswith("_ms"))
        stats = {
            "frame": int(frame), "technique": self.config.technique, "device": self.device.caps.name,
            "triangles": g.n_triangles, "reflectors": len(refl),
            "cube_res": [int(r) for r in layout.res], "texels": layout.n_texels,
            **{k: v for k, v in tstats.items() if not k.endswith("_ms")},
            **stage_ms, "cubemap_ms": cube_ms, "total_ms": sum(stage_ms.values()),
            "reflective_pixels": estats["reflective_pixels"], "empty_lookups": estats["empty_lookups"],
            "wall_ms": (time.perf_counter() - t0) * 1e3, "plan": self.plan.describe(),
        }
        return Frame(index=int(frame), image=image, cubemaps=cubes, cube_centers=centers, stats=stats,
                     eye_words=eye.read_words() if read_cubemaps else None, device_cubemaps=handed)


@dataclass(frozen=True)
class _Fov:
    """What the eye pass reads of a camera: its vertical field of view, degrees."""

    fov: float


def _build_levels(scene, dev):
    """Every mesh's levels of detail (made once per mesh and kept on it, see lod.py), here with
    progress rather than silently inside SceneGeometry."""
    from .lod import mesh_levels
    meshes = list({id(o.mesh): o.mesh for o in scene.objects if not hasattr(o.mesh, "_lod_levels")}.values())
    if not meshes:
        return
    with progress.phase("levels of detail", total=len(meshes), unit="mesh", kind="lod") as ph:
        for mesh in meshes:
            mesh_levels(mesh, dev)
            ph.advance()


_checked: set = set()


def _check_layouts_once(dev, plan):
    key = (id(dev), plan.options("shade"))
    if key not in _checked:
        check_struct_layouts(dev, key[1])
        _checked.add(key)


def measured_tuning(device, technique=None):
    """The device's measured tuning for `technique` (`epr.autotune.measured`; None: every
    technique's), timed on renderers of the built-in scene."""
    return autotune.measured(device, TuningFrames(device), technique)


class TuningFrames:
    """Device ms of a frame of the measurement's built-in scene (autotune.SCENE) on one device, a
    Renderer per (technique, knobs). A work group other than the default is launched only by the
    kernels that dominate the frame (the plan's cube-map kernels and autotune.WG_ALSO); the others
    keep the default's size, so a candidate size compiles those few kernels alone (on PoCL a kernel
    is compiled again for each local size). `work_group_timed_on`: technique -> those kernels."""

    def __init__(self, device):
        self.device = device
        self.renderers = {}
        self.scene = None
        self.work_group_timed_on = {}

    def __call__(self, technique: str, knobs: dict) -> float:
        from .plan import device_problems
        from .scene import load_scene
        from .tuning import KNOBS
        if self.scene is None:
            self.scene = load_scene("breakfast", **autotune.SCENE)
        caps = self.device.caps

        def launched(wg):  # the size a plan launches for work_group=wg (a device problem replaces some)
            return device_problems({"work_group": wg}, caps).get("work_group", (wg,))[0]
        base, size = launched(KNOBS["work_group"].default_on(caps)), launched(knobs["work_group"])
        key = (technique, tuple(sorted(knobs.items())))
        r = self.renderers.get(key)
        try:
            if r is None:
                # (any launch while the Renderer is made keeps the default size: it is not timed)
                self.device.local_size_of = (lambda name, ls: base if ls == size else ls) if size != base else None
                # every measured knob set: this Renderer's plan does not ask for a measurement itself
                r = self.renderers[key] = Renderer(self.scene, technique, cube_res=autotune.CUBE_RES[technique],
                                                   device=self.device, lod=False, **knobs)
            if size != base:
                dominant = {*r.plan.cube_map_kernels(), *autotune.WG_ALSO} - {"scan"}
                self.work_group_timed_on[technique] = sorted(dominant)
                self.device.local_size_of = lambda name, ls: ls if name in dominant or ls != size else base
            return r.render(0, read_cubemaps=False, whole_cubemaps=True).stats["total_ms"]
        finally:
            self.device.local_size_of = None
