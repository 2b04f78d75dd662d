"""Render tests/scenes/oclgrind_tiny.toml on Oclgrind under every configuration that reaches a
kernel or a variant of one, counting launches per kernel; run by tests/test_oclgrind.py in a
subprocess whose environment turns Oclgrind's checks on (OCLGRIND_CHECK_API, _UNINITIALIZED,
_DATA_RACES) and sends its reports to OCLGRIND_LOG.

    python tests/oclgrind_run.py OUT.json [CASE ...]

writes {"cases": {case: {"launches": {kernel: n}, "seconds": s}}, "features": ...}. A case that
fails is recorded with its error and the script exits 1.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SCENE = HERE / "scenes" / "oclgrind_tiny.toml"
SIZE = (32, 24)

# case -> (technique, knobs): every kernel entry point in kernels/*.cl is launched by at least one
# (the test checks), and each variant that compiles different code (lanes, the atomics fallback,
# direct texels, fused, inline math off) runs once
CASES = {
    "mvr": ("mvr", {}),
    "mvr-lanes8": ("mvr", {"raster_lanes": 8}),
    "mvr-adaptive-fallback": ("mvr", {"adaptive": True, "min_cube_res": 4, "max_cube_res": 8, "atomics": "fallback"}),
    "vir": ("vir", {}),
    "vir-lanes8-coarse": ("vir", {"splat_lanes": 8, "raster_lanes": 8, "lod_tolerance": 1000.0}),  # the coarser level: its shading
    "epr": ("epr", {}),
    "epr-direct-all-lanes8": ("epr", {"direct_centers": "all", "splat_lanes": 8, "raster_lanes": 8}),
    "epr-lanes8": ("epr", {"splat_lanes": 8}),  # points left to splat (direct_centers "all" leaves none)
    "epr-points-only": ("epr", {"direct_centers": 0, "read_mask": False}),
    "epr-fused": ("epr", {"fused": True}),
    "epr-fused-lanes8": ("epr", {"fused": True, "splat_lanes": 8}),
    "vir-fused": ("vir", {"fused": True}),
    "vir-fused-lanes8": ("vir", {"fused": True, "splat_lanes": 8}),
    "epr-fallback": ("epr", {"atomics": "fallback"}),
    "epr-builtin-math": ("epr", {"inline_math": False}),
    "epr-distance-lookup": ("epr", {"lookup": "distance", "lookup_steps": 4}),
    "bench": (None, {}),
    # the scalar builds only (inline math off: no float8 lanes), for the uninitialized-value check,
    # whose Oclgrind 21.10 plugin crashes (SIGSEGV) in the lanes of transform_shade
    "mvr-scalar": ("mvr", {"inline_math": False}),
    "vir-scalar": ("vir", {"inline_math": False}),
    "epr-scalar": ("epr", {"inline_math": False}),
}
CHECKED = [c for c in CASES if not c.endswith("-scalar")]  # every case but the scalar-only ones
SCALAR = [c for c in CASES if c.endswith("-scalar")]


def _bench_kernels(dev):
    """The two ceiling kernels of bench.cl (the kernel bench's), on a few hundred items."""
    import pyopencl as cl
    n, texels = 256, 64
    mf = cl.mem_flags
    src = cl.Buffer(dev.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.arange(4 * n, dtype=np.float32))
    dst = cl.Buffer(dev.ctx, mf.WRITE_ONLY, 16 * n)
    dev.launch(dev.kernel("bench.cl", "stream_copy"), n, src=src, dst=dst, n=np.uint32(n))
    words = cl.Buffer(dev.ctx, mf.READ_WRITE | mf.COPY_HOST_PTR, hostbuf=np.full(texels, np.iinfo(np.uint64).max, np.uint64))
    dev.launch(dev.kernel("bench.cl", "random_atom_min"), n, buf=words, n_texels=np.uint32(texels), n_items=np.uint32(n),
               seed=np.uint32(7))
    dev.queue.finish()


def main(argv):
    import epr
    import epr.device
    from epr.tuning import DIRECT_ALL

    out_path = Path(argv[0])
    cases = argv[1:] or CHECKED
    dev = epr.device.default_device("Oclgrind")
    assert dev.caps.simulator, dev.caps.describe()
    launches: Counter = Counter()
    real_launch = dev.launch

    def counting_launch(kernel, *args, **kw):
        launches[kernel.function_name] += 1
        return real_launch(kernel, *args, **kw)

    dev.launch = counting_launch
    scene = epr.load_scene(str(SCENE))
    # the device's set-up probes fail on purpose (that is how they find what Oclgrind lacks) and
    # Oclgrind logs those failures: what the kernels do is logged after this offset
    log = os.environ.get("OCLGRIND_LOG")
    report = {"device": dev.caps.describe(), "features": dev.features.describe(), "cases": {},
              "log_offset": os.path.getsize(log) if log and os.path.exists(log) else 0}
    failed = False
    for name in cases:
        tech, knobs = CASES[name]
        knobs = {k: (DIRECT_ALL if v == "all" else v) for k, v in knobs.items()}
        knobs.update(json.loads(os.environ.get("EPR_OCLGRIND_KNOBS", "{}")))  # the test's, for every case
        launches.clear()
        t0 = time.perf_counter()
        try:
            if tech is None:
                _bench_kernels(dev)
            else:
                r = epr.Renderer(scene, technique=tech, cube_res=8, device=dev, size=SIZE, **knobs)
                r.render(1, read_cubemaps=False)  # EPR: the read mask's kernels run
                r.render(2, read_cubemaps=True)   # whole cube maps
            dev.queue.finish()
            report["cases"][name] = {"launches": dict(launches), "seconds": round(time.perf_counter() - t0, 1)}
        except Exception as e:  # recorded, the run goes on: every case's reports are wanted
            failed = True
            report["cases"][name] = {"error": f"{type(e).__name__}: {e}", "launches": dict(launches)}
        print(f"{name}: {report['cases'][name]}", flush=True)
    out_path.write_text(json.dumps(report, indent=1))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
