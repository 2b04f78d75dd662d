"""Thin script: `python bench/scaling.py [ARGS]` is `epr bench scaling [ARGS]` (code in host/epr/bench_*.py)."""
import sys

from epr.bench_cli import main

if __name__ == "__main__":
    sys.exit(main(["scaling", *sys.argv[1:]]))
