"""The tuning registry: every knob that changes how the kernels work, not what is rendered.

A knob is named once here, with its type, its allowed values, its default (the same on every
device, or chosen per device from its capabilities), the `EPR_*` macro the kernel plan passes
for it, and whether it can change any output bit. From this table come the validation of
`Renderer(..., early_z=False)` and `RenderConfig.with_`, the command line's tuning options,
the kernel plan (`epr.plan.KernelPlan`), the ablation's rows and `docs/tuning.md`.
What the user wants rendered (technique, resolution, density, LOD, lookup, memory budget) is
intent and stays in `RenderConfig`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Callable

from .errors import InputError

# direct_centers at which the count writes every (triangle, map) pair it can itself: more than the
# texel centers of all six faces of the largest cube map (4096 a side)
DIRECT_ALL = 6 * 4096 * 4096
# direct_centers of EPR's points path (the default off CPUs): the count writes the small pairs, the
# points the rest
DIRECT_SMALL = 64

ALL_TECHNIQUES = ("mvr", "vir", "epr")
POINT_TECHNIQUES = ("vir", "epr")


class _PerDevice:
    """The `default` of a knob whose value the device's capabilities choose (`Knob.per_device`)."""

    def __repr__(self):
        return "PER_DEVICE"


PER_DEVICE = _PerDevice()


@dataclass(frozen=True)
class Knob:
    name: str          # keyword of Renderer/RenderConfig.with_ and key in the plan ("early_z")
    kind: type         # bool, int or str
    doc: str           # one line, user-facing (the CLI help and docs/tuning.md are generated from it)
    default: object    # the value on every device, or PER_DEVICE (resolved by `per_device(caps)`)
    per_device: Callable | None = None  # (device capabilities) -> value, when default is PER_DEVICE
    choices: tuple | None = None        # allowed values for str/int knobs with a fixed set
    bounds: tuple | None = None         # (lo, hi) for free ints
    macro: str | None = None  # the EPR_* macro the plan passes (None: host-side only)
    same_bits: bool = True    # True: only speed changes (bench/golden.py and the tests prove it)
    techniques: tuple = ALL_TECHNIQUES  # techniques that read it
    ablation: tuple = ()      # values the ablation bench measures against the default
    # added to the interface: how the per-device default is chosen, in words (CLI help, docs)
    device_doc: str = ""
    # added: the macro's value from the knob's value and the device's capabilities, where it is not
    # the value itself (atomics="auto" is 1 or 0 by the device)
    macro_value: Callable | None = None

    def default_on(self, caps):
        """This knob's value on a device with capabilities `caps` when the user leaves it."""
        return self.per_device(caps) if self.default is PER_DEVICE else self.default

    def validate(self, value):
        """`value` if this knob accepts it, else an InputError naming the knob."""
        if self.kind is bool:
            if not isinstance(value, bool):
                raise InputError(self.name, f"must be True or False, got {value!r}")
            return value
        if self.kind is int:
            if not isinstance(value, int) or isinstance(value, bool):
                raise InputError(self.name, f"must be an integer{self._allowed()}, got {value!r}")
        elif not isinstance(value, self.kind):
            raise InputError(self.name, f"must be a {self.kind.__name__}{self._allowed()}, got {value!r}")
        if self.choices is not None and value not in self.choices:
            raise InputError(self.name, f"unknown value {value!r}; choose one of "
                                        f"{', '.join(str(c) for c in self.choices)}")
        if self.bounds is not None and not self.bounds[0] <= value <= self.bounds[1]:
            raise InputError(self.name, f"must be an integer in [{self.bounds[0]}, {self.bounds[1]}], got {value!r}")
        return value

    def _allowed(self) -> str:
        if self.choices is not None:
            return f" (one of {', '.join(str(c) for c in self.choices)})"
        if self.bounds is not None:
            return f" in [{self.bounds[0]}, {self.bounds[1]}]"
        return ""


