"""Median device ms of 12 of Table 1's frames (after 2) for one technique on one device, in a process of its own.
Usage (from the root): [OCL_ICD_FILENAMES=$PWD/.venv/lib/libintelocl.so] python bench/out/portability/one_process.py DEVICE_SPEC TECHNIQUE"""
import os, sys, statistics as st
os.environ["EPR_TUNING"] = "off"
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
from epr_bench import common as bc
from epr.device import open_device
spec, tech = sys.argv[1], sys.argv[2]
scene = bc.breakfast(20, 0.1, (512, 288), 12)
r = bc.renderer(scene, tech, open_device(spec), (512, 288), **bc.paper_knobs())
for fi in range(2): r.render(fi, read_cubemaps=False)
d = [r.render(fi, read_cubemaps=False).stats["total_ms"] for fi in range(2, 14)]
print(f"{spec[:12]:12s} {tech}: median {st.median(d):.1f} ms device (12 frames), load {os.getloadavg()[0]:.1f}")
