"""Measured tuning: the per-device knobs that change only speed, chosen by timing the real kernels.

At a device's first use `KernelPlan.resolve` asks `measured(device)` for the values of
`MEASURED` (the knobs the registry marks per-device *and* same-bits: work-group size and the
lane paths). Those come from a cache file, else from a short measurement: the real kernels on a
small built-in scene (the breakfast room at a small size), each candidate value rendered in
turn, frame by frame interleaved, the fastest of a few frames' device time deciding (another
process's load only ever adds time). The work group's sizes are walked outwards from the
default, a size beyond a slower neighbour not timed: a candidate's first frame compiles its
kernels (on PoCL a kernel again for each local size), which is most of a first measurement, so a
candidate rebuilds only what it changes (a lanes macro reaches only the program that reads it,
plan.MACRO_FAMILIES; a work-group size is launched by the frame's dominant kernels only,
renderer.TuningFrames), and the whole walk runs within a time budget (EPR_TUNING_BUDGET, BUDGET_S
beyond the defaults' builds): candidates in order of expected gain (ORDER), what the budget does
not reach not timed, said in the record (`not_timed`) and never reported as measured. Only
same-bits values are ever candidates, so a measured plan renders the same bits as the registry's
default.

The cache: one JSON file per (device name, vendor, driver version, platform, hash of epr's kernel
sources, hash of the measurement's own settings) under `$XDG_CACHE_HOME/epr/tuning/` (`~/.cache/epr/tuning/` without it). A file that
cannot be read, is not what this version writes, or names another key or values the device
cannot take is ignored with a notice and measured over. `EPR_TUNING` chooses what happens:
`measure` (the default: the cache, else a measurement), `remeasure` (measure at first use in this
process and overwrite the cache) or `off` (the registry's per-device defaults, no cache).
Simulators are never measured (their timings say nothing). The user's explicit knob always
wins: a knob the config sets is not looked up at all.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import logging
import math
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from .errors import DeviceError, EprError, InputError, InputNotice
from .tuning import KNOBS, KNOBS_OF, MEASURED, measured_knobs

log = logging.getLogger(__name__)

ENV = "EPR_TUNING"
MODES = ("measure", "remeasure", "off")
FORMAT = 1  # the cache file's layout; a file of another format is measured over
# work-group sizes tried besides the registry's per-device default (0: the driver's choice)
WORK_GROUPS = (0, 32, 64, 128, 256)
SEARCH = "outwards from the default"  # how the work-group sizes are walked (_climb): part of the method
ROUNDS = 5        # timed frames per candidate, after one untimed (it builds the kernels); 3 let load noise
                  # pick wg 128 for EPR (25% slower on the default scene, bench/notes/s13_b.md)
# The measurement's time budget, seconds, beyond the defaults' first frames (the programs a render at
# the defaults builds anyway): the candidates are timed in order of expected gain (ORDER; the work
# group's sizes by the walk), a candidate is not started when what it is expected to cost (its
# knob's last candidate's first frame, else any's) would overrun the budget, and nothing after it
# is timed. What was not timed keeps the device default and is listed (`not_timed`) in the cache,
# the frame stats and `epr devices --plan`; a budget overrun by a candidate that cost more than
# expected is recorded too (`over_budget_s`). On PoCL cold, a candidate's first frame is its
# compile (0.5-6 s, bench/notes/s13_b.md): the budget bounds what a first render pays for tuning.
BUDGET_ENV = "EPR_TUNING_BUDGET"
BUDGET_S = 3.5
# The order of expected gain per technique: first the knob whose kernels take the most of its frame
# (the built-in scene on PoCL, bench/notes/s13_b.md): MVR's cube maps are the rasterizer's (93% of
# the frame); VIR's splats a third of it (the eye's rasterizer 7%); EPR's CPU path writes its texels
# in count_points (80%, the work group's), its splats barely run. Every technique's measurement
# (None): the lanes, then the work group.
ORDER = {"mvr": ("raster_lanes", "work_group"), "vir": ("splat_lanes", "work_group", "raster_lanes"),
         "epr": ("work_group", "raster_lanes", "splat_lanes"), None: ("raster_lanes", "splat_lanes", "work_group")}
# another value wins only if its best frame is this much faster than the default's: on Intel's CPU
# runtime the work group of 0 was 13% faster here and 1.27x slower on VIR's Table 1 frame
# (bench/RESULTS.md, Portability); a small scene's timings decide only what they show clearly
MARGIN = 0.15
# the built-in scene: Table 1's breakfast room, small (63,000 triangles, 2 mirrors, small cube maps and
# eye). Enough triangles to fill a CPU's cores as the real frames do: at 7,600 the lanes' choice flipped
# (Intel's runtime measured raster_lanes=1 faster there, and it was 2.2x slower on Table 1's frame)
SCENE = {"generator": {"reflectors": 2, "size": 0.04}, "camera": {"resolution": [64, 36]}}
CUBE_RES = {"mvr": 32, "vir": 16, "epr": 16}
# what each knob is timed on, in a measurement for every technique: the technique whose kernels it
# changes most
TIMED_ON = {"raster_lanes": "mvr", "splat_lanes": "vir", "work_group": ("mvr", "vir")}
# The work group's candidate sizes are launched only by the kernels that dominate a technique's frame
# (its cube-map kernels and the eye's rasterizer: 80-95% of the built-in scene's device time on
# PoCL); every other kernel keeps the default size in the candidate's frames, so a size compiles two
# to four kernels, not every kernel of the technique. The size chosen is then every kernel's (the
# knob is one value): the others, a small part of the frame, take it untimed (the record says so:
# `work_group_timed_on`).
WG_ALSO = ("raster_id",)
# a measurement for one technique: the knobs it reads (tuning.KNOBS_OF), timed on its own frames


@dataclass(frozen=True)
class Measurement:
    """The measured values of one device and how they were found (`record`: JSON, as cached)."""

    values: dict
    record: dict

    def describe(self) -> dict:
        """What `frame.stats["plan"]["measured"]` says: when, how long, each candidate's best ms."""
        r = self.record
        return {"cache": r.get("cache"), "measured_at": r.get("measured_at"), "seconds": r.get("seconds"),
                "best_ms": r.get("best_ms"), "from_cache": r.get("from_cache", False),
                "budget_s": r.get("budget_s"), "spent_s": r.get("spent_s"), "over_budget_s": r.get("over_budget_s"),
                "not_timed": r.get("not_timed", {}), "work_group_timed_on": r.get("work_group_timed_on")}


