"""Before/after of the second round in bench/notes/host_profile.md, interleaved frame by frame in
one process: 'before' swaps in the host functions of commit f80c2a7 (read with git show), 'after'
is the working tree. Asserts the images are bit-identical between the two on every frame.
Run from the repository root: .venv/bin/python bench/notes/host_profile/ab2.py VIEW N
(VIEW: table, Table 1's frame at 512x288; closeup: orbit radius 1.2, height 1.9, target
(0, 1.9, -1) at 1024x576; both breakfast, 20 reflectors, size 0.1, adaptive max 512)."""
import importlib.util, os, subprocess, sys, statistics, tempfile, time
BASE = "f80c2a7"
tmp = tempfile.mkdtemp()
FILES = ("scene", "lod", "geometry", "device", "renderer")
for f in FILES:
    with open(os.path.join(tmp, f + "_old.py"), "w") as fh:
        fh.write(subprocess.check_output(["git", "show", f"{BASE}:host/epr/{f}.py"], text=True))
def load(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    m = importlib.util.module_from_spec(spec); m.__package__ = "epr"; sys.modules[name] = m; spec.loader.exec_module(m); return m
old = {f: load(f"epr._{f}_old", os.path.join(tmp, f + "_old.py")) for f in FILES}
import epr
from epr import lod, points, scene as S, geometry as G, device as D, renderer as R
from epr.device import default_device
dev = default_device(None)
view = sys.argv[1] if len(sys.argv) > 1 else "table"
N = int(sys.argv[2]) if len(sys.argv) > 2 else 24
size = (512, 288) if view == "table" else (1024, 576)
camera = {"resolution": list(size)}
if view == "closeup":
    camera["orbit"] = {"radius": 1.2, "height": 1.9, "target": [0.0, 1.9, -1.0]}
scene = epr.load_scene("breakfast", generator={"reflectors": 20, "size": 0.1, "seed": 1}, camera=camera,
                       animation={"frames": 12})
r = epr.Renderer(scene, "epr", device=dev, size=size, adaptive=True, max_cube_res=512, cube_res=256)
# (owner, attribute, module file): what 'before' swaps back
SWAPS = [(S.Scene, "model_matrices", "scene"), (lod.LodTable, "choose", "lod"), (points, "lod_report", ("lod", "lod_report")),
         (G.SceneGeometry, "transform", "geometry"), (D.Uploads, "__call__", "device"), (R.Renderer, "_render", "renderer"),
         (R.Renderer, "cube_resolutions", "renderer")]
NEW = {(o, a): getattr(o, a) for o, a, _ in SWAPS}
def old_of(o, a, f):
    if isinstance(f, tuple):
        return getattr(old[f[0]], f[1])
    return getattr(getattr(old[f], o.__name__), a)
OLD = {(o, a): old_of(o, a, f) for o, a, f in SWAPS}
def use(which):
    for (o, a), fn in which.items():
        setattr(o, a, fn)
for i in range(4):
    use(OLD if i % 2 else NEW); r.render(i, read_cubemaps=False)
res = {"before": ([], [], [], []), "after": ([], [], [], [])}
imgs = {}
for j in range(N):
    for name, f in (("before", OLD), ("after", NEW)) if j % 2 == 0 else (("after", NEW), ("before", OLD)):
        use(f)
        c0 = time.thread_time()
        fr = r.render(j % 12, read_cubemaps=False)
        w, d, h, c = res[name]
        w.append(fr.stats["wall_ms"]); d.append(fr.stats["total_ms"]); h.append(fr.stats["wall_ms"] - fr.stats["total_ms"])
        c.append((time.thread_time() - c0) * 1e3)
        imgs.setdefault(j % 12, {})[name] = fr.image.tobytes()
assert all(v["before"] == v["after"] for v in imgs.values()), "images differ"
print(f"{view} {size[0]}x{size[1]} on {dev.caps.name}, {N} frames each, interleaved; load {os.getloadavg()[0]:.2f}")
for name, (w, d, h, c) in res.items():
    print(f"{name:6s}: wall median {statistics.median(w):.1f} ms, device median {statistics.median(d):.1f} ms, "
          f"wall/device median {statistics.median([a/b for a, b in zip(w, d)]):.3f}, wall-device median "
          f"{statistics.median(h):.1f} ms, host thread CPU median {statistics.median(c):.1f} ms")
print("images identical before/after on every frame")
