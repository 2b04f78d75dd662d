"""Thin script: `python bench/peers/run.py [ARGS]` is `epr bench peer [ARGS]` (code in host/epr/bench_peer.py)."""
import sys

from epr.bench_cli import main

if __name__ == "__main__":
    sys.exit(main(["peer", *sys.argv[1:]]))
