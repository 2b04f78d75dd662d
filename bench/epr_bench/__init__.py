"""epr's benchmarks: a package beside the product, depending on `epr` and never the reverse.

`epr bench NAME [ARGS]` reaches `epr_bench.cli.main` through the `epr.commands` entry point
group (setup.cfg); `python -m epr_bench NAME [ARGS]` and the thin scripts in bench/ are the same.
"""
