"""`python -m epr_bench NAME [ARGS]` is `epr bench NAME [ARGS]`."""
import sys

from epr_bench.cli import main

sys.exit(main())
