"""Every float32 bit pattern (all 2^32: [0, 1] and beyond, negatives, denormals, infinities, NaNs)
through output.to_srgb8 (the table) against output.srgb8_formula (the float64 formula), in chunks of
2^24; also that the formula's byte never decreases over the non-negative finite floats (what the
table's construction assumes). Prints the count of differing bytes (must be 0) and the time.
Run from the repository root: .venv/bin/python bench/notes/host_profile/srgb8_sweep.py [lo_hex hi_hex]"""
import sys, time
import numpy as np
from epr import output

lo = int(sys.argv[1], 16) if len(sys.argv) > 1 else 0
hi = int(sys.argv[2], 16) if len(sys.argv) > 2 else 1 << 32
CHUNK = 1 << 24
t0 = time.perf_counter()
bad = 0
prev = None  # the formula's byte at the last non-negative finite pattern of the previous chunk
decreases = 0
for start in range(lo, hi, CHUNK):
    bits = np.arange(start, min(start + CHUNK, hi), dtype=np.uint64).astype(np.uint32)
    x = bits.view(np.float32)
    with np.errstate(invalid="ignore"):
        want = output.srgb8_formula(x)
    got = output.to_srgb8(x)
    bad += int(np.count_nonzero(got != want))
    ordered = bits < 0x7F800000  # non-negative finite (and +0): bits order is value order
    if ordered.any():
        w = want[ordered]
        decreases += int(np.count_nonzero(np.diff(w.astype(np.int16)) < 0))
        if prev is not None and w[0] < prev:
            decreases += 1
        prev = w[-1]
print(f"patterns {lo:#x}..{hi:#x}: {hi - lo} values, {bad} bytes differ, "
      f"{decreases} decreases of the formula over non-negative finite floats, {time.perf_counter() - t0:.0f} s")
