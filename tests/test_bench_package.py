"""The benchmarks as a package beside the product: `epr_bench` depends on `epr`, never the reverse;
no module of either is part of an import cycle; `epr bench` reaches the benchmarks through the
`epr.commands` entry point group and says clearly when they are absent; the ablation's rows come
from the tuning registry; the benches' first-frame check against Embree catches a wrong cube map.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import importlib.metadata
import importlib.util
import pkgutil
from pathlib import Path

import pytest

import epr
import epr_bench
from epr import cli

PACKAGES = (epr, epr_bench)


def all_modules() -> dict[str, Path]:
    """Every module of epr and epr_bench: name -> source file. Each must import, too (but a
    package's __main__ runs its command line when imported: it is only read)."""
    out = {}
    for pkg in PACKAGES:
        out[pkg.__name__] = Path(pkg.__file__)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{pkg.__name__}."):
            if not info.name.endswith(".__main__"):
                importlib.import_module(info.name)
            out[info.name] = Path(importlib.util.find_spec(info.name).origin)
    return out


def imported_modules(name: str, path: Path, known) -> set[str]:
    """The modules of `known` that module `name` imports anywhere in its body (function-level
    imports are dependencies too). `from PKG import NAME` is the submodule PKG.NAME when there is
    one, else PKG; an import of a module's attribute counts as the module."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of `graph` (module -> modules it imports) as a path [a, b, ..., a], or None."""
    state = {}  # absent: unvisited, 1: on the current path, 2: done
    path: list[str] = []

    def visit(m):
        state[m] = 1
        path.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                return path[path.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        path.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


@pytest.fixture(scope="module")
def modules():
    return all_modules()


@pytest.fixture(scope="module")
def graph(modules):
    return {m: imported_modules(m, p, modules) for m, p in modules.items()}


def test_cycle_finder_finds_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"x": {"y"}, "y": {"y"}}) == ["y", "y"]


def test_import_graph_parsing(graph):
    """Relative, absolute and function-level imports are all read (the graph test sees them)."""
    g = graph
    assert {"epr_bench.common", "epr_bench.sweep", "epr_bench.tradeoff_cluster",
            "epr.device"} <= g["epr_bench.tradeoff"]
    assert {"epr_bench.table", "epr_bench.ablation", "epr.errors"} <= g["epr_bench.cli"]
    assert {"epr.errors", "epr.generators"} <= g["epr.scene"]  # `from epr.generators import ...`
    assert {"epr.errors", "epr.techniques", "epr.renderer"} <= g["epr.raytrace"]  # relative; Frame in a function


def test_no_import_cycles(graph):
    assert len(graph) > 30  # both packages were walked
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_epr_never_names_the_benchmarks(graph, modules):
    assert not [(m, n) for m, deps in graph.items() if m.split(".")[0] == "epr" for n in deps
                if n.split(".")[0] == "epr_bench"]
    # not even as a string (importlib.import_module("epr_bench...")): epr finds them by entry point
    named = [p for m, p in modules.items() if m.split(".")[0] == "epr" and "epr_bench" in p.read_text()]
    assert not named, named


# --------------------------------------------------------------------------------------------
# `epr bench` through the entry point
# --------------------------------------------------------------------------------------------

def test_epr_bench_reaches_the_benchmarks(capsys):
    (ep,) = importlib.metadata.entry_points(group=cli.COMMANDS, name="bench")
    assert ep.load() is epr_bench.cli.main
    assert cli.main(["bench", "--help"]) == 0
    assert "epr bench ablation" in capsys.readouterr().out
    assert cli.main(["bench", "nope"]) == 2
    assert "unknown benchmark 'nope'" in capsys.readouterr().err


