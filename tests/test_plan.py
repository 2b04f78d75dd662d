"""The tuning registry and the kernel plan: validation, precedence, the macros the kernels read,
the plan's stats and `epr devices --plan`, the CLI's tuning options and docs/tuning.md."""

from __future__ import annotations

import json
import pickle
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import epr
from epr import cli
from epr.config import RenderConfig
from epr.device import Capabilities, Features, kernel_dir
from epr.errors import InputError
from epr.plan import CAPABILITY_MACROS, FAMILIES, FAMILY_FILES, MACRO_FAMILIES, PASS_MACRO, KernelPlan, capability_options
from epr.tuning import DIRECT_ALL, DIRECT_SMALL, KNOBS, PER_DEVICE, Tuning, markdown, option

from knobs import points_path

ROOT = Path(__file__).resolve().parents[1]


def fake_device(kind="gpu", int64_atomics=True, optimized=True):
    """What KernelPlan.resolve reads of a device, without OpenCL."""
    caps = Capabilities(name=f"fake {kind}", platform="fake", kind=kind, int64_atomics=int64_atomics,
                        global_mem_bytes=1 << 30, max_alloc_bytes=1 << 28, max_work_group_size=256, compute_units=4)
    features = Features(compiler="clang 15", opencl_c=120, clang_math=True, clang_vectors=False, clang_cas=True,
                        ctz=True, optimized=optimized)
    return SimpleNamespace(caps=caps, features=features)


# ---- validation ----

@pytest.mark.parametrize("name,value,words", [
    ("early_z", 1, ["early_z", "True or False", "1"]),
    ("splat_lanes", 4, ["splat_lanes", "4", "1, 8"]),
    ("splat_lanes", 8.0, ["splat_lanes", "integer"]),
    ("work_group", 2000, ["work_group", "[0, 1024]", "2000"]),
    ("direct_centers", -1, ["direct_centers", f"[0, {DIRECT_ALL}]"]),
    ("atomics", "32", ["atomics", "'32'", "auto, 64, fallback"]),
    ("atomics", 64, ["atomics", "str"]),
])
def test_knob_values_are_checked_against_the_registry(name, value, words):
    for make in (lambda: RenderConfig().with_(**{name: value}), lambda: RenderConfig(**{name: value}),
                 lambda: RenderConfig(tuning={name: value}), lambda: RenderConfig().merged(**{name: value})):
        with pytest.raises(InputError) as e:
            make()
        assert e.value.source == name
        for w in words:
            assert w in str(e.value), (w, str(e.value))


def test_unknown_knob_is_an_input_error():
    with pytest.raises(InputError) as e:
        RenderConfig(tuning={"frobnicate": 1})
    assert "frobnicate" in str(e.value) and "early_z" in str(e.value)
    with pytest.raises(InputError) as e:
        RenderConfig().merged(frobnicate=1)
    assert "unknown option" in str(e.value) and "frobnicate" in str(e.value)


def test_cli_names_the_option_of_a_bad_knob(capsys):
    rc = cli.main(["render", "--splat-lanes", "3", "--out", "/nonexistent-dir-for-test/x.png"])
    assert rc == cli.EXIT_USAGE
    err = capsys.readouterr().err
    assert "--splat-lanes" in err and "1, 8" in err


# ---- the config holds intent and the knobs the user set ----

def test_tuning_is_frozen_hashable_and_picklable():
    base = dict(RenderConfig().tuning)  # what this run's --epr-config forces (usually nothing)
    a = RenderConfig(technique="epr", early_z=False, splat_lanes=1)
    b = RenderConfig(technique="epr").with_(splat_lanes=1, early_z=False)
    assert a == b and hash(a) == hash(b) and {a: 1}[b] == 1
    assert list(a.tuning) == [n for n in KNOBS if n in {*base, "early_z", "splat_lanes"}]  # the registry's order
    assert pickle.loads(pickle.dumps(a)) == a
    if "early_z" not in base:
        assert a.with_(early_z=None).tuning == Tuning({**base, "splat_lanes": 1})  # None: the plan's choice again
    with pytest.raises(TypeError):
        a.tuning["early_z"] = True
    assert not hasattr(a, "early_z")  # knobs are read from the plan, not the config
    assert json.loads(json.dumps(a.describe()))["tuning"] == {**base, "splat_lanes": 1, "early_z": False}


def _unforced_bool_knob() -> str:
    base = RenderConfig().tuning
    name = next((n for n in ("early_z", "reach_cull", "view_cull", "lod_per_map") if n not in base), None)
    if name is None:
        pytest.skip("this run's --epr-config forces every candidate knob")
    return name


