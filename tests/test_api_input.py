"""Bad API arguments: every one raises epr.InputError (a ValueError) whose message names the
argument and states what was expected — never a TypeError, a numpy error or an AttributeError
from deep inside."""

from __future__ import annotations

import math

import numpy as np
import pytest

import epr


@pytest.fixture(scope="module")
def scene():
    return epr.load_scene("default")


def raises(fn, *words):
    """fn() raises InputError (also a ValueError) whose message contains every word."""
    with pytest.raises(epr.InputError) as e:
        fn()
    assert isinstance(e.value, ValueError)
    msg = str(e.value)
    for w in words:
        assert w in msg, f"{w!r} not in {msg!r}"
    return msg


RENDERER_CASES = [  # (id, kwargs, words the message must contain)
    ("unknown-knob", dict(frobnicate=1), ["unknown option", "frobnicate", "known:"]),
    ("technique-xyz", dict(technique="xyz"), ["xyz", "mvr, vir, epr"]),
    ("technique-int", dict(technique=7), ["technique", "mvr, vir, epr"]),
    ("cube_res-0", dict(cube_res=0), ["--cube-res", "integer in [1, 4096]", "0"]),
    ("cube_res--1", dict(cube_res=-1), ["--cube-res", "integer in [1, 4096]"]),
    ("cube_res-1.5", dict(cube_res=1.5), ["--cube-res", "integer", "1.5"]),
    ("cube_res-True", dict(cube_res=True), ["--cube-res", "integer", "True"]),
    ("cube_res-str", dict(cube_res="64"), ["--cube-res", "integer"]),
    ("cube_res-huge", dict(cube_res=1 << 20), ["--cube-res", "[1, 4096]"]),
    ("size-0", dict(size=(0, 10)), ["size", "positive integers (width, height)"]),
    ("size-str", dict(size=("a", 2)), ["size", "positive integers (width, height)"]),
    ("size-float", dict(size=(1.5, 2)), ["size", "positive integers"]),
    ("size-3", dict(size=(4, 4, 4)), ["size", "(width, height)"]),
    ("size-int", dict(size=4), ["size", "(width, height)"]),
    ("density-0", dict(density_scale=0), ["--density-scale", "(0, 1000]"]),
    ("density-nan", dict(density_scale=float("nan")), ["--density-scale", "(0, 1000]"]),
    ("density-inf", dict(density_scale=math.inf), ["--density-scale", "(0, 1000]"]),
    ("density-str", dict(density_scale="1"), ["--density-scale", "number"]),
    ("atomics-32", dict(atomics="32"), ["atomics", "'32'", "auto, 64, fallback"]),
    ("min>max", dict(adaptive=True, min_cube_res=64, max_cube_res=32), ["--min-cube-res", "exceeds"]),
    ("work_group-neg", dict(work_group=-1), ["work_group", "[0, 1024]"]),
    ("work_group-float", dict(work_group=7.0), ["work_group", "integer"]),
    ("budget-0", dict(memory_budget=0), ["--memory-budget", "positive number of bytes"]),
    ("budget-neg", dict(memory_budget=-5), ["--memory-budget", "positive"]),
    ("budget-float", dict(memory_budget=1.5e6), ["--memory-budget", "positive"]),
    ("adaptive-str", dict(adaptive="yes"), ["adaptive", "True or False"]),
    ("texel_clamp-int", dict(texel_clamp=2), ["texel_clamp", "True or False"]),
]


@pytest.mark.parametrize("kwargs,words", [c[1:] for c in RENDERER_CASES], ids=[c[0] for c in RENDERER_CASES])
def test_renderer_arguments(scene, kwargs, words):
    kw = dict(kwargs)
    technique = kw.pop("technique", "mvr")
    cube_res = kw.pop("cube_res", 16)
    raises(lambda: epr.Renderer(scene, technique, cube_res, **kw), *words)


def test_renderer_scene_not_a_scene():
    raises(lambda: epr.Renderer("default"), "scene", "expected a Scene from epr.load_scene", "str")


def test_explicit_arguments_win_over_config_defaults(scene):
    # the call: a config that only turns inline_math off, and explicit technique/cube_res
    r = epr.Renderer(scene, technique="vir", cube_res=16, config=epr.RenderConfig(inline_math=False),
                     size=(32, 24))
    assert (r.config.technique, r.config.cube_res, r.plan.inline_math) == ("vir", 16, False)
    r = epr.Renderer(scene, config=epr.RenderConfig(technique="epr"), cube_res=8, adaptive=True,
                     min_cube_res=8, size=(32, 24))
    assert (r.config.technique, r.config.cube_res, r.config.adaptive) == ("epr", 8, True)
    # the same value twice is no conflict; omitted arguments leave the config alone
    r = epr.Renderer(scene, "epr", config=epr.RenderConfig(technique="epr", cube_res=32), size=(32, 24))
    assert (r.config.technique, r.config.cube_res) == ("epr", 32)
    assert epr.Renderer(scene, size=(32, 24)).config.technique == "mvr"  # the documented default