def _cpu(caps) -> bool:
    return caps.kind == "cpu"


def atomics64(mode: str, caps) -> bool:
    """Whether texels are written with one 64-bit atom_min pass under atomics=`mode` on `caps`."""
    if mode == "64" and not caps.int64_atomics:
        raise InputError("atomics", "this device has no 64-bit atomics; use atomics='fallback' or 'auto'")
    return mode == "64" or (mode == "auto" and caps.int64_atomics)


_KNOBS = (
    Knob("atomics", str, "how texels are written: 64 (one 64-bit atom_min pass), fallback (two 32-bit passes, "
                         "for devices without 64-bit atomics) or auto (64 where the device has it)",
         "auto", choices=("auto", "64", "fallback"), macro="EPR_ATOMICS64",
         macro_value=lambda v, caps: int(atomics64(v, caps)), ablation=("fallback",)),
    Knob("work_group", int, "work items per work group of every kernel launch (0: the driver's choice)",
         PER_DEVICE, per_device=lambda caps: min(64, caps.max_work_group_size) if _cpu(caps) else 0,
         bounds=(0, 1024), device_doc="64 on CPU devices (one large group per launch balanced PoCL's cores "
                                      "poorly), 0 elsewhere", ablation=(0,)),
    Knob("raster_lanes", int, "rasterizer: triangles per work item, culled in float8 lanes (8) or one (1)",
         PER_DEVICE, per_device=lambda caps: 8 if _cpu(caps) else 1, choices=(1, 8), macro="EPR_RASTER_LANES",
         device_doc="8 on CPU devices, 1 elsewhere", ablation=(1,)),
    Knob("view_cull", bool, "rasterizer: skip groups of eight triangles whose bounding sphere is outside a view",
         True, macro="EPR_VIEW_CULL", ablation=(False,)),
    Knob("group_backface", bool, "rasterizer: skip groups of eight triangles whose normal cone proves them all "
                                 "back-facing from a view",
         True, macro="EPR_GROUP_BACKFACE", ablation=(False,)),
    Knob("splat_lanes", int, "point splats: runs of eight points a work item in float8 lanes (8), or one point "
                             "and a scalar loop over its cube maps (1)",
         PER_DEVICE, per_device=lambda caps: 8 if _cpu(caps) else 1, choices=(1, 8),
         techniques=POINT_TECHNIQUES, device_doc="8 on CPU devices, 1 elsewhere", ablation=(1,)),
    Knob("fused", bool, "make and splat the points in one kernel, keeping no point cloud in memory",
         False, techniques=POINT_TECHNIQUES, ablation=(True,)),
    Knob("early_z", bool, "point splats read a texel before its atomic and skip it when a nearer word is there",
         True, macro="EPR_EARLY_Z", techniques=POINT_TECHNIQUES, ablation=(False,)),
    Knob("direct_centers", int, "epr: a (triangle, cube map) pair within a box of at most this many texel "
                                "centers is written by count_points at the texel centers, not by points "
                                f"(0: never; {DIRECT_ALL}: every pair it can)",
         PER_DEVICE, per_device=lambda caps: DIRECT_ALL if _cpu(caps) else DIRECT_SMALL, bounds=(0, DIRECT_ALL),
         macro="EPR_DIRECT_CENTERS", same_bits=False, techniques=("epr",),
         device_doc=f"{DIRECT_ALL} (every pair) on CPU devices, {DIRECT_SMALL} elsewhere", ablation=(0, DIRECT_SMALL)),
    # a map the cull drops no longer bounds the triangle's spacing: its points in the other maps can
    # differ (on the points path, direct_centers 0: measured; the same bits where count_points writes
    # every pair, the CPU default)
    Knob("reach_cull", bool, "epr: a triangle's points skip the cube maps no texel center of which sees it",
         True, macro="EPR_REACH_CULL", same_bits=False, techniques=("epr",), ablation=(False,)),
    Knob("read_mask", bool, "epr: draw only the cube-map texels the eye's reflections read, in frames whose cube "
                            "maps are not read back (the image is the same bits)",
         True, techniques=("epr",), ablation=(False,)),
    # the clamp changes the points' spacing: the same bits only where count_points writes every pair
    Knob("texel_clamp", bool, "epr: never space points finer than the cube map's largest texel",
         True, macro="EPR_TEXEL_CLAMP", same_bits=False, techniques=("epr",), ablation=(False,)),
    Knob("vir_edge_test", bool, "vir: write a point's texel only if the texel's center ray sees its triangle "
                                "(off: as published)",
         True, macro="EPR_VIR_EDGE_TEST", same_bits=False, techniques=("vir",), ablation=(False,)),
    Knob("lod_per_map", bool, "with LOD: a level per (object, cube map), so far maps take coarser levels than near "
                              "ones", True, same_bits=False, techniques=POINT_TECHNIQUES, ablation=(False,)),
    # the image is the same; the unseen reflectors' cube maps are missing from the frame
    Knob("occlusion_cull", bool, "adaptive: no cube map for a reflector the eye pass does not show",
         True, same_bits=False, ablation=(False,)),
    Knob("inline_math", bool, "kernels use epr.h's inline arithmetic, not the driver's builtin calls",
         True, macro="EPR_INLINE_MATH", same_bits=False, ablation=(False,)),
)

