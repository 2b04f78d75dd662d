"""MVR/VIR/EPR on Table 1's frame on one device: device ms per config, interleaved, median of N."""
import sys, statistics, epr
dev = sys.argv[1]; tech = sys.argv[2]; n = int(sys.argv[3])
scene = epr.load_scene("breakfast", generator={"reflectors": 20, "size": 0.1})
configs = {"default": {}, "lanes1": {"raster_lanes": 1, "splat_lanes": 1}, "inline_off": {"inline_math": False},
           "wg0": {"work_group": 0}}
rs = {k: epr.Renderer(scene, technique=tech, adaptive=True, max_cube_res=512, device=dev, size=(512, 288), **v)
      for k, v in configs.items()}
for k, r in rs.items():
    for f in range(2): r.render(f, read_cubemaps=False)
t = {k: [] for k in rs}
for i in range(n):
    for k, r in rs.items():
        t[k].append(r.render(i % 4, read_cubemaps=False).stats["total_ms"])
for k in rs:
    print(f"{tech} {dev[:12]} {k}: median {statistics.median(t[k]):.1f} ms device (n={n}) config {rs[k].config.raster_lanes=} {rs[k].config.splat_lanes=} {rs[k].config.work_group=}")
