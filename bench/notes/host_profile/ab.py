"""Before/after of bench/notes/host_profile.md, interleaved frame by frame in one process:
'before' swaps in the host functions of commit e593582 (scene.py, lod.py), read with git show.
Run from the repository root: .venv/bin/python bench/notes/host_profile/ab.py 24"""
import importlib.util, os, subprocess, sys, statistics, tempfile, numpy as np
BASE = "e593582"
tmp = tempfile.mkdtemp()
for f in ("scene", "lod"):
    with open(os.path.join(tmp, f + "_old.py"), "w") as fh:
        fh.write(subprocess.check_output(["git", "show", f"{BASE}:host/epr/{f}.py"], text=True))
def load(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    m = importlib.util.module_from_spec(spec); m.__package__ = "epr"; sys.modules[name] = m; spec.loader.exec_module(m); return m
lod_old = load("epr._lod_old", os.path.join(tmp, "lod_old.py"))
scene_old = load("epr._scene_old", os.path.join(tmp, "scene_old.py"))
from epr import lod, points, scene as S
from epr_bench import common as bc
from epr.device import default_device
dev = default_device(None)
print(dev.caps.name)
scene = bc.breakfast(20, 0.1, (512, 288), frames=12)
r = bc.renderer(scene, "epr", dev, (512, 288), adaptive=True, max_cube_res=512)
NEW = dict(mm=S.Scene.model_matrices, m=S.SceneObject.model_matrix, ch=lod.LodTable.choose, rep=points.lod_report, sg=points.sampling_groups)
OLD = dict(mm=scene_old.Scene.model_matrices, m=scene_old.SceneObject.model_matrix, ch=lod_old.LodTable.choose, rep=lod_old.lod_report, sg=lod_old.sampling_groups)
def use(f):
    S.Scene.model_matrices, S.SceneObject.model_matrix, lod.LodTable.choose, points.lod_report, points.sampling_groups = f["mm"], f["m"], f["ch"], f["rep"], f["sg"]
for i in range(4): use(OLD if i % 2 else NEW); r.render(i, read_cubemaps=False)
N = int(sys.argv[1]) if len(sys.argv) > 1 else 24
res = {"before": ([], [], []), "after": ([], [], [])}
imgs = {}
for j in range(N):
    for name, f in (("before", OLD), ("after", NEW)) if j % 2 == 0 else (("after", NEW), ("before", OLD)):
        use(f)
        fr = r.render(j % 12, read_cubemaps=False)
        w, d, _ = res[name]; w.append(fr.stats["wall_ms"]); d.append(fr.stats["total_ms"]); res[name][2].append(fr.stats["wall_ms"] - fr.stats["total_ms"])
        imgs.setdefault(j % 12, {})[name] = fr.image.tobytes()
assert all(v["before"] == v["after"] for v in imgs.values()), "images differ"
for name, (w, d, h) in res.items():
    print(f"{name:6s} frames {len(w)}: wall median {statistics.median(w):.1f} ms, device median {statistics.median(d):.1f} ms, "
          f"wall/device median {statistics.median([a/b for a, b in zip(w, d)]):.2f}, wall-device median {statistics.median(h):.1f} ms")
print("images identical before/after on every frame")
