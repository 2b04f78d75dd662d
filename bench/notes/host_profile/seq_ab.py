"""A 24-frame sequence to PNG as `epr render` writes it, inline (each frame rendered, then its files
written: f80c2a7's loop) against frames.BackgroundWriter (frame N written while N+1 renders),
blocks alternating in one process; the frame rate against the one the device time allows
(frames / the sum of the frames' device ms). Images checked identical between the two.
Run from the repository root: .venv/bin/python bench/notes/host_profile/seq_ab.py [BLOCKS] [VIEW]"""
import os, statistics, sys, tempfile, time
import epr
from epr.device import default_device
from epr.frames import BackgroundWriter, FrameJob, render_frame, write_frame
from epr.config import RenderConfig
blocks = int(sys.argv[1]) if len(sys.argv) > 1 else 2
view = sys.argv[2] if len(sys.argv) > 2 else "table"
size = (512, 288) if view == "table" else (1024, 576)
camera = {"resolution": list(size)}
if view == "closeup":
    camera["orbit"] = {"radius": 1.2, "height": 1.9, "target": [0.0, 1.9, -1.0]}
dev = default_device(None)
scene = epr.load_scene("breakfast", generator={"reflectors": 20, "size": 0.1, "seed": 1}, camera=camera,
                       animation={"frames": 24})
r = epr.Renderer(scene, "epr", device=dev, size=size, adaptive=True, max_cube_res=512, cube_res=256)
for i in range(2):
    r.render(i, read_cubemaps=False)
N = 24
out = {"inline": [], "background": []}
pngs = {}
for b in range(blocks):
    for mode in (("inline", "background") if b % 2 == 0 else ("background", "inline")):
        d = tempfile.mkdtemp()
        job = FrameJob(scene="breakfast", config=RenderConfig(), size=size, device=None,
                       out_pattern=os.path.join(d, "frame_%04d.png"))
        t0 = time.perf_counter()
        if mode == "inline":
            sts = [render_frame(r, job, f) for f in range(N)]
        else:
            sts = []
            with BackgroundWriter() as w:
                for f in range(N):
                    w.submit(write_frame, scene, job, f, r.render(f, read_cubemaps=False), None)
                    sts += w.completed()
                sts += w.finish()
        wall = time.perf_counter() - t0
        device = sum(s["total_ms"] for s in sts) / 1e3
        out[mode].append((wall, device))
        pngs.setdefault(b, {})[mode] = [open(job.image_path(f), "rb").read() for f in range(N)]
for b, m in pngs.items():
    assert m["inline"] == m["background"], "PNG bytes differ"
print(f"{view} {size[0]}x{size[1]}, EPR adaptive, {N} frames a block, {blocks} blocks a mode, on {dev.caps.name}, load {os.getloadavg()[0]:.2f}")
for mode, runs in out.items():
    fps = [N / w for w, _ in runs]
    allowed = [N / d for _, d in runs]
    print(f"{mode:10s}: {statistics.median(fps):.2f} frames/s, device time allows {statistics.median(allowed):.2f}: "
          f"{statistics.median([w and d / w for w, d in runs]):.3f}x (per block: "
          + ", ".join(f"{d / w:.3f}" for w, d in runs) + ")")
print("PNG files identical between the modes")
