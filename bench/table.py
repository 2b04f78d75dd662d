"""Thin script: `python bench/table.py [ARGS]` is `epr bench table [ARGS]` (code in host/epr/bench_*.py)."""
import sys

from epr.bench_cli import main

if __name__ == "__main__":
    sys.exit(main(["table", *sys.argv[1:]]))
