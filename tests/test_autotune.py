"""The measured tuning (epr.autotune): which knobs it may choose, the cache (keying, invalidation,
corrupt and stale files, the off and remeasure modes), the plan's "measured" source, and one
real measurement on the device under test (its values are valid choices and render the same bits).
No test here depends on what a timing comes out as: the timings are fakes, except in the last,
which checks only that the chosen values are among the candidates."""

from __future__ import annotations

import dataclasses
import json
import random
from types import SimpleNamespace

import numpy as np
import pytest

from epr import autotune
from epr.config import RenderConfig
from epr.device import Capabilities, Features, kernel_dir
from epr.errors import DeviceError, InputError, InputNotice
from epr.plan import KernelPlan
from epr.renderer import measured_tuning
from epr.tuning import KNOBS, PER_DEVICE


def fake_caps(kind="cpu", max_wg=256, **changes):
    caps = Capabilities(name=f"fake {kind}", platform="fake platform", kind=kind, int64_atomics=True,
                        global_mem_bytes=1 << 30, max_alloc_bytes=1 << 28, max_work_group_size=max_wg,
                        compute_units=4, driver="1.0", vendor="fake vendor")
    return dataclasses.replace(caps, **changes)


def fake_device(caps=None):
    features = Features(compiler="clang 15", opencl_c=120, clang_math=True, clang_vectors=True, clang_cas=True,
                        ctz=True)
    return SimpleNamespace(caps=caps or fake_caps(), features=features)


@pytest.fixture
def tuning_on(tmp_path, monkeypatch, unforced):
    """Measuring on (the suite turns it off), the cache under tmp_path, no measurement remembered,
    configs without --epr-config's forced knobs (which would be the user's, never measured)."""
    monkeypatch.setenv("EPR_TUNING", "measure")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(autotune, "_measured", {})
    return tmp_path / "cache" / "epr" / "tuning"


def stub_measure(monkeypatch, values=None):
    """autotune.measure replaced: counts its calls, returns `values` (else every knob's last candidate)."""
    calls = []

    def measure(device, frame_ms=None, technique=None):
        calls.append(device)
        v = values or {n: autotune.candidates(n, device.caps)[-1] for n in autotune.measured_knobs(technique)}
        return autotune.Measurement(dict(v), {"measured_at": "now", "seconds": 0.0, "best_ms": {}})
    monkeypatch.setattr(autotune, "measure", measure)
    return calls


# ---- which knobs, which values ----

def test_only_per_device_same_bits_knobs_are_measured():
    assert set(autotune.MEASURED) == {"work_group", "raster_lanes", "splat_lanes"}
    for name in autotune.MEASURED:
        assert KNOBS[name].same_bits and KNOBS[name].default is PER_DEVICE, name
    # a knob that can change bits is never a measured one, per device or not
    assert not [n for n, k in KNOBS.items() if not k.same_bits and n in autotune.MEASURED]
    with pytest.raises(ValueError):
        autotune.candidates("direct_centers", fake_caps())


@pytest.mark.parametrize("kind,max_wg", [("cpu", 4096), ("gpu", 1024), ("gpu", 64), ("cpu", 16)])
def test_candidates_are_valid_values_default_first(kind, max_wg):
    caps = fake_caps(kind, max_wg)
    for name in autotune.MEASURED:
        cands = autotune.candidates(name, caps)
        assert cands[0] == KNOBS[name].default_on(caps)
        assert len(set(cands)) == len(cands) > 1
        for v in cands:
            assert KNOBS[name].validate(v) == v
        if name == "work_group":
            assert all(v <= max_wg for v in cands) and 0 in cands


def test_measure_only_ever_chooses_among_candidates():
    rng = random.Random(5)
    caps = fake_caps("gpu", 128)
    for _ in range(50):
        m = autotune.measure(fake_device(caps), frame_ms=lambda t, knobs: rng.uniform(1.0, 100.0))
        assert set(m.values) == set(autotune.MEASURED)
        for name, v in m.values.items():
            assert v in autotune.candidates(name, caps), (name, v)


