"""Table 1's frame on one device under two plans, interleaved frame by frame: the measured tuning's values
against the registry's device defaults (device ms, medians). Does a choice measured on the small
built-in scene hold on the real frame?
  python bench/out/portability/measured_vs_defaults.py DEVICE FRAMES '{"work_group": 0, ...}'"""
import json
import os
import statistics
import sys

os.environ["EPR_TUNING"] = "off"  # both plans set every measured knob explicitly
from epr import autotune
from epr.device import open_device
from epr.tuning import KNOBS
from epr_bench import common as bc

dev = open_device(sys.argv[1])
n = int(sys.argv[2])
measured = json.loads(sys.argv[3])
defaults = {k: KNOBS[k].default_on(dev.caps) for k in autotune.MEASURED}
scene = bc.breakfast(20, 0.1, (512, 288), frames=n + 1)
plans = {"measured": measured, "defaults": defaults}
rs = {(t, p): bc.renderer(scene, t, dev, (512, 288), **bc.paper_knobs(), **knobs)
      for t in bc.TECHS for p, knobs in plans.items()}
frames = bc.frame_indices(scene.animation.frames, 1, n)
ms = {k: [] for k in rs}
for i, fi in enumerate(frames):
    keys = list(rs)
    for key in keys[i % len(keys):] + keys[:i % len(keys)]:
        st = rs[key].render(fi, read_cubemaps=False).stats
        if i:
            ms[key].append(st["total_ms"])
med = {f"{t}/{p}": round(statistics.median(v), 1) for (t, p), v in ms.items()}
print(json.dumps({"device": dev.caps.name, "measured": measured, "defaults": defaults, "median_ms": med,
                  "measured_over_defaults": {t: round(statistics.median(ms[(t, "measured")])
                                                  / statistics.median(ms[(t, "defaults")]), 3) for t in bc.TECHS},
                  "load": os.getloadavg()[0]}))
