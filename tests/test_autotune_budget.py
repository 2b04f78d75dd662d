"""The measured tuning's time budget (epr.autotune, EPR_TUNING_BUDGET): candidates timed in order of
expected gain until the budget is spent, what was not timed kept at the device default and said
(never reported as measured), an overrun recorded, a partial measurement cached under the same
per-device, per-driver, per-technique key; and the work group's candidates launched by the dominant
kernels only (renderer.TuningFrames). The clock is a fake one: a frame "costs" what the test says."""

from __future__ import annotations

import json
import math

import pytest

from epr import autotune
from epr.config import RenderConfig
from epr.errors import InputError
from epr.plan import KernelPlan
from epr.tuning import KNOBS
from test_autotune import fake_caps, fake_device, tuning_on  # noqa: F401 (a fixture)


# PoCL's CPU driver: defaults work_group 64, lanes 8; its work-group ladder 32, 64, 128, 256 (no 0)
POCL = fake_caps("cpu", 256, platform="Portable Computing Language")


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def costed_frames(clock, build_s, frame_ms=10.0, defaults_build_s=20.0):
    """frame_ms(technique, knobs) whose first frame of each knob set advances `clock` by `build_s`
    (a function of the knobs) or, at the device defaults, `defaults_build_s`; later frames by 10 ms."""
    seen, calls = set(), []

    def frame(technique, knobs):
        key = (technique, tuple(sorted(knobs.items())))
        first = key not in seen
        seen.add(key)
        calls.append((technique, dict(knobs), first))
        at_defaults = all(knobs[n] == KNOBS[n].default_on(fake_caps("cpu", 256)) for n in knobs)
        clock.now += (defaults_build_s if at_defaults else build_s(knobs)) if first else 0.01
        return frame_ms
    frame.calls = calls
    return frame


@pytest.fixture
def clock(monkeypatch):
    c = FakeClock()
    monkeypatch.setattr(autotune, "_clock", c)
    return c


def untimed_starts(calls):
    """The knob sets whose first (building) frame ran, other than the defaults."""
    caps = fake_caps("cpu", 256)
    return [k for t, k, first in calls if first and any(k[n] != KNOBS[n].default_on(caps) for n in k)]


def test_the_budget_stops_the_walk_and_says_what_was_not_timed(clock):
    dev = fake_device(POCL)
    frames = costed_frames(clock, lambda knobs: 1.0)
    m = autotune.measure(dev, frames, technique="vir", budget_s=2.5)
    r = m.record
    # the defaults' 20 s build is not the budget's; two 1 s candidates fit in 2.5 s, a third would not
    assert r["defaults_s"] == pytest.approx(20.0, abs=0.1) and r["budget_s"] == 2.5
    assert len(untimed_starts(frames.calls)) == 2
    assert r["spent_s"] <= 2.5 and r["over_budget_s"] is None
    # VIR's order: splat_lanes (timed: measured), then the work group (32 timed, 128 refused)
    assert m.values["splat_lanes"] == 8 and m.values["work_group"] == 64
    assert r["not_timed"] == {"work_group": [128], "raster_lanes": [1]}
    assert "raster_lanes" not in m.values  # no candidate of it timed: not a measured value
    assert set(r["best_ms"]) == {"splat_lanes", "work_group"} and set(r["best_ms"]["work_group"]) == {"64", "32"}


def test_an_untimed_knob_is_never_reported_as_measured(clock, tuning_on, monkeypatch):
    dev = fake_device(POCL)
    monkeypatch.setenv("EPR_TUNING_BUDGET", "0")
    frames = costed_frames(clock, lambda knobs: 1.0)
    m = autotune.measured(dev, frames, "epr")
    assert m.values == {} and untimed_starts(frames.calls) == []
    assert set(m.record["not_timed"]) == set(autotune.measured_knobs("epr"))
    plan = KernelPlan.resolve(RenderConfig(technique="epr"), dev, measure=lambda d, technique: m)
    assert {plan.sources[n] for n in autotune.measured_knobs("epr")} == {"device"}
    said = plan.describe()["measured"]  # nothing measured, and the stats say why
    assert said["not_timed"] == m.record["not_timed"] and said["budget_s"] == 0
    # one knob timed, the rest not: only that one is "measured", the stats list the others
    monkeypatch.setattr(autotune, "_measured", {})
    monkeypatch.setenv("EPR_TUNING", "remeasure")
    monkeypatch.setenv("EPR_TUNING_BUDGET", "1.5")
    part = autotune.measured(dev, costed_frames(clock, lambda knobs: 1.0), "epr")
    plan = KernelPlan.resolve(RenderConfig(technique="epr"), dev, measure=lambda d, technique: part)
    assert set(part.values) == {"work_group"}  # EPR's first knob; 32 timed, then the budget was spent
    assert plan.sources["work_group"] == "measured"
    assert plan.sources["raster_lanes"] == plan.sources["splat_lanes"] == "device"
    said = plan.describe()["measured"]
    assert said["not_timed"] == {"work_group": [128], "raster_lanes": [1], "splat_lanes": [1]}
    assert said["budget_s"] == 1.5 and said["spent_s"] <= 1.5


