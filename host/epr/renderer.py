"""The frame pipeline: animate -> transform + shade -> eye pass -> lookups (read mask) -> cube maps -> composite.

`Renderer` owns the device buffers of one scene and one configuration and reuses them frame
after frame; `render(frame)` returns a `Frame` with the linear image, the cube maps and stats.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import structs
from .config import RenderConfig
from .device import Device, default_device, event_ms, open_device
from .errors import InputError
from .eye import EyeStage
from .geometry import SceneGeometry
from .readmask import ReadMask
from .techniques import TECHNIQUES, CubeLayout, FrameState
from .texels import TexelTarget
from .views import camera_basis

EMPTY_CUBE = np.zeros((6, 0, 0), np.uint64)


@dataclass
class Frame:
    index: int
    image: np.ndarray                 # (H, W, 3) float32 linear RGB
    cubemaps: list                    # per reflector (scene order): (6, res, res) uint64, res 0 if none
    cube_centers: np.ndarray          # (K, 3) float64 world positions of the cube-map centers
    stats: dict = field(default_factory=dict)
    eye_words: np.ndarray | None = None  # (H, W) uint64 depth (along the view axis) | triangle id of the eye pass


def _next_pow2(x: float) -> int:
    return 1 << max(0, int(np.ceil(np.log2(max(x, 1.0)))))


class Renderer:
    """Renders frames of `scene` with one technique; see RenderConfig for the knobs."""

    def __init__(self, scene, technique: str = "mvr", cube_res: int = 256, ctx=None, *, device=None,
                 size: tuple[int, int] | None = None, config: RenderConfig | None = None, **knobs):
        """`knobs` are RenderConfig fields (adaptive, min_cube_res, max_cube_res, density_scale,
        atomics, texel_clamp, memory_budget, work_group, ...); or pass a whole `config`."""
        if config is not None:
            if knobs:
                raise InputError("Renderer", "give either config= or knobs, not both")
            self.config = config.validated()
        else:
            unknown = sorted(set(knobs) - set(RenderConfig.__dataclass_fields__))
            if unknown:
                raise InputError("Renderer", f"unknown option(s) {', '.join(unknown)}; known: "
                                 f"{', '.join(RenderConfig.__dataclass_fields__)}")
            self.config = RenderConfig(technique=technique, cube_res=cube_res, **knobs).validated()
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
        if self.config.work_group is None:  # resolved per device, so stats and benches say what ran
            self.config = self.config.with_(work_group=dev.default_work_group)
        if self.config.splat_lanes is None:
            self.config = self.config.with_(splat_lanes=dev.default_splat_lanes)
        if self.config.raster_lanes is None:
            self.config = self.config.with_(raster_lanes=dev.default_raster_lanes)
        if self.config.direct_centers is None:
            self.config = self.config.with_(direct_centers=dev.default_direct_centers)
        _check_layouts_once(dev, self.config)
        self.geometry = SceneGeometry(dev, scene, self.config.build_options(dev.caps.int64_atomics),
                                      local_size=self.config.work_group,
                                      lod=self.config.lod and self.config.technique in ("vir", "epr"),
                                      view_cull=self.config.view_cull)
        self.technique = TECHNIQUES[self.config.technique](dev, self.config, self.geometry)
        self.atlas = TexelTarget(dev, self.config, "the cube maps",
                                 "--max-cube-res" if self.config.adaptive else "--cube-res")
        self.eye = EyeStage(dev, self.config, self.geometry, self.width, self.height)
        self.read_mask = ReadMask(dev, self.config)
        self.near = self.config.near * self.geometry.scene_radius
        tan_y = np.tan(np.radians(cam.fov) / 2.0)
        tan_x = tan_y * self.width / self.height
        # the smallest angle a pixel subtends is at the image corners
        corner = np.sqrt(1.0 + tan_x ** 2 + tan_y ** 2)
        self.eye_pixel_angle = (2.0 * tan_y / self.height) / corner ** 2
        self.focal_px = (self.height / 2.0) / tan_y

    # ---- per-frame layout ----
    def cube_resolutions(self, centers_rel, radii, basis) -> np.ndarray:
        """Per reflector: the fixed resolution, or (adaptive) one from its size in the eye's view."""
        k = len(radii)
        cfg = self.config
        if not cfg.adaptive:
            return np.full(k, cfg.cube_res, np.int64)
        right, up, forward = basis
        tan_y = np.tan(np.radians(self.scene.camera.fov) / 2.0)
        tan_x = tan_y * self.width / self.height
        # inward normals of the four side planes of the view frustum (through the eye)
        planes = [np.cross(up, forward + right * tan_x), np.cross(forward - right * tan_x, up),
                  np.cross(forward + up * tan_y, right), np.cross(right, forward - up * tan_y)]
        planes = [p / np.linalg.norm(p) for p in planes]
        out = np.zeros(k, np.int64)
        for i in range(k):
            c, r = centers_rel[i], radii[i]
            d = np.linalg.norm(c)
            if d <= r:  # the eye is inside the bounding sphere: the reflector fills the view
                out[i] = cfg.max_cube_res
                continue
            if np.dot(c, forward) < -r or any(np.dot(c, p) < -r for p in planes):
                continue  # outside the view: no cube map this frame
            # a face spans about 0.8 of the reflector's on-screen radius at its center
            r_px = self.focal_px * r / np.sqrt(d * d - r * r)
            out[i] = min(max(_next_pow2(r_px), cfg.min_cube_res), cfg.max_cube_res)
        return out

    def render(self, frame: int = 0, read_cubemaps: bool = True) -> Frame:
        scene = self.scene
        if not isinstance(frame, (int, np.integer)) or isinstance(frame, bool) or frame < 0:
            raise InputError("frame", f"expected a non-negative integer frame index, got {frame!r}")
        t0 = time.perf_counter()
        eye_pos, target = scene.eye(frame)
        eye_pos = np.asarray(eye_pos, np.float64)
        basis = camera_basis(eye_pos, target)
        g = self.geometry
        shade_ms = g.transform(frame, eye_pos)
        refl = list(scene.reflectors)
        # this frame's model matrices and scales, as transform made them
        centers = g.models[refl, :3, 3] if refl else np.zeros((0, 3))
        radii = np.array([scene.objects[i].mesh.bounding_radius * g.scales[i] for i in refl])
        # the eye pass needs no cube map: run it first, so reflectors the eye does not see
        # (off screen or hidden behind others) get no cube map in adaptive mode
        eye_ms = self.eye.eye_pass(scene.camera, basis, self.near)
        res = self.cube_resolutions(centers - eye_pos, radii, basis)
        visibility_ms = 0.0
        if self.config.adaptive and self.config.occlusion_cull and refl:
            seen, visibility_ms = self.eye.seen_objects(refl)
            res = np.where(seen > 0, res, 0)
        layout = CubeLayout.build(refl, centers, eye_pos, radii, res)
        self.atlas.ensure(layout.n_texels)
        clear_ms = event_ms(self.atlas.clear())
        # the texels the eye reads are known before any cube map is drawn; EPR draws only those
        # (a frame whose cube maps are read back gets them whole)
        use_mask = self.config.read_mask and self.config.technique == "epr" and not read_cubemaps \
            and layout.n_texels > 0
        read, mask_ms = self.read_mask.begin(layout.n_texels) if use_mask else (None, 0.0)
        lookup_ms = self.eye.lookups(layout, read)
        if use_mask:
            mask_ms += self.read_mask.build(layout, self.eye.cube_table)
        state = FrameState(geometry=g, layout=layout, origin=eye_pos, eye_rel=np.zeros(3),
                           eye_pixel_angle=self.eye_pixel_angle, near=self.near, read_sat=read)
        tstats = self.technique.render(state, self.atlas)
        resolve_ms = event_ms(self.atlas.finish())
        estats = self.eye.composite(self.atlas, scene.background)
        image = self.eye.read_image()
        cubes = []
        if read_cubemaps:
            for k in range(len(refl)):
                r = int(layout.res[k])
                cubes.append(self.atlas.read(int(layout.offsets[k]), 6 * r * r).reshape(6, r, r) if r else EMPTY_CUBE)
        stage_ms = {"shade_ms": shade_ms, "clear_ms": clear_ms + resolve_ms}
        if use_mask:
            stage_ms["read_mask_ms"] = mask_ms
        stage_ms.update({k: v for k, v in tstats.items() if k.endswith("_ms")})
        stage_ms.update({"eye_ms": eye_ms + visibility_ms, "lookup_ms": lookup_ms,
                         "composite_ms": estats["composite_ms"]})
        cube_ms = stage_ms["clear_ms"] + mask_ms + sum(v for k, v in tstats.items() if k.endswith("_ms"))
        stats = {
            "frame": int(frame), "technique": self.config.technique, "device": self.device.caps.name,
            "triangles": g.n_triangles, "reflectors": len(refl),
            "cube_res": [int(r) for r in layout.res], "texels": layout.n_texels,
            **{k: v for k, v in tstats.items() if not k.endswith("_ms")},
            **stage_ms, "cubemap_ms": cube_ms, "total_ms": sum(stage_ms.values()),
            "reflective_pixels": estats["reflective_pixels"], "empty_lookups": estats["empty_lookups"],
            "wall_ms": (time.perf_counter() - t0) * 1e3,
        }
        return Frame(index=int(frame), image=image, cubemaps=cubes, cube_centers=centers, stats=stats,
                     eye_words=self.eye.read_words() if read_cubemaps else None)


_checked: set = set()


def _check_layouts_once(dev, config):
    key = (id(dev), config.build_options(dev.caps.int64_atomics))
    if key not in _checked:
        structs.check_layouts(dev, key[1])
        _checked.add(key)