KNOBS: dict[str, Knob] = {k.name: k for k in _KNOBS}
for _k in _KNOBS:  # a registry error is a bug here, not a user's: fail at import
    assert (_k.default is PER_DEVICE) == (_k.per_device is not None), _k.name
    assert _k.default is PER_DEVICE or _k.validate(_k.default) == _k.default, _k.name


def option(knob: Knob | str) -> str:
    """Its command-line spelling: "--early-z" (a bool also takes "--no-early-z")."""
    name = knob if isinstance(knob, str) else knob.name
    return "--" + name.replace("_", "-")


def validate(name: str, value, source: str = "Renderer"):
    """`value` checked against knob `name` (an InputError from `source` for an unknown name)."""
    knob = KNOBS.get(name)
    if knob is None:
        raise InputError(source, f"unknown tuning knob {name!r}; known: {', '.join(KNOBS)}")
    return knob.validate(value)


class Tuning(Mapping):
    """The knobs a user set explicitly, by name: validated against the registry, frozen and
    hashable (a RenderConfig is a cache key), in the registry's order. A value of None leaves
    that knob to the plan (not set)."""

    __slots__ = ("_items",)

    def __init__(self, values=(), source: str = "Renderer"):
        given = dict(values)
        for name, value in given.items():
            if value is not None:
                validate(name, value, source)
        self._items = tuple((n, given[n]) for n in KNOBS if given.get(n) is not None)

    def __getitem__(self, name):
        for n, v in self._items:
            if n == name:
                return v
        raise KeyError(name)

    def __iter__(self):
        return (n for n, _ in self._items)

    def __len__(self):
        return len(self._items)

    def __hash__(self):
        return hash(self._items)

    def __eq__(self, other):
        if isinstance(other, Tuning):
            return self._items == other._items
        return isinstance(other, Mapping) and dict(self._items) == dict(other)

    def __repr__(self):
        return f"Tuning({', '.join(f'{n}={v!r}' for n, v in self._items)})"

    def __reduce__(self):  # pickled for cluster workers
        return Tuning, (dict(self._items),)

    def with_(self, **changes) -> "Tuning":
        """This tuning with `changes` set (None: unset)."""
        return Tuning({**dict(self._items), **changes})


def measured(knob: Knob) -> bool:
    """Whether a short measurement at a device's first use chooses this knob (epr.autotune): the
    per-device knobs that change only speed."""
    return knob.default is PER_DEVICE and knob.same_bits


