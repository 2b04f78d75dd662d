"""Thin script: `python bench/table.py [ARGS]` is `epr bench table [ARGS]` (code in bench/epr_bench/)."""
import sys

from epr_bench.cli import main

if __name__ == "__main__":
    sys.exit(main(["table", *sys.argv[1:]]))
