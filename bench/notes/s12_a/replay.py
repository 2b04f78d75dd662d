"""Replay one frame's count_points launch, interleaving kernel variants (extra -D options), with
the atlas and counters reset before each launch; reports device ms and the process's CPU ms per
launch (steadier than wall time on a loaded machine), and which output buffers differ from the
first variant's.

usage: replay.py closeup|table1 VARIANTS SIZE REPS [FRAME], VARIANTS comma-separated "-D" sets
(NAME=1+OTHER; empty: as built)."""
import sys, os, statistics as st
from views import view_scene
import numpy as np, pyopencl as cl, resource
def cpu():
    u = resource.getrusage(resource.RUSAGE_SELF); return (u.ru_utime + u.ru_stime) * 1e3
from epr_bench import common as bc
from epr import device as D
view = sys.argv[1]; variants = sys.argv[2].split(","); size = float(sys.argv[3]); reps = int(sys.argv[4])
frame = int(sys.argv[5]) if len(sys.argv) > 5 else 2
devname = os.environ.get("EPR_DEV")
scene, res = view_scene(view, size)
cap = {}
orig = D.Device.launch
def launch(self, kernel, n, *a, **k):
    if kernel.function_name.endswith("count_points") and "k" not in cap:
        q = self.queue
        atlas = k["atlas"]
        snap = cl.Buffer(self.ctx, cl.mem_flags.READ_WRITE, atlas.size)
        cl.enqueue_copy(q, snap, atlas)
        cap.update(k=kernel, n=n, args=dict(k), snap=snap)
    return orig(self, kernel, n, *a, **k)
D.Device.launch = launch
r = bc.renderer(scene, "epr", devname, res, **bc.paper_knobs())
for fi in range(frame + 1):
    cap.clear(); f = r.render(fi, read_cubemaps=False)
print("device:", r.device.caps.name, "stats:", {k: f.stats.get(k) for k in ("points", "texels_direct", "triangles_sampled")})
T = r.technique; dev = r.device; q = dev.queue
prog, name = T.plan.point_program(), cap["k"].function_name
base_opts = tuple(T.plan.options("points", 1))
kern = {v: dev.kernel(prog, name, base_opts + tuple("-D" + e for e in v.split("+") if e)) for v in variants}
args = cap["args"]; ls = args.pop("local_size", None)
outs_names = ["counts", "spacing", "reach", "counters", "atlas", "capped_list"]
times = {v: [] for v in variants}; cput = {v: [] for v in variants}; ref = None; same = {v: True for v in variants}
for rep in range(reps):
    for v in variants:
        cl.enqueue_copy(q, args["atlas"], cap["snap"])
        cl.enqueue_fill_buffer(q, args["counters"], np.uint32(0), 0, 8)
        q.finish(); c0 = cpu()
        ev = orig(dev, kern[v], cap["n"], **args, local_size=ls); ev.wait()
        cput[v].append(cpu() - c0)
        times[v].append((ev.profile.end - ev.profile.start) * 1e-6)
        if rep == 0:
            o = {}
            for nm in ("counts", "spacing", "reach", "atlas"):
                b = args[nm]; a = np.empty(b.size // 4, np.uint32); cl.enqueue_copy(q, a, b); o[nm] = a
            c = np.empty(2, np.uint32); cl.enqueue_copy(q, c, args["counters"]); o["counters"] = c
            if ref is None: ref = o
            same[v] = [k for k in o if not np.array_equal(ref[k], o[k])] or True
b0 = st.median(times[variants[0]]); c0 = st.median(cput[variants[0]])
for v in variants:
    print(f"{v or 'base'}: median {st.median(times[v]):.2f} ms min {min(times[v]):.2f} (x{st.median(times[v])/b0:.2f}) of {reps}; cpu ms median {st.median(cput[v]):.1f} (x{st.median(cput[v])/c0:.2f}); outputs identical to first: {same[v]}")
