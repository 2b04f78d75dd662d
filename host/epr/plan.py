"""The kernel plan: what runs on one device for one config, resolved once per Renderer.

`KernelPlan.resolve(config, device)` takes every tuning knob's value from the user (the config's
`tuning`), else a measurement on the device (the per-device same-bits knobs, `epr.autotune`), else
the device (the registry's per-device default for its capabilities), else the registry default,
and remembers where each came from. It is the only producer of the kernels'
`-D` options (`options(family, pass_)`, and `capability_options` for what the device's compiler
lacks) and of the choices between kernels (EPR's path, the fused kernel, the fallback's passes);
`describe()` says all of it as JSON (`frame.stats["plan"]`, `epr devices --plan`).
"""

from __future__ import annotations

from .tuning import DIRECT_ALL, KNOBS, KNOBS_OF, PER_DEVICE, atomics64, measured_knobs

# kernel families a plan builds. The point family is a program file per (technique, splat path):
# points_<technique>[_lanes8].cl, whose entry points the plan names (point_kernel)
FAMILIES = ("shade", "raster", "points", "composite", "cubemap")
# the kernel files of each family (tests/test_plan.py reads them with their includes)
FAMILY_FILES = {"shade": ("shade.cl",), "raster": ("raster.cl",), "composite": ("composite.cl",),
                "cubemap": ("cubemap.cl",),
                "points": ("points_epr.cl", "points_epr_lanes8.cl", "points_vir.cl", "points_vir_lanes8.cl")}
# the families whose sources read each macro of the plan: a build gets only the macros its program
# reads (the kernels keep no defaults for the knobs' macros: raster.cl and knobs.h #error on a
# missing one), so a measurement's candidate for one knob rebuilds only the programs that read it
# (raster_lanes: raster.cl alone, not every program; bench/notes/s13_b.md). tests/test_plan.py
# checks the table against the sources.
MACRO_FAMILIES = {"EPR_ATOMICS64": FAMILIES, "EPR_INLINE_MATH": FAMILIES,  # epr.h
                  "EPR_RASTER_LANES": ("raster",), "EPR_VIEW_CULL": ("raster",), "EPR_CULL_BACKFACES": ("raster",),
                  "EPR_GROUP_BACKFACE": ("raster",),
                  "EPR_EARLY_Z": ("points",), "EPR_DIRECT_CENTERS": ("points",), "EPR_REACH_CULL": ("points",),
                  "EPR_TEXEL_CLAMP": ("points",), "EPR_VIR_EDGE_TEST": ("points",)}
# Features fields that become capability macros (epr.h takes the portable path for a 0)
CAPABILITY_MACROS = {"clang_math": "EPR_CLANG_MATH", "clang_vectors": "EPR_CLANG_VECTORS",
                     "clang_cas": "EPR_CLANG_CAS", "ctz": "EPR_HAVE_CTZ", "always_inline": "EPR_ALWAYS_INLINE",
                     "vec_len_hint": "EPR_VEC_LEN_HINT"}
PASS_MACRO = "EPR_PASS"  # the fallback's texel pass: 1 distances, 2 the winning distance's payload
SOURCES = ("user", "measured", "device", "default", "device problem")
# PoCL's CPU driver, left to choose a launch's work group (work_group=0), picks up to 4096 work
# items and runs them on one worker thread whose stack (8 MiB) holds every item's private data: the
# float8 splats need 3.4-7 KB an item and overflow it (a segfault, or writes past the stack). Its
# groups are this size instead (under 2 MiB of private data for the largest kernel)
POCL_DRIVER_GROUP = 256


def device_problems(values: dict, caps) -> dict:
    """{knob: (the value that runs instead, why)} for the knob values `values` that the driver of
    a device with capabilities `caps` cannot run."""
    problems = {}
    if values.get("work_group") == 0 and caps.kind == "cpu" and "portable computing language" in caps.platform.lower():
        problems["work_group"] = (POCL_DRIVER_GROUP, f"PoCL's CPU driver picks groups of up to 4096 work items, whose "
                                                     f"private data overflow its worker thread's stack; groups of "
                                                     f"{POCL_DRIVER_GROUP} instead")
    return problems


