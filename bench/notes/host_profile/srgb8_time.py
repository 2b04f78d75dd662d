"""output.to_srgb8 (the table) against output.srgb8_formula (the float64 formula) on rendered
frames (.npy linear float32 images), interleaved call by call; median of REPS calls each.
Run from the repository root: .venv/bin/python bench/notes/host_profile/srgb8_time.py REPS FRAME.npy..."""
import os, statistics, sys, time
import numpy as np
from epr import output

reps = int(sys.argv[1])
for path in sys.argv[2:]:
    img = np.load(path)
    assert np.array_equal(output.to_srgb8(img), output.srgb8_formula(img))
    t = {"formula": [], "table": []}
    for r in range(reps):
        for name, fn in (("formula", output.srgb8_formula), ("table", output.to_srgb8))[:: 1 if r % 2 else -1]:
            t0 = time.perf_counter()
            fn(img)
            t[name].append(time.perf_counter() - t0)
    f, tb = statistics.median(t["formula"]), statistics.median(t["table"])
    print(f"{os.path.basename(path)} {img.shape[1]}x{img.shape[0]}: formula {f * 1e3:.1f} ms, table {tb * 1e3:.1f} ms "
          f"({f / tb:.1f}x), same bytes; load {os.getloadavg()[0]:.2f}")
