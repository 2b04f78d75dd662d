"""`epr bench NAME [ARGS]`: the benchmarks (epr's CLI hands `bench ...` here as main(argv), found
through the `epr.commands` entry point group).

    epr bench table      the paper's Table 1 on the breakfast room (MVR, VIR, EPR side by side)
    epr bench kernels    every kernel timed alone, named cases, vs the device's measured ceilings
    epr bench tradeoff   time against error (FLIP, PSNR, SSIM) over the knobs, Pareto fronts
    epr bench scaling    time as triangles, reflectors and cube-map resolution grow; log-log slopes
    epr bench ablation   each optimization of the point techniques on and off, in one run
    epr bench peer       epr against the OpenGL peer (bench/peers/opengl.py; needs the `peer` extra)

Every bench takes --smoke (tiny, seconds), --out-dir, --device; `epr bench NAME --help` lists the
rest. Each verifies its techniques on the first frame and exits 1 without timing a wrong result.
"""

from __future__ import annotations

import sys

from epr.errors import DeviceError, EprError, InputError

from epr_bench import ablation, kernels, peer, scaling, table, tradeoff
from epr_bench.common import VerificationError

# name -> run(argv) -> exit status (each bench imports its own heavy dependencies, matplotlib,
# Dask, moderngl, only when it needs them)
BENCHES = {"table": table.run, "kernels": kernels.run, "tradeoff": tradeoff.run, "scaling": scaling.run,
           "ablation": ablation.run, "peer": peer.run}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(__doc__.strip())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in BENCHES:
        print(f"epr: error: bench: unknown benchmark {name!r} (known: {', '.join(BENCHES)})", file=sys.stderr)
        return 2
    try:
        return int(BENCHES[name](rest) or 0)
    except SystemExit as e:  # argparse: --help (0) or a usage error (2)
        return e.code if isinstance(e.code, int) else 2
    except VerificationError as e:
        print(f"epr: error: bench {name}: {e}", file=sys.stderr)
        return 1
    except InputError as e:
        print(f"epr: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except (DeviceError, EprError) as e:
        print(f"epr: error: {e}", file=sys.stderr)
        return 1
