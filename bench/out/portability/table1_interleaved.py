"""Table 1's frame on PoCL and Intel's CPU runtime in one process, interleaved frame by frame.

Per timed frame of the Table 1 sequence (breakfast room, 20 reflectors, size 0.1, eye 512x288,
adaptive cube maps max 512) every (technique, device) renders it, the order rotated each frame;
device ms (profiling events) per technique and device, medians; per kernel, the device ms summed
over a frame's launches (medians); and whether the two devices' images and cube maps are the same
bits on every frame. Run with both runtimes registered:
  OCL_ICD_FILENAMES=$PWD/.venv/lib/libintelocl.so python bench/out/portability/table1_interleaved.py OUT.json [FRAMES]
"""
import collections
import json
import os
import statistics
import subprocess
import sys
import time

os.environ.setdefault("EPR_TUNING", "off")  # the registry's per-device defaults on both: one plan each, unmeasured
import numpy as np

import epr.device as D
from epr_bench import common as bc

out, n = sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 5
DEVICES = {"pocl": "portable computing language", "intel": "Intel(R) OpenCL"}
scene = bc.breakfast(20, 0.1, (512, 288), frames=n + 1)
devs = {k: D.open_device(spec) for k, spec in DEVICES.items()}
rs = {(t, k): bc.renderer(scene, t, devs[k], (512, 288), **bc.paper_knobs()) for t in bc.TECHS for k in devs}
launches = []
_launch = D.Device.launch


def launch(self, kernel, *args, **named):
    ev = _launch(self, kernel, *args, **named)
    launches.append((kernel.function_name, ev))
    return ev


D.Device.launch = launch
frames = bc.frame_indices(scene.animation.frames, 1, n)
ms = collections.defaultdict(list)
kernel_ms = collections.defaultdict(lambda: collections.defaultdict(list))
same = collections.defaultdict(list)
started = time.time()
for i, fi in enumerate(frames):
    order = [(t, k) for t in bc.TECHS for k in devs]
    order = order[i % len(order):] + order[:i % len(order)]
    got = {}
    for key in order:
        launches.clear()
        got[key] = rs[key].render(fi, read_cubemaps=True)
        per = collections.Counter()
        for name, ev in launches:
            ev.wait()
            per[name] += (ev.profile.end - ev.profile.start) * 1e-6
        if i:
            ms[key].append(got[key].stats["total_ms"])
            for name, v in per.items():
                kernel_ms[key][name].append(v)
    for t in bc.TECHS:
        a, b = got[(t, "pocl")], got[(t, "intel")]
        same[t].append(bool(np.array_equal(a.image.view(np.uint32), b.image.view(np.uint32))
                            and all(np.array_equal(x, y) for x, y in zip(a.cubemaps, b.cubemaps))))
doc = {"command": " ".join(sys.argv), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(started)),
       "seconds": round(time.time() - started, 1), "frames_timed": n, "frames": frames,
       "load_at_end": os.getloadavg()[0],
       "git": subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip(),
       "dirty": bool(subprocess.run(["git", "status", "--porcelain", "kernels"], capture_output=True, text=True).stdout),
       "devices": {k: d.caps.describe() + " " + d.features.describe() for k, d in devs.items()},
       "median_ms": {f"{t}/{k}": round(statistics.median(v), 2) for (t, k), v in ms.items()},
       "intel_over_pocl": {t: round(statistics.median(ms[(t, "intel")]) / statistics.median(ms[(t, "pocl")]), 3)
                           for t in bc.TECHS},
       "kernel_median_ms": {f"{t}/{k}": {name: round(statistics.median(v), 2) for name, v in sorted(
           d.items(), key=lambda kv: -statistics.median(kv[1]))} for (t, k), d in kernel_ms.items()},
       "same_bits_every_frame": {t: all(v) for t, v in same.items()}}
with open(out, "w") as f:
    json.dump(doc, f, indent=1)
print(json.dumps({k: doc[k] for k in ("date", "seconds", "median_ms", "intel_over_pocl", "same_bits_every_frame")}))