def test_measure_keeps_the_default_unless_clearly_faster():
    caps = fake_caps("cpu", 256)  # defaults: work_group 64, lanes 8

    def frames(speedup):
        return lambda technique, knobs: 10.0 * (speedup if knobs["work_group"] == 128 else 1.0)
    slightly = autotune.measure(fake_device(caps), frame_ms=frames(1.0 - autotune.MARGIN / 2)).values
    assert slightly == {"work_group": 64, "raster_lanes": 8, "splat_lanes": 8}
    clearly = autotune.measure(fake_device(caps), frame_ms=frames(0.5)).values
    assert clearly == {"work_group": 128, "raster_lanes": 8, "splat_lanes": 8}

    def lanes1(technique, knobs):
        return 5.0 if knobs["raster_lanes"] == 1 else 10.0
    assert autotune.measure(fake_device(caps), frame_ms=lanes1).values["raster_lanes"] == 1


def test_a_failing_candidate_is_dropped_the_default_failing_fails():
    caps = fake_caps("gpu", 256)

    def big_groups_fail(technique, knobs):
        if knobs["work_group"] >= 128:
            raise DeviceError("INVALID_WORK_GROUP_SIZE")
        return 10.0 / (1 + knobs["work_group"] / 16)  # larger is faster, up to what runs
    assert autotune.measure(fake_device(caps), frame_ms=big_groups_fail).values["work_group"] == 64

    def default_fails(technique, knobs):
        if knobs["splat_lanes"] == KNOBS["splat_lanes"].default_on(caps):
            raise DeviceError("broken")
        return 1.0
    with pytest.raises(DeviceError):
        autotune.measure(fake_device(caps), frame_ms=default_fails)


# ---- the cache ----

def test_cache_is_keyed_on_device_vendor_driver_and_kernel_source(tuning_on, monkeypatch):
    caps = fake_caps()
    key = autotune.cache_key(caps)
    assert key["kernels"] == autotune.kernel_source_hash() and len(key["kernels"]) == 64
    path = autotune.cache_path(key)
    assert path.parent == tuning_on
    others = [dataclasses.replace(caps, name="other"), dataclasses.replace(caps, vendor="other"),
              dataclasses.replace(caps, driver="1.1"), dataclasses.replace(caps, platform="other")]
    paths = {autotune.cache_path(autotune.cache_key(c)) for c in others}
    assert path not in paths and len(paths) == len(others)
    rounds = autotune.ROUNDS
    monkeypatch.setattr(autotune, "ROUNDS", rounds + 1)
    assert autotune.cache_path(autotune.cache_key(caps)) != path  # another measurement
    monkeypatch.setattr(autotune, "ROUNDS", rounds)
    assert autotune.cache_path(autotune.cache_key(caps)) == path
    monkeypatch.setattr(autotune, "_source_hash", {kernel_dir(): "0" * 64})
    assert autotune.cache_path(autotune.cache_key(caps)) != path  # another kernel source


def test_measured_once_then_read_from_the_cache(tuning_on, monkeypatch):
    calls = stub_measure(monkeypatch)
    dev = fake_device()
    first = autotune.measured(dev)
    assert len(calls) == 1 and autotune.measured(dev) is first  # once per process
    files = list(tuning_on.glob("*.json"))
    assert len(files) == 1 and json.loads(files[0].read_text())["values"] == first.values
    monkeypatch.setattr(autotune, "_measured", {})  # a new process
    again = autotune.measured(dev)
    assert len(calls) == 1 and again.values == first.values and again.record["from_cache"]
    # another driver version is another key: measured again
    autotune.measured(fake_device(dataclasses.replace(dev.caps, driver="2.0")))
    assert len(calls) == 2 and len(list(tuning_on.glob("*.json"))) == 2


