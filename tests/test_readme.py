"""The README's examples run as written (issue 21), reduced in size.

Every `.venv/bin/epr ...` line of the Rendering and cluster sections runs through the real `epr`
script in a scratch directory laid out like the repository's root (`scenes/` and `.venv` linked
to the real ones), and the Python API block runs with `exec`. What is reduced, and how:

- `breakfast` is a file of that name in the scratch directory (the scene argument takes a file
  before a shipped name): the shipped breakfast room with 3 mirrors at size 0.02 and a 96x54
  camera, instead of 20 mirrors at full size;
- each render gets `--size 96x54 --cube-res 16 --max-cube-res 32` appended (the last value of an
  option wins), and `--frames 24` / `0:240` become 2 frames;
- the scheduler address `tcp://scheduler:8786` is a LocalCluster's started here.

Each command must exit 0 and write what it names.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from test_cli import device_under_test

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()
REDUCE = ["--size", "96x54", "--cube-res", "16", "--max-cube-res", "32"]


def section(title: str) -> str:
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## )", README, re.S | re.M)
    assert m, f"README has no section {title!r}"
    return m.group(1)


def blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, re.S)


def commands(title: str) -> list[str]:
    """The `.venv/bin/epr` lines of a section's sh blocks, comments dropped."""
    out = []
    for b in blocks(section(title), "sh"):
        for line in b.splitlines():
            line = line.split(" # ")[0].strip()
            if line.startswith(".venv/bin/epr "):
                out.append(line)
    return out


@pytest.fixture
def root(tmp_path, pytestconfig, monkeypatch):
    """A scratch directory shaped like the repository's root, with the reduced breakfast room."""
    (tmp_path / "scenes").symlink_to(REPO / "scenes")
    (tmp_path / ".venv").symlink_to(Path(sys.executable).resolve().parents[1]
                                    if not (REPO / ".venv").exists() else REPO / ".venv")
    text = (REPO / "scenes" / "breakfast.toml").read_text()
    text = re.sub(r"(?m)^reflectors = \d+", "reflectors = 3", text)
    text = re.sub(r"(?m)^size = [0-9.]+", "size = 0.02", text)
    text = re.sub(r"(?m)^resolution = \[\d+, \d+\]", "resolution = [96, 54]", text)
    assert "reflectors = 3" in text and "size = 0.02" in text
    (tmp_path / "breakfast").write_text(text)
    monkeypatch.setenv("PYOPENCL_CTX", device_under_test(pytestconfig))
    return tmp_path


def reduced(line: str, scheduler: str | None = None) -> list[str]:
    argv = shlex.split(line)
    epr = Path(sys.executable).with_name("epr")
    argv[0] = str(epr) if epr.is_file() else argv[0]
    for i, a in enumerate(argv):
        if argv[i - 1] == "--frames":
            argv[i] = "0:2" if ":" in a else "2"
        if a.startswith("tcp://") and scheduler is not None:
            argv[i] = scheduler
    if len(argv) > 1 and argv[1] == "render":
        argv += REDUCE
    return argv


def run(argv, cwd):
    import time
    t0 = time.perf_counter()
    p = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=600, env=dict(os.environ))
    print(f"{time.perf_counter() - t0:.1f} s: {' '.join(argv[1:])}")
    assert p.returncode == 0, f"{' '.join(argv)}\n{p.stderr}"
    assert "Traceback" not in p.stderr
    return p


def test_rendering_examples(root):
    lines = commands("Rendering")
    assert len(lines) == 5 and all("--cube-dir" not in x for x in lines)
    for line in lines:
        p = run(reduced(line), root)
        if " render" in line:
            assert p.stdout.startswith("epr: "), p.stdout
    assert (root / "out" / "frame.png").is_file()
    assert sorted(x.name for x in (root / "out").glob("f_*.exr")) == ["f_0000.exr", "f_0001.exr"]
    stats = json.loads((root / "out" / "stats.json").read_text())
    assert [f["frame"] for f in stats["frames"]] == [0, 1]
    assert any((root / "out" / "cubes").glob("cube_0000_*.png"))


SCHEDULER = """
import sys, distributed
if __name__ == "__main__":
    c = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None)
    print(c.scheduler_address, flush=True)
    sys.stdin.read()  # until the test closes our stdin
    c.close()
"""


def test_cluster_examples(root):
    pytest.importorskip("distributed")
    lines = commands("Rendering on a cluster")
    assert len(lines) == 3
    first = run(reduced(lines[0]), root)
    assert "2 frames" in first.stdout
    done = sorted(x.name for x in (root / "out").glob("f_*.png"))
    assert done == ["f_0000.png", "f_0001.png"]
    # a running scheduler at an address, in a process of its own (as a user's would be)
    (root / "scheduler.py").write_text(SCHEDULER)
    sched = subprocess.Popen([sys.executable, "scheduler.py"], cwd=root, stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        address = sched.stdout.readline().strip()
        assert address.startswith("tcp://"), address
        before = (root / "out" / "f_0000.png").stat().st_mtime_ns
        second = run(reduced(lines[1], scheduler=address), root)
        assert "2 frames" in second.stdout and "skipped" not in second.stdout
        assert (root / "out" / "f_0000.png").stat().st_mtime_ns != before  # rendered again, not reused
    finally:
        sched.stdin.close()
        sched.wait(timeout=60)
    last = run(reduced(lines[2]), root)
    assert "2 already complete and skipped, 0 rendered" in last.stdout, last.stdout


def test_python_api_example(root, monkeypatch):
    monkeypatch.chdir(root)
    code = blocks(section("Python API"), "python")
    assert len(code) == 1
    assert "cubemap_directions(256)" not in code[0] and '"holes"' not in code[0]
    env = {}
    exec(compile(code[0], "README.md: Python API", "exec"), env)
    frame, k = env["frame"], env["k"]
    assert frame.cubemaps[k].shape[-1] == frame.stats["cube_res"][k] > 0
    assert env["dirs"].shape == (6, frame.stats["cube_res"][k], frame.stats["cube_res"][k], 3)
    for key in ("points", "texels", "reflective_pixels", "empty_lookups", "wall_ms", "cube_res"):
        assert key in frame.stats, key
