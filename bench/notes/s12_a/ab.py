"""Techniques (and kernel variants) interleaved frame by frame in one process: device ms per kernel
(medians after 2 warm-up frames), and whether each EPR variant's image and atlas equal the first's.

usage: ab.py closeup|table1 TECHS SIZE FRAMES, TECHS comma-separated, each a technique with
optional extra -D macros for its point kernels after a colon (epr:NAME=1+OTHER); EPR_DEV picks the
device, WT the worktree whose bench/ is imported."""
import sys, os, collections, statistics as st, time
from views import view_scene
import numpy as np
from epr_bench import common as bc
from epr import device as D
rec = []
orig = D.Device.launch
def launch(self, kernel, *a, **k):
    ev = orig(self, kernel, *a, **k); rec.append((kernel.function_name, ev)); return ev
D.Device.launch = launch
view = sys.argv[1]; techs = sys.argv[2].split(",")
size = float(sys.argv[3]) if len(sys.argv) > 3 else 0.1
nfr = int(sys.argv[4]) if len(sys.argv) > 4 else 8
dev = os.environ.get("EPR_DEV")
scene, res = view_scene(view, size)
rs = {}
for t in techs:
    name, _, extra = t.partition(":")
    r = bc.renderer(scene, name, dev, res, **bc.paper_knobs())
    T = r.technique
    if extra:
        def _k(stage, options, T=T, extra=extra, orig=type(T)._kernel):
            return orig(T, stage, tuple(options) + tuple("-D" + e for e in extra.split("+")))
        T._kernel = _k
    rs[t] = r
agg = {t: collections.defaultdict(list) for t in techs}
stats = {}
same = []
for fi in range(nfr):
    outs = {}
    for t, r in rs.items():
        rec.clear(); f = r.render(fi, read_cubemaps=False)
        outs[t] = (np.array(f.image, copy=True), f.device_cubemaps.words.get() if "epr" in t else None)
        if fi < 2: continue
        d = collections.defaultdict(float)
        for n, ev in rec:
            ev.wait(); d[n] += (ev.profile.end - ev.profile.start) * 1e-6
        for n, v in d.items(): agg[t][n].append(v)
        agg[t]["_total"].append(f.stats["total_ms"]); agg[t]["_wall"].append(f.stats["wall_ms"])
        stats[t] = {k: f.stats.get(k) for k in ("points", "texels_direct", "triangles_sampled", "capped_triangles")}
    base = techs[0]
    if base.startswith("epr"):
        a = outs[base]
        same.append([bool(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])) for u, b in outs.items() if u != base and u.startswith("epr")])
for t in techs:
    print(t, "median of", len(agg[t]["_total"]), {n: round(st.median(v), 2) for n, v in sorted(agg[t].items(), key=lambda x: -st.median(x[1]))})
    print("  ", stats.get(t), flush=True)
if same: print("identical to the first per frame:", same)
tot = {t: st.median(agg[t]["_total"]) for t in techs}
for t in techs:
    for u in techs:
        if t.startswith("epr") and not u.startswith("epr"):
            print(f"{u}/{t} total ratio: {tot[u]/tot[t]:.2f}")