def test_merged_routes_knob_keywords_and_refuses_conflicts():
    name = _unforced_bool_knob()
    c = RenderConfig(technique="vir").merged(**{name: False}, cube_res=32)
    assert c.tuning == {**RenderConfig().tuning, name: False} and c.cube_res == 32
    assert c.merged(**{name: False}) == c  # the same value twice is no conflict
    with pytest.raises(InputError) as e:
        c.merged(**{name: True})
    assert f"{name}=True conflicts with config.{name}=False" in str(e.value)


@pytest.mark.opencl
def test_renderer_leaves_the_users_config_alone(device, room_scene):
    cfg = RenderConfig(technique="epr", cube_res=8).with_(fused=True)
    r = epr.Renderer(room_scene, config=cfg, device=device, size=(16, 12))
    assert r.config == cfg  # nothing per device written into it
    assert r.plan.fused is True and r.plan.sources["fused"] == "user"


# ---- precedence: user > device > default ----

@pytest.mark.parametrize("kind", ["cpu", "gpu"])
def test_precedence_user_device_default(kind):
    dev = fake_device(kind)
    forced = RenderConfig().tuning  # a run's --epr-config forces some knobs: the user's, here
    plan = KernelPlan.resolve(RenderConfig(technique="epr"), dev)
    for name, knob in KNOBS.items():
        if name in forced:
            assert (plan.values[name], plan.sources[name]) == (forced[name], "user")
        elif knob.default is PER_DEVICE:
            assert (plan.values[name], plan.sources[name]) == (knob.per_device(dev.caps), "device")
        else:
            assert (plan.values[name], plan.sources[name]) == (knob.default, "default")
    if "direct_centers" not in forced:
        assert plan.direct_centers == (DIRECT_ALL if kind == "cpu" else DIRECT_SMALL)
    mine = KernelPlan.resolve(RenderConfig(technique="epr", direct_centers=7, early_z=False, work_group=32), dev)
    assert (mine.direct_centers, mine.early_z, mine.work_group) == (7, False, 32)
    assert {mine.sources[n] for n in ("direct_centers", "early_z", "work_group")} == {"user"}


def test_atomics_resolve_per_device():
    plan = KernelPlan.resolve(RenderConfig(atomics="auto"), fake_device(int64_atomics=False))
    assert not plan.use64 and plan.passes == (1, 2)
    assert plan.macros("raster", 2)[PASS_MACRO] == 2 and plan.macros("raster")["EPR_ATOMICS64"] == 0
    plan = KernelPlan.resolve(RenderConfig(atomics="auto"), fake_device(int64_atomics=True))
    assert plan.use64 and plan.passes == (1,) and PASS_MACRO not in plan.macros("raster")
    with pytest.raises(ValueError):
        plan.macros("raster", 2)  # a pass this plan does not draw
    with pytest.raises(InputError) as e:
        KernelPlan.resolve(RenderConfig(atomics="64"), fake_device(int64_atomics=False))
    assert "no 64-bit atomics" in str(e.value)


def test_epr_path_and_kernels_by_name(unforced):
    dev = fake_device("gpu")
    path = {dc: KernelPlan.resolve(RenderConfig(technique="epr", direct_centers=dc), dev).epr_path
            for dc in (0, DIRECT_SMALL, DIRECT_ALL)}
    assert path == {0: "points", DIRECT_SMALL: "direct texels and points", DIRECT_ALL: "direct texels"}
    assert KernelPlan.resolve(RenderConfig(technique="vir"), dev).epr_path is None
    fused = KernelPlan.resolve(RenderConfig(technique="vir", fused=True), dev).cube_map_kernels()
    assert fused == ["vir_generate_splat"]  # gpu: splat_lanes 1
    cpu_fused = KernelPlan.resolve(RenderConfig(technique="vir", fused=True), fake_device("cpu"))
    assert cpu_fused.cube_map_kernels() == ["vir_generate_splat8"]
    assert cpu_fused.point_program() == "points_vir_lanes8.cl"
    assert KernelPlan.resolve(RenderConfig(technique="mvr"), dev).cube_map_kernels() == ["raster_color"]
    epr_kernels = KernelPlan.resolve(RenderConfig(technique="epr", fused=False, read_mask=True), dev).cube_map_kernels()
    assert epr_kernels == ["epr_group_reads", "epr_count_points", "scan", "epr_emit_points", "epr_splat_points"]


