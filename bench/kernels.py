"""Thin script: `python bench/kernels.py [ARGS]` is `epr bench kernels [ARGS]` (code in host/epr/bench_*.py)."""
import sys

from epr.bench_cli import main

if __name__ == "__main__":
    sys.exit(main(["kernels", *sys.argv[1:]]))
