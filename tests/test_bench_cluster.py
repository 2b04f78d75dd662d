"""`epr bench tradeoff --smoke --cluster local:2`: the sweep's settings as Dask tasks on a
LocalCluster of 2 worker processes. Every row names the worker (host:pid) and device that
produced it, its ratio is finite, and the configurations and quality metrics equal the in-process
smoke sweep's exactly (renders are bitwise deterministic; only the timings differ). Without
--cluster the sweep never imports Dask."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys

import pytest

pytest.importorskip("distributed")

from epr_bench import cli as bench_cli  # noqa: E402

QUALITY = ("flip", "psnr", "ssim", "points", "empty_lookups")

IN_PROCESS = """
import sys
from epr_bench import cli as bench_cli
rc = bench_cli.main(["tradeoff", "--smoke", "--out-dir", sys.argv[1]])
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("dask", "distributed"))
assert not loaded, f"the in-process sweep imported {loaded[:5]}"
sys.exit(rc)
"""


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    """The in-process smoke sweep, run in a fresh interpreter (so its Dask imports are its own)."""
    out = tmp_path_factory.mktemp("inproc")
    r = subprocess.run([sys.executable, "-c", IN_PROCESS, str(out)], capture_output=True, text=True,
                       timeout=120, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads((out / "tradeoff.json").read_text())


@pytest.fixture(scope="module")
def on_cluster(tmp_path_factory):
    out = tmp_path_factory.mktemp("cluster")
    import io
    from contextlib import redirect_stderr, redirect_stdout
    so, se = io.StringIO(), io.StringIO()
    with redirect_stdout(so), redirect_stderr(se):
        rc = bench_cli.main(["tradeoff", "--smoke", "--cluster", "local:2", "--out-dir", str(out)])
    assert rc == 0, se.getvalue()[-3000:]
    return json.loads((out / "tradeoff.json").read_text()), so.getvalue(), se.getvalue(), out


def test_cluster_sweep_rows_name_worker_and_device(on_cluster):
    doc, md, log, out = on_cluster
    env = doc["env"]
    assert env["n_workers"] == 2 and len(env["workers"]) == 2
    assert (out / "tradeoff.csv").stat().st_size > 0 and (out / "tradeoff.png").stat().st_size > 0
    rows = doc["rows"]
    assert rows
    for r in rows:
        assert re.fullmatch(r".+:\d+", r["worker"]), r["worker"]
        assert r["worker"] in env["workers"], (r["worker"], env["workers"])
        assert r["device"] and r["device"] in env["workers"][r["worker"]]
        assert math.isfinite(r["x_mvr"]) and r["x_mvr"] > 0, r
        assert math.isfinite(r["total_ms"]) and r["total_ms"] > 0, r
    assert len({r["worker"] for r in rows}) == 2, "both workers should have run settings"
    # a setting's rows (its ratio's numerator and denominator) all come from one worker
    by_setting = {}
    for r in rows:
        by_setting.setdefault(r["setting"].split(", density")[0], set()).add(r["worker"])
    assert all(len(w) == 1 for w in by_setting.values()), by_setting
    assert all(r["x_mvr"] == 1.0 for r in rows if r["technique"] == "mvr")
    # the Markdown table has the worker and device columns, filled
    header = next(line for line in md.splitlines() if line.startswith("| technique"))
    assert "| worker | device |" in header
    assert all(r["worker"] in md for r in rows)
    assert "verify on" in log  # each worker verified before timing


def test_cluster_sweep_matches_in_process(on_cluster, in_process):
    doc = on_cluster[0]
    cl = {(r["technique"], r["setting"]): r for r in doc["rows"]}
    ip = {(r["technique"], r["setting"]): r for r in in_process["rows"]}
    assert list(cl) == list(ip)  # same configurations, same order
    for key, r in ip.items():
        c = cl[key]
        for k in ("adaptive", "cube_res", "max_cube_res", "min_cube_res", "density_scale"):
            assert c.get(k) == r.get(k), (key, k)
        for q in QUALITY:  # bitwise-deterministic renders: the errors are equal, not merely close
            assert c[q] == r[q], (key, q, c[q], r[q])
        assert math.isfinite(r["x_mvr"]) and r["worker"] and r["device"]  # in-process rows have them too


def test_bad_cluster_spec_is_a_usage_error(capsys):
    assert bench_cli.main(["tradeoff", "--smoke", "--cluster", "local:0"]) == 2
    assert "--cluster" in capsys.readouterr().err


def test_worker_task_refuses_to_time_a_wrong_result(monkeypatch):
    """The worker side verifies on its own device first (here called in this process)."""
    from epr_bench import common, sweep, tradeoff_cluster
    monkeypatch.setattr(common, "AGREE_MIN", 1.01)  # nothing can agree this well
    monkeypatch.setattr(tradeoff_cluster, "_worker_state", {"scenes": {}, "refs": {}, "verified": {}})
    configs = sweep.tradeoff_configs([16], [1.0])
    group = sweep.tradeoff_groups(configs)["fixed 16"]
    spec = {"reflectors": 1, "size": 0.01, "res": [64, 36], "n_frames": 2, "frames": 2, "warmup": 0,
            "ref_res": 32, "device": None, "verify": True}
    with pytest.raises(common.VerificationError, match="refusing to time"):
        tradeoff_cluster.tradeoff_task(spec, {k: configs[k] for k in group})