@pytest.mark.parametrize("content,words", [
    ("{not json", "not JSON"),
    ("[1, 2]", "format"),
    (json.dumps({"format": autotune.FORMAT + 1}), "format"),
    ("KEY", "another device"),
    ("VALUES", "stale"),
])
def test_a_corrupt_or_stale_cache_is_ignored_with_a_notice(tuning_on, monkeypatch, content, words):
    calls = stub_measure(monkeypatch)
    dev = fake_device()
    key = autotune.cache_key(dev.caps)
    path = autotune.cache_path(key)
    path.parent.mkdir(parents=True)
    good = {"format": autotune.FORMAT, "key": key, "values": {n: autotune.candidates(n, dev.caps)[0]
                                                             for n in autotune.MEASURED}}
    if content == "KEY":
        content = json.dumps({**good, "key": {**key, "kernels": "f" * 64}})
    elif content == "VALUES":  # a work group this device cannot take (the device changed under the name)
        content = json.dumps({**good, "values": {**good["values"], "work_group": 4096}})
    path.write_text(content)
    with pytest.warns(InputNotice, match=words):
        m = autotune.measured(dev)
    assert len(calls) == 1 and m is not None and not m.record.get("from_cache")
    assert json.loads(path.read_text())["values"] == m.values  # measured over


def test_an_unwritable_cache_is_a_notice(tuning_on, monkeypatch):
    stub_measure(monkeypatch)
    tuning_on.parent.mkdir(parents=True)
    tuning_on.write_text("a file where the directory should be")
    with pytest.warns(InputNotice, match="cannot be cached"):
        assert autotune.measured(fake_device()) is not None


def test_off_remeasure_and_a_bad_mode(tuning_on, monkeypatch):
    calls = stub_measure(monkeypatch)
    dev = fake_device()
    monkeypatch.setenv("EPR_TUNING", "off")
    assert autotune.measured(dev) is None and not calls and not tuning_on.exists()
    plan = KernelPlan.resolve(RenderConfig(technique="vir"), dev, measure=autotune.measured)
    assert {plan.sources[n] for n in autotune.MEASURED} == {"device"} and plan.describe()["measured"] is None
    monkeypatch.setenv("EPR_TUNING", "measure")
    autotune.measured(dev)
    monkeypatch.setenv("EPR_TUNING", "remeasure")
    monkeypatch.setattr(autotune, "_measured", {})
    autotune.measured(dev)
    assert len(calls) == 2  # the cache file was there, and measured over
    monkeypatch.setenv("EPR_TUNING", "sometimes")
    with pytest.raises(InputError, match="EPR_TUNING"):
        autotune.measured(dev)


def test_simulators_are_not_measured(tuning_on, monkeypatch):
    calls = stub_measure(monkeypatch)
    assert autotune.measured(fake_device(fake_caps("simulator"))) is None and not calls


def test_a_failed_measurement_is_a_notice_and_the_defaults(tuning_on, monkeypatch):
    def broken(device, frame_ms=None, technique=None):
        raise DeviceError("no luck")
    monkeypatch.setattr(autotune, "measure", broken)
    with pytest.warns(InputNotice, match="no luck"):
        assert autotune.measured(fake_device()) is None
    assert not tuning_on.exists()


# ---- the plan ----

def test_the_plan_reports_measured_values_and_the_user_wins(tuning_on, monkeypatch):
    dev = fake_device(fake_caps("cpu", 256))
    values = {"work_group": 128, "raster_lanes": 1, "splat_lanes": 1}
    calls = stub_measure(monkeypatch, values)
    plan = KernelPlan.resolve(RenderConfig(technique="vir"), dev, measure=autotune.measured)
    for name, v in values.items():
        assert plan.values[name] == v and plan.sources[name] == "measured"
    d = plan.describe()
    assert d["knobs"]["work_group"] == {"value": 128, "source": "measured"} and d["measured"]["cache"]
    assert plan.sources["direct_centers"] == "device"  # not same bits: never measured
    mine = KernelPlan.resolve(RenderConfig(technique="vir", work_group=32), dev, measure=autotune.measured)
    assert mine.sources["work_group"] == "user" and mine.values["work_group"] == 32
    assert mine.sources["raster_lanes"] == "measured"
    monkeypatch.setattr(autotune, "_measured", {})
    all_mine = KernelPlan.resolve(RenderConfig(technique="vir", work_group=32, raster_lanes=8, splat_lanes=8), dev,
                                  measure=autotune.measured)
    assert len(calls) == 1 and all_mine.describe()["measured"] is None  # nothing left to measure: not looked up


# ---- one real measurement ----

