"""bench/run_all.py's report: every bench's section survives a regeneration, and the paper's-regime
and ray-tracer targets are read from the benches' JSON (met / not met, the gap as a ratio)."""

import json
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "bench"))

import run_all  # noqa: E402


def _write(path, doc):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump(doc, f)


def test_regime_and_raypeer_targets(tmp_path):
    out = str(tmp_path)
    rows = [{"view": "table1", "size": 0.1, "resolution": "512x288", "epr_x_mvr": 5.0, "epr_x_vir": 2.5,
             "epr_wall_x_device": 1.20},
            {"view": "closeup", "size": 0.1, "resolution": "1024x576", "epr_x_mvr": 2.0, "epr_x_vir": 6.0,
             "epr_wall_x_device": 1.30},
            {"view": "full", "size": 1.0, "resolution": "512x288", "epr_x_mvr": 12.0, "epr_x_vir": 1.9,
             "epr_wall_x_device": 1.10}]
    _write(os.path.join(out, "regime", "table.json"), {"rows": rows})
    _write(os.path.join(out, "raypeer", "peer_raytrace.json"),
           {"rows": [{"view": "table1", "resolution": "512x288", "reflectors": 20,
                      "embree_rt_x_epr_wall": 1.5, "embree_cubes_x_eprw_wall": 30.0}]})
    lines = run_all.targets(out).splitlines()
    closeup = [ln for ln in lines if "closeup view" in ln]
    assert any("3× faster than MVR: 2.00× — **not met** (gap 1.50×)" in ln for ln in closeup)
    assert any("2× faster than VIR: 6.00× — **met**" in ln for ln in closeup)
    assert any("wall ≤ 1.25× its device time" in ln and "1.30× — **not met** (gap 1.04×)" in ln for ln in closeup)
    full = [ln for ln in lines if "the full-size room, size 1," in ln]
    assert any("2× faster than VIR: 1.90× — **not met** (gap 1.05×)" in ln for ln in full)
    assert any("1.10× — **met**" in ln for ln in full)
    # Table 1's own row carries only the wall target here (its speed targets are the table's)
    t1 = [ln for ln in lines if "Table 1's frame, size 0.1" in ln]
    assert len(t1) == 1 and "1.20× — **met**" in t1[0]
    ray = [ln for ln in lines if "table1 view, 512x288 eye" in ln]
    assert "1.50× — **not met** (gap 1.33×)" in ray[0] and "30.00× — **met**" in ray[1]


def test_report_keeps_every_section(tmp_path):
    """Regenerated from the committed bench/out, the report has a section for every bench (run or
    "(not run)"), the paper's regime, both ray-tracer peers and the error floor among them."""
    path = tmp_path / "RESULTS.md"
    run_all.write_report(os.path.join(ROOT, "bench", "out"), str(path))
    text = path.read_text()
    for title, _ in run_all.BENCHES.values():
        assert f"## {title}\n" in text
    assert "### Why the error floor: the ideal cube map decomposed" in text
    assert "## Portability: PoCL, Intel's CPU runtime, Oclgrind" in text


@pytest.mark.parametrize("name", sorted(run_all.BENCHES))
def test_smoke_args_keep_what_is_measured(name):
    args = run_all.BENCHES[name][1]
    smoke = run_all.smoke_args(args)
    assert smoke[:2] == [args[0], "--smoke"]
    for flag, takes_value in run_all.SMOKE_KEEPS.items():
        if flag in args:
            i = smoke.index(flag)
            if takes_value:
                assert smoke[i + 1] == args[args.index(flag) + 1]