# the knobs a measurement may choose (epr.autotune): per device, and only ever speed
MEASURED = tuple(n for n, k in KNOBS.items() if measured(k))
# a measurement for one technique (the one a renderer asks for): the knobs its kernels read, each
# timed on that technique's own frames; a first `epr render` (MVR) then compiles none of the point
# programs, nor the alternatives of a knob it never reads (bench/notes/s12_b.md: most of a cold
# measurement is compiling)
KNOBS_OF = {"mvr": ("raster_lanes", "work_group"), "vir": ("raster_lanes", "splat_lanes", "work_group"),
            "epr": ("raster_lanes", "splat_lanes", "work_group")}


def measured_knobs(technique: str | None) -> tuple:
    """The knobs a measurement for `technique` (None: every technique) times, in MEASURED's order."""
    if technique is None:
        return MEASURED
    if technique not in KNOBS_OF:
        raise ValueError(f"no measured tuning for technique {technique!r} (known: {', '.join(KNOBS_OF)})")
    return tuple(n for n in MEASURED if n in KNOBS_OF[technique])


def default_text(knob: Knob) -> str:
    """The default in words, as the CLI help and the docs say it."""
    if knob.default is PER_DEVICE:
        how = "; measured at a device's first use (this where it is not measured)" if measured(knob) else ""
        return f"per device: {knob.device_doc}{how}"
    if knob.kind is bool:
        return "on" if knob.default else "off"
    return str(knob.default)


def markdown() -> str:
    """docs/tuning.md, generated from the registry (tests/test_plan.py checks the committed file)."""
    lines = ["# Tuning knobs", "",
             "Generated from the registry in `host/epr/tuning.py` (`epr.tuning.markdown()`); do not edit: "
             "`python -c \"import epr.tuning as t; print(t.markdown(), end='')\" > docs/tuning.md`.", "",
             "Tuning knobs change how the kernels work, not what is rendered. Leave them alone and each device "
             "gets its own defaults; set one with a keyword (`epr.Renderer(scene, early_z=False)`, "
             "`RenderConfig().with_(early_z=False)`) or its `epr render` option (listed by `epr render --help-all`). "
             "`epr devices --plan` prints what every technique resolves to on every device, and each frame's "
             "`stats[\"plan\"]` says what ran and where each value came from.", "",
             "The per-device knobs that change only speed are *measured*: at a technique's first use on a device a "
             "short timing of that technique's real kernels on a small built-in scene chooses among the values of "
             "the knobs it reads (MVR: the work group and the raster lanes; VIR and EPR: the splat lanes too), "
             "within a time budget (`EPR_TUNING_BUDGET`, 3.5 s beyond building the default kernels; `unlimited`: "
             "none) spent on the candidates most likely to pay first; a knob none of whose values the budget "
             "reached keeps its device default and the stats list it as not timed; "
             "cached per device, driver, kernel source and technique in `$XDG_CACHE_HOME/epr/tuning/` "
             "(`EPR_TUNING=remeasure` measures again, "
             "`EPR_TUNING=off` keeps the device defaults below; `epr.autotune`). A knob you set is never measured.", "",
             "*Same bits*: yes means only speed changes (the image and cube-map bits are the same either way; "
             "`bench/golden.py` and the tests check it).", "",
             "| knob | option | values | default | same bits | techniques | macro | what it does |",
             "|---|---|---|---|---|---|---|---|"]
    for k in KNOBS.values():
        values = ("on/off" if k.kind is bool else " ".join(str(c) for c in k.choices) if k.choices
                  else f"{k.bounds[0]}..{k.bounds[1]}" if k.bounds else k.kind.__name__)
        opt = f"`{option(k)}`" + (f", `--no-{option(k)[2:]}`" if k.kind is bool else "")
        lines.append(f"| `{k.name}` | {opt} | {values} | {default_text(k)} | {'yes' if k.same_bits else 'no'} | "
                     f"{', '.join(k.techniques)} | {f'`{k.macro}`' if k.macro else 'host'} | {k.doc} |")
    return "\n".join(lines) + "\n"

