"""A 24-frame EPR sequence to PNG as `epr render --frames 0:24` writes it (frames.BackgroundWriter:
frame N's files written while N+1 renders), with the writing code of an old checkout (its
host/epr/output.py loaded as a module: sRGB8 by the float64 formula, OpenImageIO's default PNG
settings) against this tree's, blocks alternating in one process on one Renderer (the rendering
code is the same in both). The frame rate against the one the device time allows (frames / the
sum of the frames' stats total_ms); each frame's decoded PNG pixels checked identical between the two.
Run from the repository root:
  .venv/bin/python bench/notes/host_profile/seq_ab2.py BLOCKS VIEW OLD_CHECKOUT [MODES]
MODES: comma-separated, of old, new, new:LEVEL (this tree's writer at another zlib level, rows
unfiltered) and none (rendering only, nothing written: the host's own overhead without the writer);
default old,new.
VIEW: full (breakfast as shipped, 1024x576), s03 (generator size 0.3, 1024x576), table (Table 1's
frame: 20 reflectors, size 0.1, 512x288)."""
import importlib.util, os, statistics, sys, tempfile, time
import numpy as np
import OpenImageIO as oiio
import epr
from epr import frames as frames_mod
from epr.config import RenderConfig
from epr.device import default_device
from epr.frames import BackgroundWriter, FrameJob, write_frame

blocks, view, old_root = int(sys.argv[1]), sys.argv[2], sys.argv[3]
modes = sys.argv[4].split(",") if len(sys.argv) > 4 else ["old", "new"]
spec = importlib.util.spec_from_file_location("epr._old_output", os.path.join(old_root, "host/epr/output.py"))
old_output = importlib.util.module_from_spec(spec)
spec.loader.exec_module(old_output)  # its relative imports resolve in the package epr
new_output = frames_mod.output
png_default = dict(new_output.PNG_ATTRIBUTES)
gen = {"full": {}, "s03": {"size": 0.3}, "table": {"reflectors": 20, "size": 0.1, "seed": 1}}[view]
size = (512, 288) if view == "table" else (1024, 576)
dev = default_device(None)
t0 = time.perf_counter()
scene = epr.load_scene("breakfast", generator=gen) if gen else epr.load_scene("breakfast")
r = epr.Renderer(scene, "epr", device=dev, size=size, adaptive=True)
for i in range(2):  # kernels built, PoCL's work-group functions compiled
    r.render(i, read_cubemaps=False)
print(f"set up in {time.perf_counter() - t0:.0f} s", flush=True)
N = 24
runs = {m: [] for m in modes}
files = {}
for b in range(blocks):
    for mode in (modes if b % 2 == 0 else modes[::-1]):
        frames_mod.output = old_output if mode == "old" else new_output
        new_output.PNG_ATTRIBUTES = {**png_default, **({"png:compressionLevel": int(mode[4:])}
                                                       if mode.startswith("new:") else {})}
        d = tempfile.mkdtemp()
        job = FrameJob(scene="breakfast", config=RenderConfig(), size=size, device=None,
                       out_pattern=os.path.join(d, "f_%04d.png"))
        t0 = time.perf_counter()
        sts = []
        with BackgroundWriter() as w:  # cli.run_in_process's loop
            for f in range(N):
                frame = r.render(f, read_cubemaps=False)
                if mode == "none":
                    sts.append(frame.stats)
                    continue
                w.submit(write_frame, scene, job, f, frame, None)
                sts += w.completed()
            sts += w.finish()
        wall = time.perf_counter() - t0
        runs[mode].append((wall, sum(s["total_ms"] for s in sts) / 1e3, os.getloadavg()[0]))
        if mode != "none":
            files.setdefault(b, {})[mode] = [job.image_path(f) for f in range(N)]
        print(f"block {b} {mode}: {N / wall:.2f} frames/s, device allows {N / runs[mode][-1][1]:.2f}, "
              f"load {os.getloadavg()[0]:.2f}", flush=True)
frames_mod.output = new_output
new_output.PNG_ATTRIBUTES = png_default


def pixels(path):
    inp = oiio.ImageInput.open(path)
    px = inp.read_image(0, 0, 0, 3, oiio.UINT8)
    inp.close()
    return px


same_bytes = 0
for b, m in files.items() if "old" in modes and "new" in modes else ():
    for a, c in zip(m["old"], m["new"]):
        assert np.array_equal(pixels(a), pixels(c)), f"decoded pixels differ: {a} {c}"
        same_bytes += open(a, "rb").read() == open(c, "rb").read()
sizes = {mode: statistics.median(os.path.getsize(p) for m in files.values() for p in m[mode])
         for mode in modes if mode != "none"}
print(f"{view} {size[0]}x{size[1]}, EPR adaptive, {N} frames a block, {blocks} blocks a mode, on {dev.caps.name}")
for mode, rs in runs.items():
    ratio = [d / w for w, d, _ in rs]
    print(f"{mode}: {statistics.median(N / w for w, _, _ in rs):.2f} frames/s, device time allows "
          f"{statistics.median(N / d for _, d, _ in rs):.2f}: {statistics.median(ratio):.3f}x (per block: "
          + ", ".join(f"{x:.3f}" for x in ratio) + "; load " + ", ".join(f"{l:.1f}" for *_, l in rs) + ")")
if "old" in modes and "new" in modes:
    print(f"decoded PNG pixels identical in every frame; {same_bytes} of {blocks * N} files byte-identical")
print("median file: " + ", ".join(f"{m} {v / 1e3:.1f} kB" for m, v in sizes.items()))
