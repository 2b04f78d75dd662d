"""Device ms per kernel of one technique on Table 1's frames, PoCL and Intel's CPU runtime interleaved in one process
(the order alternated each frame), median of 10 frames after 2. Usage (from the root):
OCL_ICD_FILENAMES=$PWD/.venv/lib/libintelocl.so python bench/out/portability/kernel_ms_interleaved.py epr|vir|mvr"""
import os, sys, collections, statistics as st
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
os.environ["EPR_TUNING"] = "off"
from epr_bench import common as bc
from epr.device import open_device
from epr import device as D
rec = []
orig = D.Device.launch
def launch(self, kernel, *a, **k):
    ev = orig(self, kernel, *a, **k); rec.append((kernel.function_name, ev)); return ev
D.Device.launch = launch
tech = sys.argv[1] if len(sys.argv) > 1 else "epr"
scene = bc.breakfast(20, 0.1, (512, 288), 12)
rs = {n: bc.renderer(scene, tech, open_device(spec), (512, 288), **bc.paper_knobs()) for n, spec in (("pocl", "Portable Computing Language"), ("intel", "Intel(R) OpenCL"))}
agg = {n: collections.defaultdict(list) for n in rs}
for fi in range(12):
    order = list(rs) if fi % 2 else list(rs)[::-1]
    for n in order:
        rec.clear(); f = rs[n].render(fi, read_cubemaps=False)
        if fi < 2: continue
        d = collections.defaultdict(float)
        for k, ev in rec:
            ev.wait(); d[k] += (ev.profile.end - ev.profile.start) * 1e-6
        for k, v in d.items(): agg[n][k].append(v)
        agg[n]["_total"].append(f.stats["total_ms"])
keys = sorted(agg["pocl"], key=lambda k: -st.median(agg["pocl"][k]))
for k in keys:
    p, i = st.median(agg["pocl"][k]), st.median(agg["intel"].get(k, [0]))
    print(f"{k:24s} pocl {p:8.2f}  intel {i:8.2f}  ratio {i / p if p else 0:5.2f}")
