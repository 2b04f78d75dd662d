"""The README's backend example ("Python API: driving epr from your program") runs as written."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
TITLE = "## Python API: driving epr from your program\n"


def _block():
    start = README.index(TITLE)
    body = README[start + len(TITLE):]
    body = body[:body.index("\n## ")]
    code = re.findall(r"```python\n(.*?)```", body, re.S)
    assert len(code) == 1
    return code[0]


def test_backend_example_is_short():
    lines = [ln for ln in _block().splitlines() if ln.strip()]
    assert len(lines) <= 14, len(lines)
    assert README.index(TITLE) < README.index("\n## Python API\n")  # backend use first


@pytest.mark.opencl
def test_backend_example_runs_as_written(tmp_path, monkeypatch, pytestconfig):
    from conftest import _device_specs
    monkeypatch.setenv("PYOPENCL_CTX", _device_specs(pytestconfig)[0])
    monkeypatch.chdir(tmp_path)
    env = {}
    exec(compile(_block(), "README.md: Python API: driving epr from your program", "exec"), env)
    frame, maps = env["frame"], env["maps"]
    assert frame.image.shape == (120, 160, 3) and frame.cubemaps == []  # nothing read back but the one map
    assert maps.valid and maps.slots[0].name == "ball" and maps.slots[0].res == 64
    data = (tmp_path / "out" / "ball_distance.ktx2").read_bytes()
    d = np.frombuffer(data[-6 * 64 * 64 * 4:], "<f4").reshape(6, 64, 64)
    assert np.isfinite(d[3]).mean() > 0.5  # the floor below the ball
    assert (tmp_path / "out" / "ball_color.ktx2").is_file()