def test_a_real_measurement_chooses_valid_values_that_render_the_same_bits(device, tuning_on, monkeypatch):
    if device.caps.simulator:
        pytest.skip("simulators are not measured")
    monkeypatch.setattr(autotune, "ROUNDS", 1)  # the mechanism, not a good choice: keep it short
    monkeypatch.setenv("EPR_TUNING_BUDGET", "unlimited")  # every knob timed, however slow the compiles
    monkeypatch.setattr(autotune, "WORK_GROUPS", (0, 32))
    m = measured_tuning(device)
    assert m is not None and m.record["seconds"] > 0
    for name, v in m.values.items():
        assert v in autotune.candidates(name, device.caps), (name, v)
        assert set(m.record["best_ms"][name]) <= {str(c) for c in autotune.candidates(name, device.caps)}
    assert autotune.cache_path(autotune.cache_key(device.caps)).is_file()
    import epr
    scene = epr.load_scene("breakfast", **autotune.SCENE)
    measured = epr.Renderer(scene, "vir", cube_res=16, device=device, lod=False)
    assert {measured.plan.sources[n] for n in autotune.MEASURED} == {"measured"}
    defaults = {n: KNOBS[n].default_on(device.caps) for n in autotune.MEASURED}
    default = epr.Renderer(scene, "vir", cube_res=16, device=device, lod=False, **defaults)
    a, b = measured.render(0), default.render(0)
    assert a.stats["plan"]["measured"]["cache"] and a.stats["plan"]["knobs"]["splat_lanes"]["source"] == "measured"
    assert np.array_equal(a.image.view(np.uint32), b.image.view(np.uint32))
    for x, y in zip(a.cubemaps, b.cubemaps):
        assert np.array_equal(x, y)


def test_pocl_cpu_is_not_measured_at_the_driver_work_group():
    """The plan replaces work_group=0 on PoCL's CPU driver (a device problem): a measurement there
    does not time it (it would time the replacement twice); elsewhere the driver's choice is tried."""
    pocl = fake_caps(platform="Portable Computing Language")
    assert 0 not in autotune.candidates("work_group", pocl)
    assert 0 in autotune.candidates("work_group", fake_caps())


# ---- the work group's walk (autotune._climb) ----

def groups_timed(caps, ms_of_group):
    """The measurement's values and the work-group sizes it ran frames of (lanes at their defaults)."""
    seen = []

    def frame_ms(technique, knobs):
        seen.append(knobs["work_group"])
        return ms_of_group(knobs["work_group"])
    m = autotune.measure(fake_device(caps), frame_ms=frame_ms)
    return m, set(seen)


POCL = dict(platform="Portable Computing Language")  # no work group 0 (a device problem there)


def test_the_walk_skips_sizes_beyond_a_slower_neighbour():
    caps = fake_caps("cpu", 256, **POCL)
    assert autotune.candidates("work_group", caps) == (64, 32, 128, 256)
    m, seen = groups_timed(caps, lambda wg: {32: 12.0, 64: 10.0, 128: 11.0, 256: 5.0}[wg])
    # 256 would have been the fastest: the walk trades finding a second minimum for not compiling it
    assert seen == {32, 64, 128} and m.values["work_group"] == 64
    assert set(m.record["best_ms"]["work_group"]) == {"32", "64", "128"}


@pytest.mark.parametrize("best", [32, 128, 256])
def test_the_walk_goes_outwards_while_the_edge_is_fastest(best):
    caps = fake_caps("cpu", 256, **POCL)
    ladder = [32, 64, 128, 256]
    m, seen = groups_timed(caps, lambda wg: 10.0 * (1 + abs(ladder.index(wg) - ladder.index(best))))
    assert m.values["work_group"] == best
    want = {32, 64, 128} | ({256} if best >= 128 else set())
    assert seen == want


