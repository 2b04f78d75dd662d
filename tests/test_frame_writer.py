"""Sequences write frame N's files on a thread while frame N+1 renders (frames.BackgroundWriter):
results come back in order, and a failed write stops the run as any error does (exit 2, no
half-written file, nothing written after it)."""

from __future__ import annotations

import os
import threading

import pytest

from epr import output
from epr.errors import InputError
from epr.frames import BackgroundWriter
from test_cli import FAST, no_temp_files, run, scene  # noqa: F401  (fixtures and helpers)
from test_cli import _in_tmp  # noqa: F401


def test_writes_run_on_another_thread_in_order():
    threads = []

    def write(i):
        threads.append(threading.current_thread())
        return i

    with BackgroundWriter(depth=1) as w:
        got = []
        for i in range(6):
            w.submit(write, i)
            got += w.completed()
        got += w.finish()
    assert got == list(range(6))
    assert all(t is not threading.main_thread() for t in threads)


def test_a_failed_write_stops_the_rest_and_reaches_the_caller():
    written = []

    def write(i):
        if i == 2:
            raise OSError(28, "No space left on device")
        written.append(i)
        return i

    w = BackgroundWriter(depth=8)
    with pytest.raises(OSError, match="No space"):
        with w:
            for i in range(6):
                w.submit(write, i)
            w.finish()
    assert written == [0, 1]


def test_sequence_write_error_is_exit_2_with_nothing_half_written(capsys, tmp_path, scene, monkeypatch):  # noqa: F811
    real = output.write_image

    def failing(path, image):
        if path.endswith("frame_0001.png"):
            raise InputError("--out", "cannot write frame_0001.png: disk full (simulated)")
        real(path, image)

    monkeypatch.setattr(output, "write_image", failing)
    rc, _, se = run(capsys, "render", scene, *FAST, "--frames", "4", "--quiet")
    assert rc == 2
    assert "disk full (simulated)" in se and "Traceback" not in se
    files = sorted(os.listdir(tmp_path / "out"))
    assert "frame_0000.png" in files and "frame_0001.png" not in files
    assert "frame_0002.png" not in files and "frame_0003.png" not in files
    assert no_temp_files(tmp_path)


def test_compact_sidecar_json_holds_the_same_values():
    import json

    import numpy as np
    data = {"a": np.float64(1.5), "b": np.int64(3), "c": np.array([1, 2]), "d": [np.bool_(True), (1, 2.0)],
            "e": {"x": np.float32(0.1)}, "f": None, 7: "int key", "g": np.float32("inf"), "h": [float("nan")]}
    assert json.loads(output._dumps(data, None)) == json.loads(output._dumps(data, 2))
    assert json.loads(output._dumps({"x": np.float32(0.1)}, None)) == {"x": float(np.float32(0.1))}


def test_stats_are_streamed_on_the_writer_thread_in_frame_order(capsys, tmp_path, scene, monkeypatch):  # noqa: F811
    import json
    import threading
    added = []
    real = output.JsonFramesWriter.add

    def add(self, st):
        added.append((st["frame"], threading.current_thread() is threading.main_thread()))
        real(self, st)

    monkeypatch.setattr(output.JsonFramesWriter, "add", add)
    rc, _, se = run(capsys, "render", scene, *FAST, "--frames", "0:3", "--stats", "s.json", "--quiet")
    assert rc == 0, se
    assert added == [(0, False), (1, False), (2, False)]
    # resumed: the finished frames' stats (read back, not rendered) keep their place in the order
    added.clear()
    rc, _, se = run(capsys, "render", scene, *FAST, "--frames", "0:5", "--stats", "s.json", "--resume", "--quiet")
    assert rc == 0, se
    assert [f for f, _ in added] == [0, 1, 2, 3, 4] and not any(main for _, main in added)
    frames = json.loads((tmp_path / "s.json").read_text())["frames"]
    assert [st["frame"] for st in frames] == [0, 1, 2, 3, 4]
