"""The README's examples run as written (issue 21), reduced in size; and what the README and
docs/ name exists (issue 18): its set-up is what CI runs, every command-line option and `epr.` name
it or a docs page uses is real, and every test its guarantees table cites is defined.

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


# ---- what the README and docs/ name exists ------------------------------------------------------

DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


def _doc_texts():
    return [(p.relative_to(REPO), p.read_text()) for p in DOCS]


def test_setup_is_what_ci_runs():
    """The promise at the top: two commands on a fresh machine, the first installing and rendering
    the embedded default scene, the second installing the test extras and running the tests; CI
    (.ci/run) runs the same two lines first, so the promise is checked on every run."""
    setup = re.search(r"^## Set up\b.*?\n(.*?)(?=^## )", README, re.S | re.M)
    assert setup, "README has no Set up section"
    lines = [b.strip() for b in blocks(setup.group(1), "sh")]
    assert len(lines) == 2 and all("\n" not in x for x in lines), lines
    assert lines[0].startswith("python3 -m venv .venv") and lines[0].endswith(".venv/bin/epr render"), lines[0]
    assert lines[1].endswith(".venv/bin/pytest") and "[test]" in lines[1], lines[1]
    ci = [x.strip() for x in (REPO / ".ci" / "run").read_text().splitlines()]
    ci = [x for x in ci if x and not x.startswith(("#", "set ", "cd ", "rm "))]
    assert ci[:2] == lines, f".ci/run starts with {ci[:2]}, the README says {lines}"


def _cli_options() -> set[str]:
    """Every option string of `epr` and its commands (tuning ones included), of `epr bench`'s
    benches and `bench/run_all.py`, and the suite's own pytest options (tests/conftest.py)."""
    import argparse
    import importlib.util

    from epr import cli
    from epr_bench import cli as bench_cli

    def walk(parser, out):
        for action in parser._actions:
            out.update(action.option_strings)
            if isinstance(action, argparse._SubParsersAction):
                for sub in action.choices.values():
                    walk(sub, out)
        return out

    conftest = (REPO / "tests" / "conftest.py").read_text()
    known = walk(cli.build_parser(show_all=True), set())
    for run in bench_cli.BENCHES.values():  # each bench module's own parser()
        walk(sys.modules[run.__module__].parser(), known)
    spec = importlib.util.spec_from_file_location("run_all", REPO / "bench" / "run_all.py")
    run_all = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_all)
    walk(run_all.parser(), known)
    return known | set(re.findall(r"addoption\(\s*\"(--[\w-]+)\"", conftest))


def test_every_option_named_exists():
    """An option the docs name and the command line lacks (the README once named `--cube-dir`) is
    a promise the program breaks: every `--option` in README.md and docs/*.md is one of `epr`'s
    (any command, `--help-all` included) or one of the test suite's."""
    known = _cli_options()
    assert "--cube-res" in known and "--epr-device" in known  # the collection works
    missing = []
    for path, text in _doc_texts():
        for name in sorted(set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", text))):
            if name not in known:
                missing.append(f"{path}: {name}")
    assert not missing, "options named in the docs that no command has: " + ", ".join(missing)


def _resolve(dotted: str):
    import importlib
    parts = dotted.split(".")
    obj = importlib.import_module(parts[0])
    for i, part in enumerate(parts[1:], start=1):
        if not hasattr(obj, part):
            obj = importlib.import_module(".".join(parts[:i + 1]))  # a submodule not imported by epr itself
        else:
            obj = getattr(obj, part)
    return obj


FILE_SUFFIXES = {"h", "cl", "py", "toml", "md", "json"}


def test_every_epr_name_exists():
    """Every `epr.X` (or `epr.module.X`) the README and docs/ use resolves to something real (a
    quoted "epr.x" is a string, such as an entry point group, and epr.h a file, not names)."""
    names = set()
    for path, text in _doc_texts():
        found = re.findall(r"(?<![\w/.\"-])epr\.[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*", text)
        names |= {(path, n) for n in found if n.rsplit(".", 1)[1] not in FILE_SUFFIXES}
    assert any(n == "epr.Renderer" for _, n in names)
    missing = []
    for path, name in sorted(names):
        try:
            _resolve(name)
        except (ImportError, AttributeError):
            missing.append(f"{path}: {name}")
    assert not missing, "names in the docs that epr does not have: " + ", ".join(missing)


def _guarantee_rows():
    body = section("Guarantees")
    rows = [r for r in body.splitlines() if r.startswith("|")]
    assert rows[0].replace(" ", "") == "|guarantee|tolerance|provedby|", rows[0]
    return [[c.strip() for c in r.strip("|").split("|")] for r in rows[2:]]


def _defined_tests(path: Path) -> set[str]:
    import ast
    tree = ast.parse(path.read_text())
    return {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")}


def test_guarantees_table_cites_defined_tests():
    """Each row of the guarantees table names at least one test, and every test it names is
    defined in that file of tests/ (a renamed or deleted test must take its row with it)."""
    rows = _guarantee_rows()
    assert len(rows) >= 10
    missing = []
    for guarantee, tolerance, proof in rows:
        cited = re.findall(r"`(test_\w+\.py)::(test_\w+)`", proof)
        assert cited and guarantee and tolerance, f"a row without a test: {guarantee!r}"
        for file, name in cited:
            path = REPO / "tests" / file
            if not path.is_file() or name not in _defined_tests(path):
                missing.append(f"{file}::{name}")
    assert not missing, "the guarantees table cites tests that do not exist: " + ", ".join(missing)
