"""examples/engine_loop.py, reduced: a program driving epr like an engine (its own camera path,
a bouncing mirror ball), reading cube maps back only for the frames it saves."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

import epr
from epr.handover import DeviceCubemaps

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "engine_loop.py"


def _load():
    spec = importlib.util.spec_from_file_location("engine_loop", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.opencl
def test_engine_loop_reduced(tmp_path, monkeypatch, pytestconfig):
    from conftest import _device_specs
    monkeypatch.setenv("PYOPENCL_CTX", _device_specs(pytestconfig)[0])
    reads = []
    real = DeviceCubemaps.read
    monkeypatch.setattr(DeviceCubemaps, "read", lambda self, k: reads.append(k) or real(self, k))
    out = tmp_path / "eng"
    s = _load().main(["--frames", "5", "--size", "64x36", "--cube-res", "16", "--save-every", "2",
                      "--out", str(out), "--video", str(tmp_path / "e.mp4")])
    assert [x["frame"] for x in s["saved"]] == [0, 2, 4]
    assert len(reads) == s["cube_maps_read_back"] == 3  # one readback per saved frame, none otherwise
    assert json.loads((out / "summary.json").read_text())["frames"] == 5
    balls = [np.array(x["ball"]) for x in s["saved"]]
    assert all(np.linalg.norm(a - b) > 0.01 for a, b in zip(balls, balls[1:]))  # the ball moves
    for x in s["saved"]:
        assert Path(x["image"]).is_file()
        color, dist, exr = (Path(p) for p in x["cubemap"])
        assert color.name.endswith("_ball_color.ktx2") and exr.suffix == ".exr"
        data = dist.read_bytes()
        res = x["cube_res"]
        assert res == 16 and len(data) > 6 * res * res * 4
        d = np.frombuffer(data[-6 * res * res * 4:], "<f4").reshape(6, res, res)
        assert np.isfinite(d[3]).all()  # the floor or the room fills the ball's -Y face
    import av
    with av.open(str(tmp_path / "e.mp4")) as c:
        assert sum(1 for _ in c.decode(c.streams.video[0])) == 5


def test_example_scene_is_built_in_code():
    scene = _load().build_scene((32, 18))
    assert isinstance(scene, epr.scene.Scene)
    assert [scene.objects[i].name for i in scene.reflectors] == ["ball"]
