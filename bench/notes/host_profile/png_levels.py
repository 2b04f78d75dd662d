"""What OpenImageIO's PNG settings cost on real rendered frames: the encode time (the whole atomic
write_image of an already sRGB8-encoded frame: open, write, close, rename) and the file's bytes, for
zlib levels and libpng row filters, settings interleaved repetition by repetition; the decoded
pixels checked identical to the default's. Frames: .npy linear float images (H, W, 3) rendered by
epr (bench/notes/s12_b.md says which).
Run from the repository root: .venv/bin/python bench/notes/host_profile/png_levels.py REPS FRAME.npy..."""
import os, statistics, sys, tempfile, time
import numpy as np
import OpenImageIO as oiio
from epr import output

reps = int(sys.argv[1])
frames = [np.load(p) for p in sys.argv[2:]]
# libpng filter bits (png.h): NONE 0x08, SUB 0x10, UP 0x20, AVG 0x40, PAETH 0x80
SETTINGS = {"default": {}}
for level in (0, 1, 2, 3, 4, 6, 9):
    SETTINGS[f"level {level}"] = {"png:compressionLevel": level}
for name, bits in (("none", 0x08), ("sub", 0x10), ("up", 0x20), ("paeth", 0x80)):
    SETTINGS[f"level 1, filter {name}"] = {"png:compressionLevel": 1, "png:filter": bits}
    SETTINGS[f"level 6, filter {name}"] = {"png:compressionLevel": 6, "png:filter": bits}
for level in (2, 3, 4, 5, 7, 9):
    SETTINGS[f"level {level}, filter none"] = {"png:compressionLevel": level, "png:filter": 0x08}
SETTINGS["level 1, rle"] = {"png:compressionLevel": 1, "compression": "rle"}
d = tempfile.mkdtemp()
px = [output.to_srgb8(f) for f in frames]
times = {s: [] for s in SETTINGS}
size = {s: 0 for s in SETTINGS}
for r in range(reps):
    order = list(SETTINGS) if r % 2 == 0 else list(reversed(SETTINGS))
    for s in order:
        for i, p in enumerate(px):
            h, w, c = p.shape
            spec = oiio.ImageSpec(w, h, c, oiio.UINT8)
            spec.attribute("oiio:ColorSpace", "sRGB")
            for k, v in SETTINGS[s].items():
                spec.attribute(k, v)
            path = os.path.join(d, f"f{i}.png")
            t0 = time.perf_counter()
            output._write_image_file(oiio, path, spec, p)
            times[s].append(time.perf_counter() - t0)
            if r == 0:
                size[s] += os.path.getsize(path)
                back = oiio.ImageInput.open(path)
                got = back.read_image(0, 0, 0, c, oiio.UINT8)
                back.close()
                assert np.array_equal(got, p), f"{s}: pixels differ"
n = len(frames)
print(f"{n} frames {frames[0].shape[1]}x{frames[0].shape[0]}, {reps} reps, load {os.getloadavg()[0]:.2f}, OIIO {oiio.__version__}")
base = statistics.median(times["default"])
for s in SETTINGS:
    m = statistics.median(times[s])
    print(f"{s:22s} {m * 1e3:7.1f} ms/frame ({m / base:5.2f}x)  {size[s] / n / 1e3:8.1f} kB/frame ({size[s] / size['default']:5.2f}x)")
print("decoded pixels identical in every setting")
