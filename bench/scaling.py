"""Thin script: `python bench/scaling.py [ARGS]` is `epr bench scaling [ARGS]` (code in bench/epr_bench/)."""
import sys

from epr_bench.cli import main

if __name__ == "__main__":
    sys.exit(main(["scaling", *sys.argv[1:]]))