def test_an_overrun_is_recorded_not_silent(clock, caplog):
    dev = fake_device(POCL)
    # the rasterizer's lanes cost 0.5 s, the first work group 6 s (more than anything before it)
    frames = costed_frames(clock, lambda knobs: 6.0 if knobs["work_group"] != 64 else 0.5)
    with caplog.at_level("WARNING", logger="epr.autotune"):
        m = autotune.measure(dev, frames, technique="mvr", budget_s=2.0)
    r = m.record
    assert r["spent_s"] > r["budget_s"]
    assert r["over_budget_s"] == pytest.approx(r["spent_s"] - 2.0, abs=0.02) and r["over_budget_s"] > 3
    assert any("overran its budget" in rec.getMessage() for rec in caplog.records)
    assert r["not_timed"] == {"work_group": [128]}  # after the overrun nothing more was started
    assert autotune.Measurement(m.values, r).describe()["over_budget_s"] == r["over_budget_s"]


def test_unlimited_times_every_candidate(clock, monkeypatch):
    monkeypatch.setenv("EPR_TUNING_BUDGET", "unlimited")
    assert autotune.budget() == math.inf
    m = autotune.measure(fake_device(fake_caps("cpu", 256)), costed_frames(clock, lambda knobs: 100.0), "epr")
    assert m.record["not_timed"] == {} and set(m.values) == set(autotune.measured_knobs("epr"))
    assert m.record["budget_s"] is None and m.record["over_budget_s"] is None


@pytest.mark.parametrize("text", ["-1", "soon", "nan", "inf5"])
def test_a_bad_budget_is_an_input_error(monkeypatch, text):
    monkeypatch.setenv("EPR_TUNING_BUDGET", text)
    with pytest.raises(InputError, match="EPR_TUNING_BUDGET"):
        autotune.budget()


def test_a_partial_measurement_is_cached_per_device_driver_and_technique(clock, tuning_on, monkeypatch):
    dev = fake_device(POCL)
    monkeypatch.setenv("EPR_TUNING_BUDGET", "1.5")
    part = autotune.measured(dev, costed_frames(clock, lambda knobs: 1.0), "vir")
    path = autotune.cache_path(autotune.cache_key(dev.caps, "vir"))
    data = json.loads(path.read_text())
    assert data["key"]["technique"] == "vir" and data["key"]["driver"] == dev.caps.driver
    assert data["key"]["device"] == dev.caps.name and data["key"]["vendor"] == dev.caps.vendor
    assert data["not_timed"] == part.record["not_timed"] != {}
    monkeypatch.setattr(autotune, "_measured", {})  # a new process reads it back as it was
    again = autotune.measured(dev, None, "vir")
    assert again.record["from_cache"] and again.values == part.values
    assert again.describe()["not_timed"] == part.record["not_timed"]
    # another driver or technique is another file, measured for itself
    other = [autotune.cache_path(autotune.cache_key(fake_caps("cpu", 256, driver="9.9"), "vir")),
             autotune.cache_path(autotune.cache_key(dev.caps, "epr")), autotune.cache_path(autotune.cache_key(dev.caps))]
    assert len({path, *other}) == 4
    # a file missing a knob it does not say was untimed is stale: measured again, with a notice
    data["not_timed"] = {}
    path.write_text(json.dumps(data))
    monkeypatch.setattr(autotune, "_measured", {})
    with pytest.warns(Warning, match="does not say they were not timed"):
        autotune.measured(dev, costed_frames(clock, lambda knobs: 1.0), "vir")


@pytest.mark.opencl
def test_a_candidate_work_group_is_launched_by_the_dominant_kernels_only(device, monkeypatch):
    if device.caps.simulator:
        pytest.skip("simulators are not measured")
    from epr.device import Device
    from epr.renderer import TuningFrames
    launched = []
    real = Device.launch

    def spy(self, kernel, items, /, *args, local_size=None, **kw):
        size = self.local_size_of(kernel.function_name, local_size) if self.local_size_of else local_size
        launched.append((kernel.function_name, size))
        return real(self, kernel, items, *args, local_size=local_size, **kw)
    monkeypatch.setattr(Device, "launch", spy)
    frames = TuningFrames(device)
    caps = device.caps
    knobs = {n: KNOBS[n].default_on(caps) for n in autotune.MEASURED}
    default = KernelPlan.resolve(RenderConfig(technique="mvr"), device).values["work_group"]
    other = 32 if default != 32 else 64
    frames("mvr", {**knobs, "work_group": other})
    sizes = {}
    for name, size in launched:
        sizes.setdefault(name, set()).add(size)
    assert sizes["raster_color"] == {other} and sizes["raster_id"] == {other}
    rest = {n: s for n, s in sizes.items() if n not in ("raster_color", "raster_id")}
    assert rest and all(s <= {default, None, 0} or other not in s for s in rest.values()), rest
    assert frames.work_group_timed_on["mvr"] == ["raster_color", "raster_id"]
    assert device.local_size_of is None  # restored after the frame
