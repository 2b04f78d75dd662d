"""The frozen render configuration: every knob in one place, and the -D options it implies."""

from __future__ import annotations

from dataclasses import dataclass, replace

from .errors import InputError

TECHNIQUES = ("mvr", "vir", "epr", "raytrace", "ideal")  # the last two: Embree references (raytrace.py)
ATOMICS = ("auto", "64", "fallback")
LOOKUPS = ("nearest", "distance")  # mirror lookups (composite.cl)
# direct_centers at which the count writes every (triangle, map) pair it can itself: more than the
# texel centers of all six faces of the largest cube map (4096 a side)
DIRECT_ALL = 6 * 4096 * 4096
# direct_centers of EPR's points path (the default off CPUs): the count writes the small pairs, the
# points the rest
DIRECT_SMALL = 64


@dataclass(frozen=True)
class RenderConfig:
    technique: str = "mvr"
    cube_res: int = 256            # fixed cube-map resolution (texels a side), or the start for adaptive
    adaptive: bool = False         # per-reflector resolution from its size in the eye's view
    min_cube_res: int = 16         # adaptive clamp, texels a side
    max_cube_res: int = 512        # adaptive clamp (the paper's maximum)
    occlusion_cull: bool = True    # adaptive: no cube map for a reflector the eye pass does not show
    density_scale: float = 1.0     # EPR: >1 samples finer than the eye needs, <1 coarser
    texel_clamp: bool = True       # EPR: no point spacing finer than the cube map's largest texel
    lod: bool = True               # point techniques: sample each object's coarsest level of detail the cube maps allow
    # LOD: largest geometric error, in smallest texels at the object's distance; 0.1 keeps every object of
    # the test corpus on >= 99.5% of its ray-cast texels at 64^2 (1 loses silhouette texels: bench/RESULTS.md)
    lod_tolerance: float = 0.1
    lod_per_map: bool = True       # LOD: a level per (object, cube map), not one per object for all its maps
    fused: bool = False            # point techniques: generate and splat in one kernel (no point cloud in memory)
    early_z: bool = True           # point splats read a texel before its atomic, skip if nearer is there
    reach_cull: bool = True        # EPR: a triangle's points skip the cube maps no texel center of which sees it
    direct_centers: int | None = None  # EPR: a (triangle, map) pair within a box of this many texel centers is
                                   # written by count_points itself, not by points (0: off; DIRECT_ALL: every pair it
                                   # can); None: per device (every pair on CPUs, 64 elsewhere)
    read_mask: bool = True         # EPR: draw only the cube-map texels the eye's reflections read (in frames whose
                                   # cube maps are not read back; the image is the same bits)
    inline_math: bool = True       # kernels use epr.h's inline arithmetic, not the driver's builtin calls
    vir_edge_test: bool = True     # VIR: write a point's texel only if the texel's center ray sees its triangle
    atomics: str = "auto"          # "64": one-pass atom_min; "fallback": two 32-bit passes
    cull_backfaces: bool = True    # scenes are consistently wound (outward, room inward)
    view_cull: bool = True         # rasterizer: groups of eight triangles whose bounding sphere lies outside a view's
                                   # frustum are skipped whole (the same image)
    near: float = 1e-6             # near plane of every view, as a fraction of the scene's radius
    work_group: int | None = None  # work-group size of every launch; None: per device (64 on CPUs), 0: the driver's
    splat_lanes: int | None = None  # point splats: 8, runs of eight points a work item in vector lanes; 1, one
                                    # point and a scalar loop over its maps; None: per device (8 on CPUs)
    raster_lanes: int | None = None  # rasterizer: triangles per work item, culled in vectors, 1 or 8; None: per device
    memory_budget: int | None = None  # bytes a frame's point cloud may use (None: from the device)
    lookup: str = "nearest"        # mirror lookups: "nearest" (the reflected direction's texel, environment at infinity)
                                   # or "distance" (search along the reflected ray against the stored distances)
    lookup_steps: int = 16         # lookup="distance": equal angle steps of the search before it refines

    def validated(self) -> "RenderConfig":
        if self.technique not in TECHNIQUES:
            raise InputError("--technique", f"unknown technique {self.technique!r}; choose one of {', '.join(TECHNIQUES)}")
        if self.atomics not in ATOMICS:
            raise InputError("atomics", f"unknown atomics mode {self.atomics!r}; choose one of {', '.join(ATOMICS)}")
        for name in ("cube_res", "min_cube_res", "max_cube_res"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= 4096:
                raise InputError(f"--{name.replace('_', '-')}", f"must be an integer in [1, 4096], got {v!r}")
        for name in ("adaptive", "texel_clamp", "cull_backfaces", "early_z", "vir_edge_test", "occlusion_cull", "lod",
                     "lod_per_map", "fused", "inline_math", "reach_cull", "read_mask", "view_cull"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(name, f"must be True or False, got {getattr(self, name)!r}")
        if self.min_cube_res > self.max_cube_res:
            raise InputError("--min-cube-res", f"{self.min_cube_res} exceeds --max-cube-res {self.max_cube_res}")
        if self.work_group is not None and (not isinstance(self.work_group, int) or isinstance(self.work_group, bool)
                                            or not 0 <= self.work_group <= 1024):
            raise InputError("work_group", f"must be None or an integer in [0, 1024], got {self.work_group!r}")
        if self.direct_centers is not None and (not isinstance(self.direct_centers, int)
                                                or isinstance(self.direct_centers, bool)
                                                or not 0 <= self.direct_centers <= DIRECT_ALL):
            raise InputError("--direct-centers", f"must be an integer in [0, {DIRECT_ALL}], got {self.direct_centers!r}")
        for name in ("splat_lanes", "raster_lanes"):
            if getattr(self, name) not in (None, 1, 8) or isinstance(getattr(self, name), bool):
                raise InputError(name, f"must be None, 1 or 8, got {getattr(self, name)!r}")
        if self.memory_budget is not None and (not isinstance(self.memory_budget, int) or self.memory_budget < 1):
            raise InputError("--memory-budget", f"must be a positive number of bytes, got {self.memory_budget!r}")
        if not (isinstance(self.lod_tolerance, (int, float)) and not isinstance(self.lod_tolerance, bool)
                and 0 <= self.lod_tolerance <= 1e3):
            raise InputError("--lod-tolerance", f"must be a number in [0, 1000], got {self.lod_tolerance!r}")
        if not (isinstance(self.density_scale, (int, float)) and 0 < self.density_scale <= 1e3):
            raise InputError("--density-scale", f"must be a number in (0, 1000], got {self.density_scale!r}")
        if self.lookup not in LOOKUPS:
            raise InputError("--lookup", f"unknown lookup {self.lookup!r}; choose one of {', '.join(LOOKUPS)}")
        if not isinstance(self.lookup_steps, int) or isinstance(self.lookup_steps, bool) or not 1 <= self.lookup_steps <= 256:
            raise InputError("--lookup-steps", f"must be an integer in [1, 256], got {self.lookup_steps!r}")
        return self

    def merged(self, source: str = "Renderer", **given) -> "RenderConfig":
        """This config with the fields in `given` (arguments a caller passed explicitly) set.

        An explicit argument wins over a field the config leaves at its default; one that differs
        from a field the config sets to something else is a conflict (an InputError naming both),
        never silently decided. "Sets" means differs from `RenderConfig()`'s value."""
        known = RenderConfig.__dataclass_fields__
        unknown = sorted(set(given) - set(known))
        if unknown:
            raise InputError(source, f"unknown option(s) {', '.join(unknown)}; known: {', '.join(known)}")
        defaults = RenderConfig()
        changes = {}
        for name, value in given.items():
            mine = getattr(self, name)
            if type(mine) is type(value) and mine == value:
                continue
            if mine != getattr(defaults, name):
                raise InputError(source, f"{name}={value!r} conflicts with config.{name}={mine!r}; "
                                         f"give {name} once (as an argument or in the config)")
            changes[name] = value
        return replace(self, **changes).validated()

    def with_(self, **kw) -> "RenderConfig":
        return replace(self, **kw).validated()

    def build_options(self, int64_atomics: bool, fallback_pass: int = 1) -> tuple[str, ...]:
        """-D options of every kernel build under this config on a device (its per-device choices made:
        the Renderer resolves direct_centers=None for its device first)."""
        if self.direct_centers is None:
            raise ValueError("RenderConfig.direct_centers is None: resolve it for the device first "
                             "(Device.default_direct_centers)")
        use64 = self.use_atomics64(int64_atomics)
        opts = [f"-DEPR_ATOMICS64={int(use64)}", f"-DEPR_CULL_BACKFACES={int(self.cull_backfaces)}",
                f"-DEPR_TEXEL_CLAMP={int(self.texel_clamp)}", f"-DEPR_EARLY_Z={int(self.early_z)}",
                f"-DEPR_VIR_EDGE_TEST={int(self.vir_edge_test)}", f"-DEPR_INLINE_MATH={int(self.inline_math)}",
                f"-DEPR_REACH_CULL={int(self.reach_cull)}", f"-DEPR_DIRECT_CENTERS={self.direct_centers}",
                f"-DEPR_SPLAT_LANES={self.splat_lanes or 1}",
                f"-DEPR_RASTER_LANES={self.raster_lanes or 1}", f"-DEPR_VIEW_CULL={int(self.view_cull)}"]
        if not use64:
            opts.append(f"-DEPR_PASS={fallback_pass}")
        return tuple(opts)

    def splat_items(self, n_points: int) -> int:
        """Work items of a point splat launch over n points (runs of splat_lanes of them)."""
        lanes = self.splat_lanes or 1
        return (int(n_points) + lanes - 1) // lanes

    def raster_items(self, n_triangles: int) -> int:
        """Work items of a raster launch over n triangles (raster_lanes of them each)."""
        lanes = self.raster_lanes or 1
        return (int(n_triangles) + lanes - 1) // lanes

    def use_atomics64(self, int64_atomics: bool) -> bool:
        if self.atomics == "64" and not int64_atomics:
            raise InputError("atomics", "this device has no 64-bit atomics; use atomics='fallback' or 'auto'")
        return self.atomics == "64" or (self.atomics == "auto" and int64_atomics)