def test_epr_bench_when_the_registered_module_is_gone(monkeypatch, capsys):
    gone = importlib.metadata.EntryPoint(name="bench", value="epr_bench_removed.cli:main", group=cli.COMMANDS)
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda **kw: [gone])
    assert cli.main(["bench", "table"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("epr: error: bench:") and "epr_bench_removed" in err and "pip install -e ." in err


def test_epr_bench_passes_on_errors_inside_the_benchmarks(monkeypatch):
    """A module the benchmarks import that is missing is not "the benchmarks are not installed"."""
    broken = importlib.metadata.EntryPoint(name="bench", value="epr_bench.cli:main", group=cli.COMMANDS)

    def load(self):
        raise ModuleNotFoundError("No module named 'matplotlib'", name="matplotlib")
    monkeypatch.setattr(importlib.metadata.EntryPoint, "load", load)
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda **kw: [broken])
    with pytest.raises(ModuleNotFoundError, match="matplotlib"):
        cli.main(["bench", "table"])


# --------------------------------------------------------------------------------------------
# the ablation's rows
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class FakeKnob:
    """The fields of epr.tuning.Knob the ablation reads."""

    name: str
    doc: str
    techniques: tuple
    ablation: tuple


def test_ablation_rows_from_a_registry():
    from epr_bench.ablation import POINTS, WRITTEN_ROWS, variants
    registry = {"splat_lanes": FakeKnob("splat_lanes", "points per work item", ("vir", "epr"), (1, 8)),
                "early_z": FakeKnob("early_z", "read before the atomic", ("vir", "epr", "raytrace"), (False,)),
                "view_cull": FakeKnob("view_cull", "skip groups outside a view", ("mvr",), (False,))}
    rows = variants(registry)
    got = [(v.technique, v.label) for v in rows]
    # per technique: the default, the registry's rows in its order, then the written rows of other settings
    first_written = next(v for v in WRITTEN_ROWS if v.technique == "epr" and v.setting not in registry)
    assert got[:5] == [("epr", "default"), ("epr", "splat_lanes 1"), ("epr", "splat_lanes 8"), ("epr", "early_z off"),
                       ("epr", first_written.label)]
    assert [t for t, _ in got] == sorted((t for t, _ in got), key=("epr", "vir", "mvr").index)
    assert got[-2:] == [("mvr", "default"), ("mvr", "view_cull off")]
    assert len(got) == len(set(got))
    for v in rows:
        if v.setting in registry:
            assert v.expected == registry[v.setting].doc
    # no written row survives for a registered setting; every other written row does
    written = [v for v in rows if v.setting and v.setting not in registry]
    assert written == [v for v in WRITTEN_ROWS if v.setting not in registry]
    # EPR's point-only knobs are read on its points path; VIR's, and EPR's other knobs, are not
    by = {(v.technique, v.label): v.knobs for v in rows}
    assert by[("epr", "splat_lanes 1")] == {**POINTS, "splat_lanes": 1}
    assert by[("vir", "splat_lanes 1")] == {"splat_lanes": 1}
    assert by[("epr", "early_z off")] == {"early_z": False}
    assert by[("epr", "default")] == {}


def test_ablation_rows_from_the_registry():
    """Every registered knob's ablation values, once per technique that reads it; the written rows
    are only the settings the registry does not hold."""
    from epr.tuning import KNOBS
    from epr_bench.ablation import WRITTEN_ROWS, variants
    assert not [v for v in WRITTEN_ROWS if v.setting in KNOBS]
    rows = variants(KNOBS)
    got = {(v.technique, v.setting, v.value) for v in rows}
    want = {(t, k.name, value) for k in KNOBS.values() for t in k.techniques for value in k.ablation}
    assert want <= got and len(got) == len(rows)
    assert {("epr", "lod_tolerance 0.025"), ("epr", "lod_tolerance 1"), ("epr", "fused on"),
            ("epr", "direct_centers 64"), ("vir", "vir_edge_test off")} <= {(v.technique, v.label) for v in rows}


# --------------------------------------------------------------------------------------------
# the benches' first-frame check: MVR against Embree (epr.raytrace), independent of epr's cube faces
# --------------------------------------------------------------------------------------------

def test_reference_check_catches_a_wrong_cube_face(device):
    pytest.importorskip("embreex")
    from epr_bench import common
    scene = common.breakfast(2, 0.01, (64, 36), 2)
    f = common.renderer(scene, "mvr", device, (64, 36), adaptive=False, cube_res=common.VERIFY_RES).render(
        0, read_cubemaps=True)
    good = common.reference_check(scene, 0, f)
    assert good["maps"] == 2 and good["texels"] > 0 and good["agree"] >= common.REFERENCE_AGREE_MIN, good
    # MVR with its +X and -X faces exchanged: a cube-face convention bug shared by nothing Embree uses
    swapped = dataclasses.replace(f, cubemaps=[c[[1, 0, 2, 3, 4, 5]] for c in f.cubemaps])
    bad = common.reference_check(scene, 0, swapped)
    assert bad["agree"] < common.REFERENCE_AGREE_MIN, bad