def capability_options(features) -> tuple[str, ...]:
    """The -D options (and -cl-opt-disable) of every build on a device whose compiler probed as
    `features` (epr.device.Features)."""
    opts = tuple(f"-D{macro}={int(getattr(features, name))}" for name, macro in CAPABILITY_MACROS.items())
    return opts if features.optimized else (*opts, "-cl-opt-disable")


class KernelPlan:
    """Every knob's value on one device for one config, and the -D options and kernels that follow.

    Knob values read as attributes (`plan.early_z`, `plan.work_group`, ...); `config` is the
    user's intent, unchanged."""

    def __init__(self, config, caps, features, values: dict, sources: dict, measurement=None):
        self.config = config
        self.measurement = measurement  # epr.autotune.Measurement where a knob's source is "measured"
        self.caps = caps
        self.features = features
        self.values = dict(values)
        self.sources = dict(sources)
        self.problems = {}  # knob -> why its value was replaced
        for name, (value, why) in device_problems(self.values, caps).items():
            self.values[name], self.sources[name], self.problems[name] = value, "device problem", why
        self.use64 = atomics64(self.values["atomics"], caps)
        self.passes = (1,) if self.use64 else (1, 2)  # the fallback draws distances, then payloads
        self._describe = None

    @classmethod
    def resolve(cls, config, device, measure=None) -> "KernelPlan":
        """The plan of `config` (a validated RenderConfig) on `device` (an epr Device); `measure(device,
        technique=...)` gives the device's measured tuning for the config's technique (an
        epr.autotune.Measurement or None; the Renderer passes epr.renderer.measured_tuning), asked only
        for knobs the user leaves (its own renderers set them all)."""
        values, sources = {}, {}
        # the technique's own measurement (the knobs its kernels read); the Embree references, which
        # plan no cube maps, the every-technique one
        technique = config.technique if config.technique in KNOBS_OF else None
        left = [n for n in measured_knobs(technique) if n not in config.tuning]
        measurement = measure(device, technique=technique) if left and measure is not None else None
        for name, knob in KNOBS.items():
            if name in config.tuning:
                values[name], sources[name] = config.tuning[name], "user"
            elif measurement is not None and name in measurement.values:
                values[name], sources[name] = measurement.values[name], "measured"
            elif knob.default is PER_DEVICE:
                values[name], sources[name] = knob.per_device(device.caps), "device"
            else:
                values[name], sources[name] = knob.default, "default"
        # the measurement is said where it chose a knob, or where its budget left one untimed (the
        # stats then say so: never a silent default)
        used = measurement if measurement is not None and (
            "measured" in sources.values() or set(measurement.record.get("not_timed") or ()) & set(left)) else None
        return cls(config, device.caps, device.features, values, sources, used)

    def __getattr__(self, name):
        values = self.__dict__.get("values")
        if values is not None and name in values:
            return values[name]
        raise AttributeError(f"KernelPlan has no attribute {name!r} (its knobs: {', '.join(KNOBS)})")

    @property
    def technique(self) -> str:
        return self.config.technique

    # ---- kernel choices ----
    @property
    def epr_path(self) -> str | None:
        """Who writes EPR's texels: "points" (every pair splatted), "direct texels" (count_points
        writes every (triangle, map) pair at the texel centers itself; points only for pairs too
        wide for its box test), or "direct texels and points" (count_points the pairs of at most
        direct_centers centers, points the rest); None for the other techniques."""
        if self.technique != "epr":
            return None
        dc = self.values["direct_centers"]
        return "points" if dc == 0 else "direct texels" if dc >= DIRECT_ALL else "direct texels and points"

    def cube_map_kernels(self) -> list[str]:
        """The kernels that draw the cube maps, in order (a name per launch kind)."""
        t = self.technique
        if t == "mvr":
            return ["raster_color"]
        if t not in ("vir", "epr"):
            return []  # the Embree references draw on the host
        reads = [self.point_kernel("group_reads")] if t == "epr" and self.values["read_mask"] else []
        if self.values["fused"]:
            return [*reads, self.point_kernel("generate_splat")]
        return [*reads, *(self.point_kernel(s) for s in ("count_points", "scan", "emit_points", "splat_points"))]

    POINT_STAGES = ("count_points", "emit_points", "splat_points", "generate_splat", "group_reads")

    def point_program(self) -> str:
        """The point techniques' kernel file for this plan: kernels/points_<technique>.cl (one point a
        work item in the splats) or points_<technique>_lanes8.cl (runs of eight in float8 lanes)."""
        if self.technique not in ("vir", "epr"):
            raise ValueError(f"{self.technique} has no point kernels")
        return f"points_{self.technique}{'_lanes8' if self.values['splat_lanes'] == 8 else ''}.cl"

    def point_kernel(self, stage: str) -> str:
        """The entry point of `stage` (POINT_STAGES, or "scan": the host's prefix sum) in
        point_program(): <technique>_<stage>, the splats with the lanes' suffix 8."""
        if stage == "scan":
            return "scan"
        if stage not in self.POINT_STAGES or (stage == "group_reads" and self.technique != "epr"):
            raise ValueError(f"no point stage {stage!r} for {self.technique}")
        lanes8 = stage in ("splat_points", "generate_splat") and self.values["splat_lanes"] == 8
        return f"{self.technique}_{stage}{'8' if lanes8 else ''}"

    def splat_items(self, n_points: int) -> int:
        """Work items of a point splat launch over n points (runs of splat_lanes of them)."""
        lanes = self.values["splat_lanes"]
        return (int(n_points) + lanes - 1) // lanes

    def raster_items(self, n_triangles: int) -> int:
        """Work items of a raster launch over n triangles (raster_lanes of them each)."""
        lanes = self.values["raster_lanes"]
        return (int(n_triangles) + lanes - 1) // lanes

    # ---- build options ----
    def macros(self, family: str, pass_: int = 1) -> dict[str, int]:
        """{macro: value} of a build of kernel family `family` (FAMILIES) in texel pass `pass_`."""
        if family not in FAMILIES:
            raise ValueError(f"unknown kernel family {family!r}; the plan builds {', '.join(FAMILIES)}")
        if pass_ not in self.passes:
            raise ValueError(f"texel pass {pass_} is not one of this plan's {self.passes}")
        out = {}
        for name, knob in KNOBS.items():
            if knob.macro is None or family not in MACRO_FAMILIES[knob.macro]:
                continue
            v = self.values[name]
            out[knob.macro] = knob.macro_value(v, self.caps) if knob.macro_value else int(v)
        if family in MACRO_FAMILIES["EPR_CULL_BACKFACES"]:
            out["EPR_CULL_BACKFACES"] = int(self.config.cull_backfaces)
        if not self.use64:
            out[PASS_MACRO] = pass_
        return out

    def options(self, family: str, pass_: int = 1) -> tuple[str, ...]:
        """The -D options of a build of `family` in texel pass `pass_` (device.program adds the
        device's capability_options)."""
        return tuple(f"-D{m}={v}" for m, v in self.macros(family, pass_).items())

    def describe(self) -> dict:
        """The plan as JSON: each knob's value and source, EPR's path, the cube-map kernels, the
        texel passes and the macros of the builds."""
        if self._describe is None:
            every = {m: v for f in FAMILIES for m, v in self.macros(f).items()}
            self._describe = {
                "technique": self.technique, "device": self.caps.name,
                "knobs": {n: {"value": self.values[n], "source": self.sources[n]} for n in KNOBS},
                "device_problems": dict(self.problems),
                "epr_path": self.epr_path, "cube_map_kernels": self.cube_map_kernels(),
                "point_program": self.point_program() if self.technique in ("vir", "epr") else None,
                "texel_passes": "one 64-bit atom_min pass" if self.use64 else "two 32-bit passes (fallback)",
                # the macros of the builds (pass 1; a macro has one value in every build that gets
                # it), and which a family's builds get (those its sources read: MACRO_FAMILIES)
                "macros": every,
                "family_macros": {f: sorted(self.macros(f)) for f in FAMILIES},
                "capabilities": " ".join(capability_options(self.features)),
                "measured": self.measurement.describe() if self.measurement is not None else None,
            }
        return _copy(self._describe)


def _copy(d: dict) -> dict:
    return {k: _copy(v) if isinstance(v, dict) else list(v) if isinstance(v, list) else v for k, v in d.items()}
