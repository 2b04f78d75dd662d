"""Smoke runs of every benchmark (tiny scene, two frames): none of them rots.

Each goes through `epr_bench.cli.main` exactly as `epr bench NAME --smoke` does, writes its
JSON/CSV (and PNG) into a temporary directory, and must verify and exit 0.
"""

from __future__ import annotations

import json

import pytest

from epr_bench import cli as bench_cli


@pytest.mark.parametrize("name", ["table", "kernels", "tradeoff", "scaling", "ablation"])
def test_bench_smoke(name, tmp_path, capsys):
    rc = bench_cli.main([name, "--smoke", "--out-dir", str(tmp_path)])
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert "|" in out.out  # a Markdown table on stdout
    doc = json.loads((tmp_path / f"{name}.json").read_text())
    assert doc["bench"] == name and doc["env"]["device"]
    assert (tmp_path / f"{name}.csv").stat().st_size > 0
    if name in ("tradeoff", "scaling"):
        assert (tmp_path / f"{name}.png").stat().st_size > 0


def test_table_columns(tmp_path, capsys):
    assert bench_cli.main(["table", "--smoke", "--reflectors", "1", "--out-dir", str(tmp_path)]) == 0
    row = json.loads((tmp_path / "table.json").read_text())["rows"][0]
    for key in ("triangles", "epr_points", "epr_pointgen_ms", "epr_total_ms", "epr_x_mvr", "vir_points",
                "vir_total_ms", "mvr_total_ms", "epr_flip", "vir_psnr", "epr_holes", "verification",
                "epr_wall_x_device", "epr_host_cpu_ms"):
        assert key in row
    # the host thread's CPU is part of the wall clock, never more than it
    for rec in row["frames"]["epr"]:
        assert 0 < rec["host_cpu_ms"] <= rec["wall_ms"] * 1.05 + 1


def test_unknown_bench_and_bad_option(capsys):
    assert bench_cli.main(["nope"]) == 2
    assert bench_cli.main(["table", "--reflectors", "x"]) == 2
    assert "--reflectors" in capsys.readouterr().err


def test_verification_refuses_wrong_result(monkeypatch, tmp_path, capsys):
    from epr_bench import common
    monkeypatch.setattr(common, "AGREE_MIN", 1.01)  # nothing can agree this well
    assert bench_cli.main(["table", "--smoke", "--reflectors", "1", "--out-dir", str(tmp_path)]) == 1
    assert "refusing to time" in capsys.readouterr().err
    assert not (tmp_path / "table.json").exists()


def test_pareto():
    from epr_bench.sweep import pareto
    assert sorted(pareto([(1, 5), (2, 3), (3, 4), (4, 1)])) == [0, 1, 3]


def test_soak_smoke(tmp_path, capsys):
    """bench/soak.py end to end on a few frames (limits loosened: seconds of frames on a shared
    machine say nothing about drift; the full 1000-frame figures are in RESULTS.md)."""
    import importlib.util
    import pathlib
    path = pathlib.Path(__file__).resolve().parents[1] / "bench" / "soak.py"
    spec = importlib.util.spec_from_file_location("soak", path)
    soak = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(soak)
    out = tmp_path / "soak.json"
    rc = soak.main(["--frames", "12", "--warmup", "4", "--size", "48x36", "--cube-res", "16", "--json", str(out),
                    "--max-rss-growth", "1.0", "--max-drift", "10"])
    assert rc == 0, capsys.readouterr().err
    doc = json.loads(out.read_text())
    assert doc["frames"] == 12 and doc["pass"] and doc["rss_start_mib"] > 0


def test_kernels_regime_case_and_stages(tmp_path, capsys):
    """The paper's-regime case runs when named, as the renderer renders it (adaptive maps, the read
    mask), and every point kernel's line is read as its stage whatever its entry point's name (the
    throughput and the "Where the targets stand" lines depend on it)."""
    assert bench_cli.main(["kernels", "--smoke", "--cases", "closeup", "--out-dir", str(tmp_path)]) == 0
    lines = json.loads((tmp_path / "kernels.json").read_text())["lines"]
    assert {ln["case"] for ln in lines} == {"closeup"}
    assert "read mask" in lines[0]["what"]
    count = [ln for ln in lines if ln["stage"] == "count_points"]
    assert {ln["technique"] for ln in count} == {"vir", "epr", "epr-points"}
    assert all(ln["kernel"].endswith("count_points") and ln["items"] for ln in count)
    splat = [ln for ln in lines if ln["stage"] == "splat_points" and ln["technique"] == "vir"]
    assert splat and splat[0]["kernel"].startswith("vir_splat_points")


def test_kernels_unknown_case_names_it(capsys):
    """Before any device work: the error names the option and the case."""
    assert bench_cli.main(["kernels", "--smoke", "--cases", "closeup,nope"]) == 2
    err = capsys.readouterr().err
    assert "--cases" in err and "nope" in err and "kernels:" not in err
