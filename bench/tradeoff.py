"""Thin script: `python bench/tradeoff.py [ARGS]` is `epr bench tradeoff [ARGS]` (code in host/epr/bench_*.py)."""
import sys

from epr.bench_cli import main

if __name__ == "__main__":
    sys.exit(main(["tradeoff", *sys.argv[1:]]))
