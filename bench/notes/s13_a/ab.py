"""A/B in one process: group_backface off vs on, interleaved frames; per-kernel device ms medians."""
import sys, statistics, numpy as np
sys.path.insert(0, "/work/wt-a/bench")
from epr_bench import common as bc
from epr_bench.kernels import Recorder
from epr_bench.table import CLOSEUP_CAMERA, scene_of
from epr.device import open_device, event_ms
row = sys.argv[1]; techs = sys.argv[2].split(","); nfr = int(sys.argv[3])
if row == "full":
    res, size, cam = (512, 288), 1.0, {}
else:
    res, size, cam = (1024, 576), 0.1, CLOSEUP_CAMERA
scene = scene_of(20, size, res, nfr + 1, cam)
dev = open_device(None)
rec = Recorder(dev)
rs = {(t, gb): bc.renderer(scene, t, dev, res, group_backface=gb, **bc.paper_knobs()) for t in techs for gb in (False, True)}
times = {k: {} for k in rs}
tot = {k: [] for k in rs}
words = {}
for i in range(nfr + 1):
    keys = list(rs)
    if i % 2: keys = keys[::-1]
    for k in keys:
        rec.events.clear()
        f = rs[k].render(i, read_cubemaps=False)
        dev.queue.finish()
        words.setdefault((k[0], i), []).append(f.image.tobytes())
        if i == 0: continue
        for name, evs in rec.events.items():
            times[k].setdefault(name, []).append(sum(event_ms([e]) for e in evs))
        tot[k].append(f.stats["total_ms"] if "total_ms" in f.stats else float("nan"))
same = all(len(set(v)) == 1 for v in words.values())
print("images identical on/off:", same)
for t in techs:
    print(f"== {t} ({row}), medians of {nfr} frames: kernel off -> on")
    a, b = rs[(t, False)], rs[(t, True)]
    ta, tb = times[(t, False)], times[(t, True)]
    for name in sorted(set(ta) | set(tb), key=lambda n: -statistics.median(tb.get(n, ta.get(n)))):
        ma, mb = statistics.median(ta.get(name, [0])), statistics.median(tb.get(name, [0]))
        if max(ma, mb) > 0.1: print(f"  {name:24s} {ma:8.2f} {mb:8.2f}")
    print(f"  total_ms {statistics.median(tot[(t, False)]):8.2f} {statistics.median(tot[(t, True)]):8.2f}")
