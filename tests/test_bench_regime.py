"""Smoke runs of the paper's-regime benches (issue #20): Table 1's extra rows and the Embree peer
(`epr bench peer --raytrace`), tiny scenes; the peer's verification must pass and its ratios be
there, and without embreex it is skipped with a message."""

from __future__ import annotations

import builtins
import json

import pytest

from epr_bench import cli as bench_cli


def test_table_closeup_row(tmp_path, capsys):
    rc = bench_cli.main(["table", "--smoke", "--reflectors", "1", "--rows", "closeup", "--out-dir", str(tmp_path)])
    assert rc == 0, capsys.readouterr().err
    rows = json.loads((tmp_path / "table.json").read_text())["rows"]
    assert [r["view"] for r in rows] == ["table1", "closeup"]
    assert all(r["epr_wall_x_device"] >= 1.0 for r in rows)  # wall includes the device time


def test_table_unknown_row_is_an_input_error(capsys):
    assert bench_cli.main(["table", "--rows", "sideways"]) == 2
    assert "--rows" in capsys.readouterr().err


def test_raytrace_peer_smoke(tmp_path, capsys):
    pytest.importorskip("embreex")
    rc = bench_cli.main(["peer", "--raytrace", "--smoke", "--out-dir", str(tmp_path)])
    assert rc == 0, capsys.readouterr().err
    row = json.loads((tmp_path / "peer_raytrace.json").read_text())["rows"][0]
    assert row["verification"]["embree_rt_agree_1lsb"] >= 0.99 and row["verification"]["embree_cube_agree"] >= 0.99
    for k in ("embree_rt_x_epr_wall", "embree_cubes_x_eprw_wall", "epr_wall_x_device"):
        assert row[k] > 0
    assert row["median"]["embree_cubes"]["rays"] == 6 * 32 * 32 * row["reflectors"]


def test_raytrace_peer_without_embreex_is_skipped(monkeypatch, capsys):
    real = builtins.__import__

    def no_embreex(name, *a, **k):
        if name == "embreex" or name.startswith("embreex."):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_embreex)
    assert bench_cli.main(["peer", "--raytrace", "--smoke"]) == 0
    assert "skipped" in capsys.readouterr().err
