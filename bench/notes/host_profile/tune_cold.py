"""How long the measured tuning (autotune.measure) takes on the default device, and where: the wall
time of every frame it asks for (knob, value, round; round 0 builds the kernels and, on PoCL,
compiles each kernel's work-group function for the launch's group size). Cold or warm is the
caller's: run it with a fresh XDG_CACHE_HOME and POCL_CACHE_DIR for cold.
Run from the repository root: .venv/bin/python bench/notes/host_profile/tune_cold.py [TECHNIQUE|all [OUT.json]]
(TECHNIQUE: the measurement a first `epr render -t TECHNIQUE` makes; all, the default: every technique's)"""
import collections, json, os, sys, time
from epr import autotune
from epr.device import default_device
from epr.renderer import TuningFrames

t0 = time.perf_counter()
dev = default_device(None)
t_dev = time.perf_counter() - t0
frames = TuningFrames(dev)
calls = []


technique = sys.argv[1] if len(sys.argv) > 1 and sys.argv[1] != "all" else None


def frame_ms(technique, knobs):
    t = time.perf_counter()
    try:
        return frames(technique, knobs)
    finally:
        calls.append({"technique": technique, "knobs": dict(knobs), "wall_s": time.perf_counter() - t})


t0 = time.perf_counter()
frame_ms.work_group_timed_on = frames.work_group_timed_on
m = autotune.measure(dev, frame_ms, technique=technique)
total = time.perf_counter() - t0
print(f"{dev.caps.name}: measured {m.values} in {total:.1f} s (device set-up {t_dev:.1f} s), {len(calls)} frames, "
      f"load {os.getloadavg()[0]:.2f}")
by = collections.defaultdict(list)
for c in calls:
    by[(c["technique"], json.dumps(c["knobs"], sort_keys=True))].append(c["wall_s"])
for (t, k), ws in by.items():
    print(f"  {t} {k}: first {ws[0]:.2f} s, then " + " ".join(f"{w * 1e3:.0f}" for w in ws[1:]) + " ms")
print("best ms:", json.dumps(m.record["best_ms"]))
print("budget:", {k: m.record.get(k) for k in ("budget_s", "spent_s", "defaults_s", "over_budget_s", "not_timed",
                                              "work_group_timed_on")})
if len(sys.argv) > 2:
    json.dump({"seconds": total, "values": m.values, "record": m.record, "calls": calls}, open(sys.argv[2], "w"), indent=1)