def mode() -> str:
    """EPR_TUNING's value (default "measure"); anything else is an InputError."""
    m = os.environ.get(ENV, "").strip().lower() or "measure"
    if m not in MODES:
        raise InputError(ENV, f"unknown value {m!r}; choose one of {', '.join(MODES)}")
    return m


def budget() -> float:
    """EPR_TUNING_BUDGET: the measurement's budget in seconds (default BUDGET_S; "unlimited": none)."""
    text = os.environ.get(BUDGET_ENV, "").strip().lower()
    if not text:
        return BUDGET_S
    if text in ("unlimited", "inf", "none"):
        return math.inf
    try:
        b = float(text)
    except ValueError:
        b = -1.0
    if not 0 <= b < math.inf:
        raise InputError(BUDGET_ENV, f"must be a number of seconds >= 0 or 'unlimited', got {text!r}")
    return b


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME", "").strip()
    root = Path(base) if base and os.path.isabs(base) else Path.home() / ".cache"  # XDG: relative is invalid
    return root / "epr" / "tuning"


_source_hash: dict = {}


def kernel_source_hash() -> str:
    """sha256 of epr's kernel sources (every file of the kernel directory, by name): a change of any
    kernel measures again."""
    from .device import kernel_dir
    kdir = kernel_dir()
    h = _source_hash.get(kdir)
    if h is None:
        digest = hashlib.sha256()
        for name in sorted(os.listdir(kdir)):
            if name.endswith((".cl", ".h")):
                digest.update(name.encode() + b"\0")
                digest.update(Path(kdir, name).read_bytes() + b"\0")
        h = _source_hash[kdir] = digest.hexdigest()
    return h


def method() -> str:
    """What a measurement is (scene, candidates, rounds, margin), in a few words: a cache file of
    another method is measured over."""
    return json.dumps({"scene": SCENE, "cube_res": CUBE_RES, "work_groups": WORK_GROUPS, "rounds": ROUNDS,
                       "margin": MARGIN, "timed_on": TIMED_ON, "knobs_of": KNOBS_OF, "work_group_search": SEARCH,
                       "order": {str(t): o for t, o in ORDER.items()}, "work_group_kernels": ["cube map kernels", *WG_ALSO], "budgeted": True},
                      sort_keys=True)


def cache_key(caps, technique: str | None = None) -> dict:
    """What a cache file is of: the device, its driver, epr's kernels, the method, and the technique
    a one-technique measurement was for (none: every technique's)."""
    key = {"device": caps.name, "vendor": caps.vendor, "driver": caps.driver, "platform": caps.platform,
           "kernels": kernel_source_hash(), "method": hashlib.sha256(method().encode()).hexdigest()[:16]}
    if technique is not None:
        key["technique"] = technique
    return key



