"""Smoke run of `epr bench peer` (the OpenGL peer, bench/peers/opengl.py).

Skips, saying why, where moderngl or a headless EGL/OpenGL 4.5 driver is missing (install the
`peer` extra and the Debian packages libegl1 libegl-mesa0 libgl1-mesa-dri), so CI without them
stays green.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from epr_bench import cli as bench_cli
from epr_bench import peer as bench_peer


@pytest.fixture(scope="module")
def peer_module():
    try:
        mod = bench_peer.load_peer_module()
    except bench_peer.PeerUnavailableError as e:
        pytest.skip(f"OpenGL peer not found: {e}")
    try:
        ctx = mod.create_context("egl")
    except mod.PeerUnavailable as e:
        pytest.skip(f"OpenGL peer unavailable (needs `pip install moderngl` and apt packages libegl1 "
                    f"libegl-mesa0 libgl1-mesa-dri): {e}")
    ctx.release()
    return mod


def test_peer_smoke(peer_module, tmp_path, capsys):
    rc = bench_cli.main(["peer", "--smoke", "--out-dir", str(tmp_path)])
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert "| OpenGL peer |" in out.out
    doc = json.loads((tmp_path / "peer.json").read_text())
    assert doc["bench"] == "peer" and doc["env"]["device"]
    row = doc["rows"][0]
    assert row["gl"]["renderer"]
    assert row["verification"]["peer"]["agree"] >= bench_peer.PEER_AGREE_MIN
    assert row["median"]["peer@fixed"]["gl_ms"] > 0
    assert (tmp_path / "peer.csv").stat().st_size > 0


def test_peer_refuses_wrong_result(peer_module, monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(bench_peer, "PEER_AGREE_MIN", 1.01)  # nothing can agree this well
    assert bench_cli.main(["peer", "--smoke", "--out-dir", str(tmp_path)]) == 1
    assert "refusing to time" in capsys.readouterr().err
    assert not (tmp_path / "peer.json").exists()


def test_face_table_matches_epr(peer_module):
    """The peer's own GL cube-map table and culling agree with epr's cubemap module."""
    from epr.cubemap import FACE_AXES, cubemap_directions
    np.testing.assert_array_equal(peer_module.GL_CUBE_AXES, FACE_AXES)
    d = cubemap_directions(4)
    for f in range(6):
        # every texel direction of face f projects inside face f's clip volume
        p = peer_module.face_projection(f, 0.1, 10.0)
        clip = np.einsum("ij,nj->ni", p[:, :3], d[f].reshape(-1, 3) * 5.0) + p[:, 3]
        ndc = clip[:, :3] / clip[:, 3:]
        assert np.all(np.abs(ndc) <= 1.0)
        assert peer_module.sphere_in_face(f, d[f, 0, 0] * 5.0, 0.01, 0.1)
        assert not peer_module.sphere_in_face(f, -d[f, 0, 0] * 5.0, 0.01, 0.1)
