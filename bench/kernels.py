"""Thin script: `python bench/kernels.py [ARGS]` is `epr bench kernels [ARGS]` (code in bench/epr_bench/)."""
import sys

from epr_bench.cli import main

if __name__ == "__main__":
    sys.exit(main(["kernels", *sys.argv[1:]]))