def cache_path(key: dict) -> Path:
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    slug = "".join(c if c.isalnum() else "-" for c in key["device"].lower()).strip("-")[:40] or "device"
    return cache_dir() / f"{slug}-{digest}.json"


def candidates(name: str, caps) -> tuple:
    """The values a measurement tries for knob `name` on a device with capabilities `caps`, the
    registry's per-device default first. Only same-bits, per-device knobs have any."""
    knob = KNOBS[name]
    if name not in MEASURED:
        raise ValueError(f"{name} is not a measured knob (measured: {', '.join(MEASURED)})")
    default = knob.default_on(caps)
    if knob.choices is not None:
        pool = knob.choices
    else:
        from .plan import device_problems  # a value the plan would replace on this device is not tried
        pool = tuple(w for w in WORK_GROUPS if w <= caps.max_work_group_size
                     and not device_problems({name: w}, caps))
    return (default, *(v for v in pool if v != default))


def _valid(values, caps, knobs=MEASURED, not_timed=None) -> str | None:
    """Why `values` (from a cache file) cannot be used on `caps` for a measurement of `knobs`, or None:
    a knob missing from them must be one the budget left untimed (`not_timed`)."""
    if not isinstance(values, dict) or not set(values) <= set(knobs):
        return f"it holds {sorted(values) if isinstance(values, dict) else values!r}, not the knobs {list(knobs)}"
    untimed = not_timed if isinstance(not_timed, dict) else {}
    missing = [n for n in knobs if n not in values and n not in untimed]
    if missing:
        return f"it holds no value of {missing} and does not say they were not timed"
    for name, v in values.items():
        if v not in candidates(name, caps) or isinstance(v, bool):
            return f"{name}={v!r} is not a value this device can take ({', '.join(map(str, candidates(name, caps)))})"
    return None


def _notice(path, problem: str) -> None:
    warnings.warn(InputNotice(path, problem), stacklevel=3)


def load(key: dict, caps) -> Measurement | None:
    """The cached measurement of `key`, or None (no file; or a bad one, with a notice)."""
    path = cache_path(key)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except OSError as e:
        _notice(path, f"the tuning cache cannot be read ({e.strerror}); measuring again")
        return None
    try:
        data = json.loads(text)
    except ValueError as e:
        _notice(path, f"the tuning cache is not JSON ({e}); ignored, measuring again")
        return None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        _notice(path, f"the tuning cache is not of format {FORMAT}; ignored, measuring again")
        return None
    if data.get("key") != key:
        _notice(path, "the tuning cache is of another device, driver or kernel source; ignored, measuring again")
        return None
    why = _valid(data.get("values"), caps, measured_knobs(key.get("technique")), data.get("not_timed"))
    if why:
        _notice(path, f"the tuning cache is stale: {why}; ignored, measuring again")
        return None
    return Measurement(dict(data["values"]), {**data, "cache": str(path), "from_cache": True})


def save(key: dict, m: Measurement) -> None:
    """Write the cache file atomically; a directory that cannot be written is a notice, not an error."""
    path = cache_path(key)
    record = {k: v for k, v in m.record.items() if k not in ("cache", "from_cache")}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"format": FORMAT, "key": key, "values": m.values, **record}, indent=1) + "\n",
                       encoding="utf-8")
        os.replace(tmp, path)
    except OSError as e:
        _notice(path, f"the tuning measurement cannot be cached ({e.strerror}); it is measured again next time")
        return
    m.record["cache"] = str(path)


_measured: dict = {}


def measured(device, frame_ms=None, technique: str | None = None) -> Measurement | None:
    """The measured values of `device` (an epr Device) for `technique` (the knobs it reads, timed on
    its frames; None: every technique's), once per process per cache key; None where measuring is
    off, for simulators, or where the measurement itself failed. `frame_ms` is what `measure` times
    (`epr.renderer.TuningFrames`, given by the caller: this module renders nothing itself, so the
    plan and the renderer can ask it without an import cycle)."""
    m = mode()
    if m == "off" or device.caps.simulator:
        return None
    key = cache_key(device.caps, technique)
    memo = json.dumps(key, sort_keys=True)
    if memo in _measured:
        return _measured[memo]
    found = load(key, device.caps) if m == "measure" else None
    if found is None:
        try:
            found = measure(device, frame_ms, technique=technique)
        except EprError as e:  # a device that cannot render the scene gets its defaults, said once
            warnings.warn(InputNotice(ENV, f"measuring the tuning of {device.caps.name} failed ({e}); "
                                           "using its defaults"), stacklevel=2)
            found = None
        if found is not None:
            save(key, found)
    _measured[memo] = found
    return found


