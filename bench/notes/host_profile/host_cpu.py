"""EPR render()'s wall, device time and the calling thread's own CPU per frame (median of 16 after
3), breakfast 20 reflectors size 0.1, adaptive <= 512: `table1` (512x288) or `closeup` (1024x576).
Run with the epr under test importable (its venv's python) and bench/ on PYTHONPATH."""
import os
import statistics as st
import sys
import time

os.environ.setdefault("EPR_TUNING", "off")
from epr_bench import common as bc  # noqa: E402
from epr_bench.table import CLOSEUP_CAMERA, scene_of  # noqa: E402

view = sys.argv[1]
res = (1024, 576) if view == "closeup" else (512, 288)
scene = scene_of(20, 0.1, res, 30, CLOSEUP_CAMERA if view == "closeup" else {})
r = bc.renderer(scene, "epr", None, res, **bc.paper_knobs())
for fi in range(3):
    r.render(fi, read_cubemaps=False)
w, d, c = [], [], []
for fi in range(3, 19):
    c0 = time.thread_time()
    f = r.render(fi, read_cubemaps=False)
    c.append((time.thread_time() - c0) * 1e3)
    w.append(f.stats["wall_ms"])
    d.append(f.stats["total_ms"])
print(f"{view} wall {st.median(w):.1f} dev {st.median(d):.1f} host-thread cpu {st.median(c):.1f}  "
      f"wall/dev {st.median([a / b for a, b in zip(w, d)]):.3f} (median of 16)")
