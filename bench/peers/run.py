"""Thin script: `python bench/peers/run.py [ARGS]` is `epr bench peer [ARGS]` (code in bench/epr_bench/peer.py)."""
import sys

from epr_bench.cli import main

if __name__ == "__main__":
    sys.exit(main(["peer", *sys.argv[1:]]))