def choose(best_ms: dict, default):
    """The fastest value, the default unless another beats it by MARGIN."""
    best = min(best_ms, key=best_ms.get)
    return best if best_ms[best] < best_ms[default] * (1.0 - MARGIN) else default


_clock = time.perf_counter  # the measurement's clock (the tests' fake one replaces it)


class _Budget:
    """The measurement's time: the seconds spent beyond the defaults' first frames, and whether a
    candidate may still start (once one may not, none after it does)."""

    def __init__(self, seconds: float):
        self.seconds = seconds
        self.t0 = _clock()
        self.defaults_s = 0.0  # the defaults' first frames: what a render at the defaults builds anyway
        self.first = {}        # knob -> the walls of its candidates' first (building) frames
        self.stopped = False

    def spent(self) -> float:
        return _clock() - self.t0 - self.defaults_s

    def expect(self, name: str) -> float:
        """What a candidate of knob `name` is expected to cost: its knob's last candidate's first
        frame, else the cheapest first frame so far (0 before any). Another knob's candidates
        rebuild other kernels (on PoCL, cold: raster.cl's two 1.0 s, a point program 1.6-3.5 s, a
        work-group size of two to five kernels 1.1-1.9 s); the cheapest lets each knob's first
        candidate start where it can fit, and an overrun is recorded, not hidden."""
        own = self.first.get(name)
        if own:
            return own[-1]
        every = [w for ws in self.first.values() for w in ws]
        return min(every, default=0.0)

    def may_start(self, name: str) -> bool:
        if not self.stopped and self.spent() + self.expect(name) >= self.seconds:
            self.stopped = True
        return not self.stopped


def _rounds(frame, values, times: dict, default, name: str = "", budget: _Budget | None = None,
            refused: list | None = None, at_defaults: bool = False) -> None:
    """Time `values` interleaved, frame by frame: one untimed frame of each value not yet run (it
    builds the kernels), then ROUNDS timed ones of every value, appended to `times[value]`. A value
    whose frame fails is dropped (its entry removed); the default failing is raised. With a `budget`
    a value other than the default is not started once the budget would be overrun (appended to
    `refused`); the default's first frame counts as the defaults' where `at_defaults` (every other
    knob at its default too)."""
    fresh = [v for v in values if v not in times]
    for v in fresh:
        times[v] = []
    for round_ in range(ROUNDS + 1):
        for v in values:
            if v not in times or (round_ == 0 and v not in fresh):
                continue
            if round_ == 0 and budget is not None and v != default and not budget.may_start(name):
                del times[v]
                if refused is not None:
                    refused.append(v)
                continue
            t = _clock()
            try:
                ms = frame(v)
            except DeviceError as e:
                if v == default:
                    raise
                log.info("measured tuning: %s=%s dropped: %s", name, v, e)
                del times[v]
                continue
            finally:
                if round_ == 0 and budget is not None:
                    if v == default and at_defaults:
                        budget.defaults_s += _clock() - t
                    elif v != default:
                        budget.first.setdefault(name, []).append(_clock() - t)
            if round_:
                times[v].append(ms)