# ---- the macros the kernels read ----

def _kernel_sources() -> dict[str, str]:
    # comments out: prose may name a macro that no code reads
    strip = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)
    return {p.name: strip.sub(" ", p.read_text()) for p in sorted(Path(kernel_dir()).glob("*.[ch]*"))
            if p.suffix in (".cl", ".h")}


def test_every_macro_a_kernel_reads_is_planned_or_defined():
    """Each EPR_* name in the kernels is a registered knob's macro, a capability macro
    (Features), the fallback's pass, or a constant the sources #define themselves (knob macros excepted: the plan passes them)."""
    sources = _kernel_sources()
    assert {"points_epr.cl", "points_vir.cl", "knobs.h", "epr.h"} <= set(sources)
    read = {m for text in sources.values() for m in re.findall(r"\bEPR_[A-Z0-9_]+\b", text)}
    knob_macros = {k.macro for k in KNOBS.values() if k.macro}
    planned = knob_macros | set(CAPABILITY_MACROS.values()) | {PASS_MACRO, "EPR_CULL_BACKFACES"}
    defined = {m for text in sources.values() for m in re.findall(r"#\s*define\s+(EPR_[A-Z0-9_]+)", text)}
    unknown = sorted(read - planned - defined)
    assert not unknown, f"kernels read macros nobody passes or defines: {unknown}"
    unread = sorted(knob_macros - read)
    assert not unread, f"registered knobs whose macro no kernel reads: {unread}"


def _with_includes(names, sources) -> str:
    text, seen, todo = [], set(), list(names)
    while todo:
        n = todo.pop()
        if n not in seen:
            seen.add(n)
            text.append(sources[n])
            todo += re.findall(r'#\s*include\s+"([^"]+)"', sources[n])
    return "\n".join(text)


@pytest.mark.parametrize("int64_atomics", [True, False])
def test_every_build_gets_the_knob_macros_its_sources_read(int64_atomics):
    """The kernels keep no defaults of the knobs: every family, in every pass, gets each knob macro its
    sources (with their includes) read, and no other (a candidate value of one knob then rebuilds
    only the programs that read it: MACRO_FAMILIES)."""
    plan = KernelPlan.resolve(RenderConfig(technique="epr"), fake_device(int64_atomics=int64_atomics))
    sources = _kernel_sources()
    knob_macros = {k.macro for k in KNOBS.values() if k.macro} | {"EPR_CULL_BACKFACES"}
    assert set(MACRO_FAMILIES) == knob_macros
    assert set(FAMILY_FILES) == set(FAMILIES)
    for family in FAMILIES:
        text = _with_includes(FAMILY_FILES[family], sources)
        want = {m for m in knob_macros if re.search(rf"\b{m}\b", text)}
        for p in plan.passes:
            got = plan.macros(family, p)
            assert set(got) - {PASS_MACRO} == want, (family, p, want ^ (set(got) - {PASS_MACRO}))
            assert plan.options(family, p) == tuple(f"-D{m}={v}" for m, v in got.items())
    # the files a plan builds are its families' (lod.cl takes no knob: it is built without options)
    built = {f for files in FAMILY_FILES.values() for f in files}
    assert built | {"lod.cl", "bench.cl"} >= {n for n in sources if n.endswith(".cl")}
    d = plan.describe()
    assert set(d["macros"]) >= knob_macros and d["family_macros"]["raster"] == sorted(plan.macros("raster"))


def test_capability_options():
    f = fake_device(optimized=False).features
    opts = capability_options(f)
    assert "-DEPR_CLANG_VECTORS=0" in opts and "-DEPR_CLANG_MATH=1" in opts and opts[-1] == "-cl-opt-disable"
    assert "-cl-opt-disable" not in capability_options(fake_device().features)


# ---- stats and `epr devices --plan` ----

@pytest.mark.opencl
def test_frame_stats_carry_the_plan(device, room_scene):
    r = epr.Renderer(room_scene, "epr", 8, device=device, size=(16, 12), early_z=False, **points_path())
    st = r.render(0).stats
    plan = json.loads(json.dumps(st["plan"]))
    assert plan["technique"] == "epr" and plan["device"] == device.caps.name
    assert set(plan["knobs"]) == set(KNOBS)
    assert plan["knobs"]["early_z"] == {"value": False, "source": "user"}
    assert plan["knobs"]["direct_centers"]["value"] <= DIRECT_SMALL
    assert plan["epr_path"] in ("points", "direct texels and points")
    assert plan["macros"]["EPR_EARLY_Z"] == 0
    assert "EPR_EARLY_Z" in plan["family_macros"]["points"] and "EPR_EARLY_Z" not in plan["family_macros"]["raster"]
    assert plan["point_program"] in ("points_epr.cl", "points_epr_lanes8.cl")
    assert all(k.startswith("epr_") or k == "scan" for k in plan["cube_map_kernels"])
    st["plan"]["knobs"].clear()  # a copy: the next frame's is whole
    assert set(r.render(0).stats["plan"]["knobs"]) == set(KNOBS)


