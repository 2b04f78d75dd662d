"""`epr render --out anim.mp4`: every frame streamed into one video (epr.export.VideoWriter)."""

from __future__ import annotations

import pytest

from epr import cli

av = pytest.importorskip("av")


def _probe(path):
    with av.open(str(path)) as c:
        frames = list(c.decode(c.streams.video[0]))
    return len(frames), frames[0].width, frames[0].height


@pytest.mark.opencl
def test_render_to_video(tmp_path, monkeypatch, pytestconfig):
    from conftest import _device_specs
    monkeypatch.setenv("PYOPENCL_CTX", _device_specs(pytestconfig)[0])  # the device under test
    out = tmp_path / "v" / "anim.mp4"
    rc = cli.main(["render", "--frames", "2:8", "--size", "48x36", "--cube-res", "8", "--quiet",
                   "--out", str(out), "--stats", str(tmp_path / "s.json")])
    assert rc == 0
    assert _probe(out) == (6, 48, 36)
    assert sorted(p.name for p in out.parent.iterdir()) == ["anim.mp4"]  # no temporary file, no sidecars
    import json
    st = json.loads((tmp_path / "s.json").read_text())
    frames = st["frames"] if isinstance(st, dict) else st
    assert [f["frame"] for f in frames] == list(range(2, 8)) and [f["video_frame"] for f in frames] == list(range(6))


@pytest.mark.parametrize("extra,words", [
    (["--out", "a_%04d.mp4"], "drop the frame-number field"),
    (["--out", "a.mp4", "--resume"], "cannot be resumed"),
    (["--out", "a.mp4", "--cluster", "local:1"], "written by one process"),
], ids=["pattern", "resume", "cluster"])
def test_video_out_refused(tmp_path, capsys, monkeypatch, extra, words):
    monkeypatch.chdir(tmp_path)
    rc = cli.main(["render", "--frames", "3", "--quiet", *extra])
    assert rc == 2
    assert words in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
