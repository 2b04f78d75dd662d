"""bench/backend.py at smoke size: it verifies before timing and prints every variant's row."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench" / "backend.py"


@pytest.mark.opencl
def test_backend_bench_smoke(tmp_path, monkeypatch, pytestconfig, capsys):
    from conftest import _device_specs
    monkeypatch.setenv("PYOPENCL_CTX", _device_specs(pytestconfig)[0])
    spec = importlib.util.spec_from_file_location("bench_backend", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main(["--size", "48x36", "--cube-res", "8", "--frames", "2", "--warmup", "1", "--json",
              str(tmp_path / "b.json")])
    table = capsys.readouterr().out
    for tech in ("mvr", "epr"):
        for v in (*mod.VARIANTS, "reading every cube map back alone", "building and checking Camera + Poses alone"):
            assert f"| {tech} | {v}" in table, (tech, v)
    d = json.loads((tmp_path / "b.json").read_text())
    assert all(len(d["techniques"]["epr"]["rows"][v]["wall_ms"]) == 2 for v in mod.VARIANTS)
    assert d["techniques"]["epr"]["readback_bytes"] == 2 * 6 * 8 * 8 * 8  # two maps of 8² words