@pytest.mark.opencl
def test_epr_devices_plan(device, capsys, monkeypatch):
    monkeypatch.setenv("PYOPENCL_CTX", "portable computing language")
    rc = cli.main(["devices", "--plan"])
    out = capsys.readouterr().out
    assert rc == 0
    for name in KNOBS:
        assert re.search(rf"^\s+{name}\s+\S+\s+(user|measured|device|default)\b", out, re.M), name
    assert re.search(r"^\s+tuning not measured \(EPR_TUNING=off", out, re.M)  # the suite's setting
    assert re.search(r"^\s+epr: path (points|direct texels|direct texels and points); cube maps by ", out, re.M)
    assert re.search(r"^\s+mvr: cube maps by raster_color$", out, re.M)
    rc = cli.main(["devices"])
    assert "epr:" not in capsys.readouterr().out  # the plan only when asked


# ---- the CLI's tuning options and the docs come from the registry ----

def test_cli_tuning_options_match_the_registry_one_to_one():
    render = cli.build_parser(show_all=True)._subparsers._group_actions[0].choices["render"]
    group = next(g for g in render._action_groups if g.title == "tuning")
    actions = [a for a in group._group_actions if a.dest in KNOBS or a.dest != "help"]
    actions = [a for a in actions if "--help-all" not in a.option_strings]
    assert [a.dest for a in actions] == list(KNOBS)
    for a in actions:
        k = KNOBS[a.dest]
        want = [option(k)] + ([f"--no-{option(k)[2:]}"] if k.kind is bool else [])
        assert a.option_strings == want and a.default is None
        assert k.doc.split(":")[0] in a.help
        assert cli._OPTION_OF[k.name] == option(k)


def test_cli_tuning_options_reach_the_config():
    parser = cli.build_parser()
    args = parser.parse_args(["render", "--no-early-z", "--splat-lanes", "1", "--atomics", "fallback",
                              "--work-group", "0", "--out", "/tmp/epr-test-plan-unused.png"])
    opts = cli.check_options(args)
    assert dict(opts.config.tuning) == {**RenderConfig().tuning, "atomics": "fallback", "work_group": 0,
                                        "splat_lanes": 1, "early_z": False}


def test_docs_tuning_md_is_current():
    committed = (ROOT / "docs" / "tuning.md").read_text()
    assert committed == markdown(), "docs/tuning.md is stale: regenerate it with epr.tuning.markdown()"
    for k in KNOBS.values():
        assert f"| `{k.name}` |" in committed


# ---- same_bits is true only where toggling leaves the bits ----

def _bits(frame, cubes=True):
    image = [frame.image.view(np.uint32).tobytes()]
    return image + [frame.eye_words.tobytes(), *(c.tobytes() for c in frame.cubemaps)] if cubes else image


@pytest.mark.opencl
@pytest.mark.parametrize("name", [n for n, k in KNOBS.items() if k.same_bits])
def test_same_bits_knobs_leave_the_bits(device, load_test_scene, name):
    """Every value a same_bits knob's ablation measures renders the default's bits, on the
    technique that reads it (EPR with points for every pair, where most of its knobs act, unless
    this run forces direct_centers)."""
    knob = KNOBS[name]
    technique = "epr" if "epr" in knob.techniques else knob.techniques[-1]
    scene = load_test_scene("room")
    extra = {"direct_centers": RenderConfig().tuning.get("direct_centers", 0)} if technique == "epr" else {}
    # the read mask acts only where the cube maps are not read back: there the image is compared
    read = name != "read_mask"
    base = epr.Renderer(scene, technique, 16, device=device, size=(24, 16), **extra)
    want = _bits(base.render(1, read_cubemaps=read), read)
    assert knob.ablation
    for value in knob.ablation:
        r = epr.Renderer(scene, technique, 16, device=device, size=(24, 16), **extra, **{name: value})
        assert _bits(r.render(1, read_cubemaps=read), read) == want, (name, value)
