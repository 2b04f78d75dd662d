import sys, time, numpy as np, pyopencl as cl
sys.path.insert(0, "/work/wt-a/bench")
from epr_bench import common as bc
from epr.device import open_device
size = float(sys.argv[1]) if len(sys.argv) > 1 else 1.0
res = (512, 288)
scene = bc.breakfast(20, size, res, 6)
dev = open_device(None)
cap = {}
orig = dev.launch
def launch(k, n, **kw):
    if "v" in kw and "items" in kw and "color" not in kw:
        cap["v"] = kw["v"]
    return orig(k, n, **kw)
dev.launch = launch
r = bc.renderer(scene, "epr", dev, res, **bc.paper_knobs())
t = time.time(); r.render(0, read_cubemaps=False); print("render", time.time() - t)
g = r._geometry if hasattr(r, "_geometry") else r.geometry
n = g.n_full_vertices
pos = np.empty((g.n_vertices, 4), np.float32); cl.enqueue_copy(dev.queue, pos, g.pos)
items = np.empty((g.n_items, 4), np.float32); cl.enqueue_copy(dev.queue, items, g.items); dev.queue.finish()
v = cap["v"]
tris = g.tris_host[:g.n_triangles]
np.savez("/tmp/wta/frame0_%g.npz" % size, pos=pos, items=items, tris=tris, rx=v["row_x"], ry=v["row_y"], rw=v["row_w"], near=v["near"], w=v["width"], h=v["height"])
print(g.n_triangles, g.n_items)
