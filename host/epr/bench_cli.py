"""`epr bench NAME [ARGS]`: the benchmarks (epr.cli hands `bench ...` here as main(argv)).

    epr bench table      the paper's Table 1 on the breakfast room (MVR, VIR, EPR side by side)
    epr bench kernels    every kernel timed alone, named cases, vs the device's measured ceilings
    epr bench tradeoff   time against error (FLIP, PSNR, SSIM) over the knobs, Pareto fronts
    epr bench scaling    time as triangles, reflectors and cube-map resolution grow; log-log slopes
    epr bench ablation   each optimization of the point techniques on and off, in one run

Every bench takes --smoke (tiny, seconds), --out-dir, --device; `epr bench NAME --help` lists the
rest. Each verifies its techniques on the first frame and exits 1 without timing a wrong result.
"""

from __future__ import annotations

import sys

BENCHES = {"table": "bench_table", "kernels": "bench_kernels", "tradeoff": "bench_sweeps:tradeoff",
           "scaling": "bench_sweeps:scaling"}
BENCHES["ablation"] = "bench_ablation"  # each point-technique option on/off in one run
BENCHES["peer"] = "bench_peer"  # epr vs the OpenGL peer (bench/peers/opengl.py; needs the `peer` extra)


def _runner(name):
    import importlib
    mod, _, fn = BENCHES[name].partition(":")
    m = importlib.import_module(f"epr.{mod}")
    return getattr(m, f"run_{fn}" if fn else "run")


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(__doc__.strip())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in BENCHES:
        print(f"epr: error: bench: unknown benchmark {name!r} (known: {', '.join(BENCHES)})", file=sys.stderr)
        return 2
    from .bench_common import VerificationError
    from .errors import DeviceError, EprError, InputError
    try:
        return int(_runner(name)(rest) or 0)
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


if __name__ == "__main__":
    sys.exit(main())
