"""A count kernel replayed: frame 4's launch of KERNEL (default epr_count_points) on its own buffers, 20 times, with its device ms and
the process's CPU per thread (/proc), then at local sizes 8..256 and the driver's. Usage (from the root):
[OCL_ICD_FILENAMES=$PWD/.venv/lib/libintelocl.so] python bench/out/portability/count_replay.py DEVICE_SPEC [KERNEL]"""
import os, sys, time, resource
os.environ["EPR_TUNING"] = "off"
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
from epr_bench import common as bc
from epr.device import open_device
from epr import device as D
spec = sys.argv[1]; kname = sys.argv[2] if len(sys.argv) > 2 else "epr_count_points"
scene = bc.breakfast(20, 0.1, (512, 288), 12)
r = bc.renderer(scene, "epr", open_device(spec), (512, 288), **bc.paper_knobs())
cap = {}
orig = D.Device.launch
def launch(self, kernel, *a, **k):
    if kernel.function_name == kname: cap["x"] = (self, kernel, a, dict(k))
    return orig(self, kernel, *a, **k)
D.Device.launch = launch
for fi in range(4): r.render(fi, read_cubemaps=False)
dev, kernel, a, k = cap["x"]
def cpu():
    out = {}
    for t in os.listdir("/proc/self/task"):
        f = open(f"/proc/self/task/{t}/stat").read().split(")")[1].split()
        out[t] = int(f[11]) + int(f[12])
    return out
for rep in range(2):
    c0 = cpu(); t0 = time.perf_counter(); d = []
    for _ in range(20):
        ev = orig(dev, kernel, *a, **k); ev.wait(); d.append((ev.profile.end - ev.profile.start) * 1e-6)
    c1 = cpu(); wall = time.perf_counter() - t0
    ticks = sorted((c1[t] - c0.get(t, 0) for t in c1), reverse=True)
    d.sort()
    print(f"{spec[:10]} {kname}: median {d[10]:.2f} ms, sum {sum(d):.0f} ms, wall {wall*1e3:.0f} ms, CPU {sum(ticks)*10} ms (threads {ticks[:3]}), load {os.getloadavg()[0]:.1f}")
for ls in (8, 16, 32, 64, 128, 256, 0):
    k2 = dict(k); k2["local_size"] = ls
    orig(dev, kernel, *a, **k2).wait()
    c0 = cpu(); d = []
    for _ in range(12):
        ev = orig(dev, kernel, *a, **k2); ev.wait(); d.append((ev.profile.end - ev.profile.start) * 1e-6)
    c1 = cpu(); d.sort()
    print(f"   local {ls}: median {d[6]:.2f} ms CPU {sum(c1[t] - c0.get(t, 0) for t in c1) * 10 / 12:.1f} ms/launch")
print("plan local", k.get("local_size"))