def test_the_walk_finds_what_timing_every_size_finds_on_one_valley():
    """On costs with one minimum along the ladder (any shape either side), the walk's choice is the
    one of timing every candidate, by choose's own rule; with 0 off the ladder timed as well."""
    rng = random.Random(11)
    for kind, max_wg, extra in (("cpu", 256, POCL), ("cpu", 256, {}), ("gpu", 1024, {}), ("gpu", 128, {})):
        caps = fake_caps(kind, max_wg, **extra)
        cands = autotune.candidates("work_group", caps)
        ladder = sorted(v for v in cands if v > 0)
        for _ in range(40):
            low = rng.randrange(len(ladder))
            ms = {ladder[low]: 10.0}
            for step in (-1, 1):  # strictly rising away from the valley's floor, each side its own slope
                k, level = low + step, 10.0
                while 0 <= k < len(ladder):
                    level += rng.uniform(0.5, 5.0)
                    ms[ladder[k]] = level
                    k += step
            ms[0] = rng.uniform(5.0, 30.0)
            m, seen = groups_timed(caps, ms.__getitem__)
            default = KNOBS["work_group"].default_on(caps)
            assert m.values["work_group"] == autotune.choose({v: ms[v] for v in cands}, default), (caps.kind, ms)
            assert default in seen and (0 in seen) == (0 in cands)


def test_the_walk_stops_at_a_size_the_device_cannot_run():
    caps = fake_caps("cpu", 256, **POCL)

    def frame_ms(wg):
        if wg == 256:
            raise DeviceError("CL_OUT_OF_RESOURCES")
        return {32: 12.0, 64: 10.0, 128: 4.0}[wg]
    m, seen = groups_timed(caps, frame_ms)
    assert m.values["work_group"] == 128 and seen == {32, 64, 128, 256}
    assert "256" not in m.record["best_ms"]["work_group"]


# ---- a measurement for one technique ----

def test_a_technique_is_measured_on_its_own_frames_for_the_knobs_it_reads():
    """measure(technique=t) times only the knobs t's kernels read (MVR splats nothing), every frame
    one of t's own: a first `epr render` (MVR) compiles no point program; with no technique, every
    knob on the technique TIMED_ON names (what `epr devices --plan` and the Embree references ask)."""
    caps = fake_caps("cpu", 256)
    for technique in autotune.KNOBS_OF:
        seen = []

        def frame_ms(t, knobs):
            seen.append(t)
            return 10.0
        m = autotune.measure(fake_device(caps), frame_ms=frame_ms, technique=technique)
        assert set(m.values) == set(autotune.measured_knobs(technique)) == set(autotune.KNOBS_OF[technique])
        assert set(seen) == {technique} and m.record["technique"] == technique
    assert "splat_lanes" not in autotune.measured_knobs("mvr")
    seen = []
    autotune.measure(fake_device(caps), frame_ms=lambda t, knobs: seen.append(t) or 10.0)
    assert set(seen) == {"mvr", "vir"}
    with pytest.raises(ValueError):
        autotune.measured_knobs("raytrace")


def test_each_technique_has_its_own_cache_and_the_plan_asks_for_its_own(tuning_on, monkeypatch):
    dev = fake_device(fake_caps("cpu", 256))
    keys = {json.dumps(autotune.cache_key(dev.caps, t), sort_keys=True) for t in (None, *autotune.KNOBS_OF)}
    assert len({autotune.cache_path(json.loads(k)) for k in keys}) == 4
    asked = []

    def measure(device, technique=None):
        asked.append(technique)
        return autotune.measured(device, None, technique)
    stub_measure(monkeypatch, None)
    mvr = KernelPlan.resolve(RenderConfig(technique="mvr"), dev, measure=measure)
    assert asked == ["mvr"]
    assert mvr.sources["raster_lanes"] == mvr.sources["work_group"] == "measured"
    assert mvr.sources["splat_lanes"] == "device"  # MVR's measurement does not time it
    assert KernelPlan.resolve(RenderConfig(technique="epr"), dev, measure=measure).sources["splat_lanes"] == "measured"
    KernelPlan.resolve(RenderConfig(technique="raytrace"), dev, measure=measure)
    assert asked == ["mvr", "epr", None]  # the Embree reference: the every-technique measurement
    # a technique whose knobs the user all set asks nothing
    KernelPlan.resolve(RenderConfig(technique="mvr", raster_lanes=8, work_group=64), dev, measure=measure)
    assert asked == ["mvr", "epr", None]
    assert {p.name for p in tuning_on.iterdir()} == {autotune.cache_path(autotune.cache_key(dev.caps, t)).name
                                                     for t in ("mvr", "epr", None)}