@pytest.mark.parametrize("kwargs,config,words", [
    (dict(technique="vir"), dict(technique="epr"), ["technique='vir'", "config.technique='epr'"]),
    (dict(cube_res=16), dict(cube_res=64), ["cube_res=16", "config.cube_res=64"]),
    (dict(adaptive=False), dict(adaptive=True), ["adaptive=False", "config.adaptive=True"]),
])
def test_argument_contradicting_config_is_an_input_error(scene, kwargs, config, words):
    raises(lambda: epr.Renderer(scene, config=epr.RenderConfig(**config), **kwargs), "Renderer", *words)


def test_renderer_config_not_a_config(scene):
    raises(lambda: epr.Renderer(scene, config={"technique": "vir"}), "config", "RenderConfig", "dict")


@pytest.mark.opencl
@pytest.mark.parametrize("frame", [-1, 1.5, "0", True])  # None is frame 0 (or the caller's own input)
def test_render_frame_index(device, scene, frame):
    r = epr.Renderer(scene, "mvr", 4, device=device, size=(4, 3))
    raises(lambda: r.render(frame), "frame", "non-negative integer frame index")
    r.render(np.int64(0))  # numpy integers are fine


@pytest.mark.parametrize("arr", [np.zeros((6, 2, 2), np.float32), np.zeros(3, np.int64), [1.0, 2.0]],
                         ids=["float32", "int64", "list-of-floats"])
def test_decode_wrong_dtype(arr):
    raises(lambda: epr.decode(arr), "cubemap", "uint64")


@pytest.mark.parametrize("d", [-1.0, math.nan, [0.5, -0.0001], [math.nan]])
def test_encode_bad_distance(d):
    raises(lambda: epr.encode(d, np.uint32(0)), "distance", "non-negative")


def test_encode_bad_color():
    raises(lambda: epr.encode(1.0, -1), "rgba")
    raises(lambda: epr.encode(1.0, np.float32(0.5)), "rgba")
    raises(lambda: epr.encode(np.ones(3), np.zeros(2, np.uint32)), "rgba", "broadcast")


def test_encode_decode_round_trip():
    """The valid path stays valid: what encode packs, decode unpacks."""
    d = np.array([0.0, 1.5, np.inf], np.float32)
    w = epr.encode(d[:2], np.array([[1, 2, 3, 4], [5, 6, 7, 8]], np.uint8))
    dd, c = epr.decode(w)
    np.testing.assert_array_equal(dd, d[:2])
    np.testing.assert_array_equal(c, [[1, 2, 3, 4], [5, 6, 7, 8]])


@pytest.mark.parametrize("res", [0, -3, 1.5, "8", None, True])
def test_cubemap_directions_bad_res(res):
    raises(lambda: epr.cubemap_directions(res), "res", "positive integer resolution")


@pytest.mark.parametrize("arg,words", [(123, ["scene", "expected a path or a scene name", "123"]),
                                       ("nope", ["nope", "not a shipped scene", "default, breakfast"]),
                                       ("missing/dir/x.toml", ["x.toml", "not found"]),
                                       (0, ["scene", "expected a path or a scene name"])],
                         ids=["int", "unknown-name", "missing-file", "zero"])
def test_load_scene_bad_argument(arg, words):
    raises(lambda: epr.load_scene(arg), *words)


def test_load_scene_bad_override():
    raises(lambda: epr.load_scene("default", camera={"fov": "wide"}), "camera.fov")
    raises(lambda: epr.load_scene("default", bogus={"x": 1}), "bogus")


def test_buffers_larger_than_the_device_allocation_are_refused(device, scene):
    """A cube-map atlas or eye buffer that cannot be one allocation is refused up front, with
    the option to lower; nothing is half-rendered."""
    import dataclasses
    small = dataclasses.replace(device, caps=dataclasses.replace(device.caps, max_alloc_bytes=1 << 20))
    r = epr.Renderer(scene, cube_res=128, size=(32, 24), device=small)  # 2 maps x 6 x 128^2 x 8 B = 1.5 MiB
    raises(lambda: r.render(0), "--cube-res", "largest allocation")
    ra = epr.Renderer(scene, cube_res=16, adaptive=True, min_cube_res=256, max_cube_res=256, size=(32, 24),
                      device=small)
    raises(lambda: ra.render(0), "--max-cube-res")
    raises(lambda: epr.Renderer(scene, cube_res=8, size=(512, 512), device=small), "--size", "largest allocation")