def _climb(frame, cands: tuple, default, times: dict, name: str = "work_group", budget: _Budget | None = None,
           refused: list | None = None, at_defaults: bool = False) -> list:
    """Time the work-group sizes `cands` (the default first; 0, the driver's choice, is off the
    ladder and timed as it is) by a walk on the ladder of sizes: the default (or the ladder's middle)
    and its neighbours first, then outwards one size at a time only while the fastest size so far
    is at the edge of what was timed. A size beyond a slower neighbour is not timed: on PoCL each
    size compiles the kernels again (bench/notes/s12_b.md, s13_b.md), which is what a first
    measurement spends its time on. The walk ends where the `budget` refuses a size (`refused`).
    The sizes timed or refused, in order."""
    ladder = sorted(v for v in cands if v > 0)
    start = default if default in ladder else ladder[(len(ladder) - 1) // 2]
    i = ladder.index(start)
    first = list(dict.fromkeys(v for v in (default, 0, start, *ladder[max(i - 1, 0):i + 2]) if v in cands))
    _rounds(frame, first, times, default, name, budget, refused, at_defaults)
    tried = set(first)
    while budget is None or not budget.stopped:
        live = [v for v in ladder if v in times]
        if not live:
            break
        best = min(live, key=lambda v: min(times[v]))
        j = ladder.index(best)
        further = [ladder[k] for k in (j - 1, j + 1) if 0 <= k < len(ladder) and ladder[k] not in tried]
        if not further:
            break
        # the best so far again beside the new sizes: interleaved, as the first ones were
        _rounds(frame, [best, *further], times, default, name, budget, refused)
        tried.update(further)
        first += further
    return first


def measure(device, frame_ms=None, technique: str | None = None, budget_s: float | None = None) -> Measurement:
    """Measure MEASURED on `device` (with `technique`, only the knobs it reads, each timed on its
    frames: measured_knobs), one knob after another in ORDER (of expected gain, per technique; each
    with those before it chosen), every candidate's frames interleaved; the work group's sizes by a walk
    outwards from the default (`_climb`), the lanes' two values both; within `budget_s` seconds
    beyond the defaults' first frames (None: EPR_TUNING_BUDGET, `budget()`): a candidate the budget
    does not reach is not timed, its knob keeps the device default where none of its candidates was
    timed (then it is not among the values: the plan says "device", not "measured"), and the record
    lists it (`not_timed`). `frame_ms(technique, knobs)` is the device ms of one frame under `knobs`
    (all of MEASURED): `epr.renderer.TuningFrames(device)` renders the built-in scene (SCENE,
    CUBE_RES) on `device`. A candidate whose kernels fail on the device (a work group it cannot
    take) is dropped; the default failing fails the measurement."""
    from . import progress
    t0 = time.perf_counter()
    caps = device.caps
    if frame_ms is None:
        raise ValueError("a measurement needs frame_ms, the device ms of a frame (epr.renderer.TuningFrames)")
    defaults = {n: KNOBS[n].default_on(caps) for n in MEASURED}
    chosen = dict(defaults)  # a frame takes every knob: the rest at defaults
    found, values, not_timed = {}, {}, {}
    knobs = measured_knobs(technique)
    order = [n for n in ORDER.get(technique, ORDER[None]) if n in knobs]
    order += [n for n in knobs if n not in order]
    spend = _Budget(budget() if budget_s is None else budget_s)
    with progress.phase("measuring the tuning", total=len(order), unit="knob", kind="tuning") as ph:
        for name in order:
            techs = TIMED_ON.get(name, ("mvr",)) if technique is None else technique
            techs = (techs,) if isinstance(techs, str) else techs
            default = KNOBS[name].default_on(caps)
            cands = candidates(name, caps)
            refused = []
            if spend.stopped:
                not_timed[name] = [v for v in cands if v != default]
                ph.advance(detail=f"{name} not timed (budget spent)")
                continue

            def frame(v, name=name, techs=techs):
                return sum(frame_ms(t, {**chosen, name: v}) for t in techs)
            at_defaults = chosen == defaults
            times = {}
            if name == "work_group" and any(v > 0 for v in cands):
                _climb(frame, cands, default, times, name, spend, refused, at_defaults)
            else:
                _rounds(frame, list(cands), times, default, name, spend, refused, at_defaults)
            best = {v: min(t) for v, t in times.items() if t}
            if refused:
                not_timed[name] = refused
            if len(best) > 1:  # the default and at least one other value timed: measured
                chosen[name] = values[name] = choose(best, default)
            found[name] = {str(v): round(ms, 3) for v, ms in best.items()}
            ph.advance(detail=f"{name}={chosen[name]}" + (" (partly timed)" if refused else ""))
    seconds = time.perf_counter() - t0
    spent = spend.spent()
    over = spent - spend.seconds
    log.info("measured tuning on %s in %.1f s (%.1f s beyond the defaults' builds, budget %s s): %s; not timed: %s",
             caps.name, seconds, spent, spend.seconds, values, not_timed or "none")
    if over > 0:
        log.warning("measured tuning on %s overran its budget of %s s by %.1f s (a candidate cost more than "
                    "expected)", caps.name, spend.seconds, over)
    record = {"measured_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
              "seconds": round(seconds, 2), "rounds": ROUNDS, "best_ms": found,
              "budget_s": None if math.isinf(spend.seconds) else spend.seconds,
              "spent_s": round(spent, 2), "defaults_s": round(spend.defaults_s, 2),
              "over_budget_s": round(over, 2) if over > 0 else None,
              "not_timed": {n: list(v) for n, v in not_timed.items()},
              "work_group_timed_on": getattr(frame_ms, "work_group_timed_on", None),
              "scene": SCENE, "cube_res": CUBE_RES, "technique": technique}
    return Measurement(values, record)
