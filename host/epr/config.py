"""The frozen render configuration: what the user wants rendered (intent), and the tuning knobs
they set explicitly.

Intent is what a user decides: the technique, the cube maps' resolution and adaptivity, the
speed-accuracy dial (density, level of detail, the mirror lookup), the memory budget, the
near plane and whether the scene's winding can be trusted. How the kernels get there (work
groups, vector lanes, culls, fused kernels, ...) is tuning: each knob is registered in
`epr.tuning`, kept here only where the user set it (`tuning`), and resolved per device by the
kernel plan (`epr.plan.KernelPlan`), which is what the renderer reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

from .errors import InputError
from .tuning import KNOBS, Tuning

TECHNIQUES = ("mvr", "vir", "epr", "raytrace", "ideal")  # the last two: Embree references (raytrace.py)
LOOKUPS = ("nearest", "distance")  # mirror lookups (composite.cl)
LOOKUP_FILTERS = ("nearest", "bilinear")  # how a lookup reads its texels (composite.cl)


@dataclass(frozen=True)
class RenderConfig:
    technique: str = "mvr"
    cube_res: int = 256            # fixed cube-map resolution (texels a side), or the start for adaptive
    adaptive: bool = False         # per-reflector resolution from its size in the eye's view
    min_cube_res: int = 16         # adaptive clamp, texels a side
    max_cube_res: int = 512        # adaptive clamp (the paper's maximum)
    density_scale: float = 1.0     # EPR: >1 samples finer than the eye needs, <1 coarser
    lod: bool = True               # point techniques: sample each object's coarsest level of detail the cube maps allow
    # LOD: largest geometric error, in smallest texels at the object's distance; 0.1 keeps every object of
    # the test corpus on >= 99.5% of its ray-cast texels at 64^2 (1 loses silhouette texels: bench/RESULTS.md)
    lod_tolerance: float = 0.1
    # a property of the scene (consistently wound: outward, room inward), not a kernel choice: off
    # draws back faces, which a badly wound scene needs to look right
    cull_backfaces: bool = True
    near: float = 1e-6             # near plane of every view, as a fraction of the scene's radius
    # bytes a frame's point cloud may use (None: from the device); the user's limit, not a speed knob:
    # over it the cloud is made and splatted in parts (the same image)
    memory_budget: int | None = None
    lookup: str = "nearest"        # mirror lookups: "nearest" (the reflected direction's texel, environment at infinity)
                                   # or "distance" (search along the reflected ray against the stored distances)
    lookup_steps: int = 16         # lookup="distance": equal angle steps of the search before it refines
    lookup_filter: str = "nearest"  # "nearest" (one texel) or "bilinear" (2x2, seamless across faces)
    # the tuning knobs set explicitly (epr.tuning.KNOBS); the rest are the plan's per-device choice
    tuning: Tuning = field(default_factory=Tuning)

    def __init__(self, *args, tuning=(), **kw):
        """RenderConfig(technique=..., ..., early_z=False): the intent fields, and knob keywords
        (epr.tuning.KNOBS) gathered into `tuning` with those it gives."""
        knobs = {k: kw.pop(k) for k in list(kw) if k in KNOBS}
        intent = [f for f in fields(RenderConfig) if f.name != "tuning"]
        if len(args) > len(intent):
            raise TypeError(f"RenderConfig takes at most {len(intent)} positional arguments, got {len(args)}")
        for f, value in zip(intent, args):
            if f.name in kw:
                raise TypeError(f"RenderConfig got {f.name!r} twice")
            kw[f.name] = value
        unknown = sorted(set(kw) - {f.name for f in intent})
        if unknown:
            raise TypeError(f"RenderConfig got unknown field(s) {', '.join(unknown)}; fields: "
                            f"{', '.join(f.name for f in intent)}; tuning knobs: {', '.join(KNOBS)}")
        for f in intent:
            object.__setattr__(self, f.name, kw.get(f.name, f.default))
        object.__setattr__(self, "tuning", Tuning({**dict(tuning), **knobs}, "RenderConfig"))

    def validated(self) -> "RenderConfig":
        if self.technique not in TECHNIQUES:
            raise InputError("--technique", f"unknown technique {self.technique!r}; choose one of {', '.join(TECHNIQUES)}")
        for name in ("cube_res", "min_cube_res", "max_cube_res"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= 4096:
                raise InputError(f"--{name.replace('_', '-')}", f"must be an integer in [1, 4096], got {v!r}")
        for name in ("adaptive", "cull_backfaces", "lod"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(name, f"must be True or False, got {getattr(self, name)!r}")
        if self.min_cube_res > self.max_cube_res:
            raise InputError("--min-cube-res", f"{self.min_cube_res} exceeds --max-cube-res {self.max_cube_res}")
        if self.memory_budget is not None and (not isinstance(self.memory_budget, int) or self.memory_budget < 1):
            raise InputError("--memory-budget", f"must be a positive number of bytes, got {self.memory_budget!r}")
        if not (isinstance(self.lod_tolerance, (int, float)) and not isinstance(self.lod_tolerance, bool)
                and 0 <= self.lod_tolerance <= 1e3):
            raise InputError("--lod-tolerance", f"must be a number in [0, 1000], got {self.lod_tolerance!r}")
        if not (isinstance(self.density_scale, (int, float)) and 0 < self.density_scale <= 1e3):
            raise InputError("--density-scale", f"must be a number in (0, 1000], got {self.density_scale!r}")
        if not (isinstance(self.near, (int, float)) and not isinstance(self.near, bool) and 0 < self.near < 1):
            raise InputError("near", f"must be a fraction of the scene's radius in (0, 1), got {self.near!r}")
        if self.lookup not in LOOKUPS:
            raise InputError("--lookup", f"unknown lookup {self.lookup!r}; choose one of {', '.join(LOOKUPS)}")
        if not isinstance(self.lookup_steps, int) or isinstance(self.lookup_steps, bool) or not 1 <= self.lookup_steps <= 256:
            raise InputError("--lookup-steps", f"must be an integer in [1, 256], got {self.lookup_steps!r}")
        if self.lookup_filter not in LOOKUP_FILTERS:
            raise InputError("--lookup-filter", f"unknown filter {self.lookup_filter!r}; "
                                                f"choose one of {', '.join(LOOKUP_FILTERS)}")
        return self

    def merged(self, source: str = "Renderer", **given) -> "RenderConfig":
        """This config with the fields and knobs in `given` (arguments a caller passed explicitly) set.

        An explicit argument wins over a field or knob the config leaves at its default; one that
        differs from one the config sets to something else is a conflict (an InputError naming
        both), never silently decided. "Sets" means differs from `RenderConfig()`'s value (a knob:
        is in its `tuning`)."""
        intent = {f.name for f in fields(RenderConfig)} - {"tuning"}
        unknown = sorted(set(given) - intent - set(KNOBS))
        if unknown:
            raise InputError(source, f"unknown option(s) {', '.join(unknown)}; "
                                     f"known: {', '.join(sorted(intent))}, and the tuning knobs {', '.join(KNOBS)}")
        defaults = RenderConfig()
        changes, knobs = {}, {}
        for name, value in given.items():
            is_knob = name in KNOBS
            mine = self.tuning.get(name) if is_knob else getattr(self, name)
            default = defaults.tuning.get(name) if is_knob else getattr(defaults, name)
            if type(mine) is type(value) and mine == value:
                continue
            if mine != default:
                raise InputError(source, f"{name}={value!r} conflicts with config.{name}={mine!r}; "
                                         f"give {name} once (as an argument or in the config)")
            (knobs if is_knob else changes)[name] = value
        return self.with_(**changes, **knobs)

    def with_(self, **kw) -> "RenderConfig":
        """This config with intent fields and tuning knobs changed (a knob given None: unset)."""
        knobs = {k: kw.pop(k) for k in list(kw) if k in KNOBS}
        tuning = kw.pop("tuning", self.tuning)
        return replace(self, **kw, tuning=Tuning(tuning, "RenderConfig").with_(**knobs)).validated()

    def describe(self) -> dict:
        """The config as JSON-able fields (the tuning as {knob: value} of those set)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "tuning"}
        out["tuning"] = dict(self.tuning)
        return out

