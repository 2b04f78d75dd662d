import cProfile, pstats, statistics, sys, time, io
from epr_bench import common as bc
from epr.device import default_device
dev = default_device(None)
print(dev.caps.name)
scene = bc.breakfast(20, 0.1, (512, 288), frames=12)
r = bc.renderer(scene, "epr", dev, (512, 288), adaptive=True, max_cube_res=512)
for i in range(3): r.render(i, read_cubemaps=False)
N = int(sys.argv[1]) if len(sys.argv) > 1 else 12
w=[];d=[]
for i in range(N):
    f = r.render(i % 12, read_cubemaps=False); w.append(f.stats["wall_ms"]); d.append(f.stats["total_ms"])
print("noprof wall med %.1f dev med %.1f ratio %.2f" % (statistics.median(w), statistics.median(d), statistics.median([a/b for a,b in zip(w,d)])))
pr = cProfile.Profile(); pr.enable()
for i in range(N): r.render(i % 12, read_cubemaps=False)
pr.disable()
s = io.StringIO(); ps = pstats.Stats(pr, stream=s); ps.sort_stats("tottime").print_stats(35); print(s.getvalue())
s = io.StringIO(); ps = pstats.Stats(pr, stream=s); ps.sort_stats("cumtime").print_stats(50); print(s.getvalue())
