"""Thin script: `python bench/tradeoff.py [ARGS]` is `epr bench tradeoff [ARGS]` (code in bench/epr_bench/)."""
import sys

from epr_bench.cli import main

if __name__ == "__main__":
    sys.exit(main(["tradeoff", *sys.argv[1:]]))
