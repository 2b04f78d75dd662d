"""Bitwise determinism: repeated renders, the two atomic paths, and the program cache."""

from __future__ import annotations

import numpy as np
import pytest

import epr
from knobs import points_path
from epr.device import open_device

SIZE = (40, 30)


def _frames(device, scene, frames, **knobs):
    r = epr.Renderer(scene, "mvr", 32, device=device, size=SIZE, **knobs)
    return [r.render(i) for i in frames]


def _assert_same(a, b):
    assert len(a.cubemaps) == len(b.cubemaps)
    for x, y in zip(a.cubemaps, b.cubemaps):
        assert x.dtype == y.dtype == np.uint64
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.eye_words, b.eye_words)
    np.testing.assert_array_equal(a.image.view(np.uint32), b.image.view(np.uint32))  # bits, not values
    np.testing.assert_array_equal(a.cube_centers, b.cube_centers)


def test_repeated_renders_are_bitwise_identical(device, room_scene):
    r = epr.Renderer(room_scene, "mvr", 32, device=device, size=SIZE)
    first = [r.render(i) for i in (0, 1)]
    again = [r.render(i) for i in (1, 0)]  # other order: no state carried between frames
    _assert_same(first[0], again[1])
    _assert_same(first[1], again[0])
    # and a fresh renderer on the same device gives the same bits
    fresh = epr.Renderer(room_scene, "mvr", 32, device=device, size=SIZE).render(1)
    _assert_same(first[1], fresh)
    # the frames differ (the eye orbits), so the comparison is not vacuous
    assert not np.array_equal(first[0].image, first[1].image)


@pytest.mark.parametrize("name", ["room", "inside"])
def test_atomics_paths_bitwise_identical(device, load_test_scene, name):
    if not device.caps.int64_atomics:
        pytest.skip("no 64-bit atomics on this device")
    scene = load_test_scene(name)
    a = _frames(device, scene, (0, 1), atomics="64")
    b = _frames(device, scene, (0, 1), atomics="fallback")
    for x, y in zip(a, b):
        _assert_same(x, y)
        # meaningful: the cube maps and the eye buffer are mostly written
        assert all((c != epr.cubemap.EMPTY).mean() > 0.5 for c in x.cubemaps)
        assert (x.eye_words != epr.cubemap.EMPTY).any()


def test_auto_atomics_picks_a_path_matching_both(device, room_scene):
    auto = _frames(device, room_scene, (0,))[0]
    fb = _frames(device, room_scene, (0,), atomics="fallback")[0]
    _assert_same(auto, fb)


def test_second_build_is_a_cache_hit(device_spec, room_scene):
    """A fresh Device compiles each program once; a second Renderer with the same config reuses them."""
    dev = open_device(device_spec)
    assert dev.builds == 0
    r1 = epr.Renderer(room_scene, "mvr", 32, device=dev, size=SIZE)
    r1.render(0)
    built = dev.builds
    assert built > 0
    r2 = epr.Renderer(room_scene, "mvr", 32, device=dev, size=SIZE)
    f = r2.render(0)
    r2.render(1)
    assert dev.builds == built, "a second renderer with the same config rebuilt programs"
    _assert_same(r1.render(0), f)
    # a config with other -D options does build (the counter counts real builds)
    epr.Renderer(room_scene, "mvr", 32, device=dev, size=SIZE, cull_backfaces=False).render(0)
    assert dev.builds > built


@pytest.mark.parametrize("technique", ["vir", "epr"])
@pytest.mark.parametrize("atomics", ["auto", "fallback"])
def test_fused_kernel_matches_the_three_kernel_path(device, load_test_scene, technique, atomics):
    """fused makes the same points and splats them at once: the same bits, the same counts."""
    scene = epr.load_scene("default")
    for frame in (0, 3):
        knobs = dict(technique=technique, cube_res=32, device=device, size=SIZE, atomics=atomics, **points_path())
        a = epr.Renderer(scene, **knobs).render(frame)
        b = epr.Renderer(scene, fused=True, **knobs).render(frame)
        _assert_same(a, b)
        for key in ("points", "texels_written", "capped_triangles", "triangles_sampled"):
            assert a.stats[key] == b.stats[key], key
        assert a.stats["points"] > 0 and b.stats["pointgen_ms"] == 0.0


@pytest.mark.parametrize("name", ["room", "outside"])
def test_shading_lanes_match_the_scalar_code(device, load_test_scene, name):
    """transform_shade's float8 lanes (eight vertices a work item) write the same bits as its
    scalar code, forced with -DEPR_VECTOR_EXACT=0, for every vertex including a partial tail."""
    import pyopencl as cl

    r = epr.Renderer(load_test_scene(name), "mvr", 16, device=device, size=(16, 12))
    r.render(1)
    g = r.geometry
    n = g.n_full_vertices
    assert n % 8 != 0 or n > 8  # a tail or several full work items
    scalar = device.kernel("shade.cl", "transform_shade", (*r.plan.options("shade"), "-DEPR_VECTOR_EXACT=0"))
    outs = [cl.Buffer(device.ctx, cl.mem_flags.READ_WRITE, 16 * n) for _ in range(3)]
    device.launch(scalar, (n + 7) // 8, g._shade, g.local_pos, g.local_nrm, g.vertex_object, g.xform, g.nxform,
                  g.albedo, *outs, local_size=r.plan.work_group)
    for lanes_buf, scalar_buf in zip((g.pos, g.nrm, g.color), outs):
        a, b = np.empty((n, 4), np.float32), np.empty((n, 4), np.float32)
        cl.enqueue_copy(device.queue, a, lanes_buf)
        cl.enqueue_copy(device.queue, b, scalar_buf)
        assert np.array_equal(a.view(np.uint32), b.view(np.uint32))


@pytest.mark.parametrize("name", ["room", "outside"])
def test_composite_lanes_match_the_scalar_code(device, load_test_scene, name):
    """The composite's float8 lanes (eight pixels of a row a work item, the diffuse ones in lanes)
    write the same image bits and counters as its scalar code, forced with -DEPR_VECTOR_EXACT=0, on
    a width that leaves a partial run at the end of each row."""
    import pyopencl as cl

    width, height = 37, 23
    r = epr.Renderer(load_test_scene(name), "epr", 16, device=device, size=(width, height))
    frame = r.render(1, read_cubemaps=True)
    e, g, q = r.eye, r.geometry, device.queue
    words = frame.eye_words.ravel()
    mirror = e.read_lookups().ravel() != 0xFFFFFFFF
    background = words == np.uint64(0xFFFFFFFFFFFFFFFF)
    # every kind of pixel is there, in runs that mix them
    assert mirror.sum() > 0 and (~mirror & ~background).sum() > 0
    assert name != "outside" or background.sum() > 0
    scalar = device.kernel("composite.cl", "composite", (*r.plan.options("composite"), "-DEPR_VECTOR_EXACT=0"))
    image = cl.Buffer(device.ctx, cl.mem_flags.READ_WRITE, 12 * width * height)  # packed rgb
    cl.enqueue_fill_buffer(q, image, np.uint32(0x7FC0DEAD), 0, 12 * width * height)  # poison: a NaN
    counters = cl.Buffer(device.ctx, cl.mem_flags.READ_WRITE, 8)
    cl.enqueue_fill_buffer(q, counters, np.uint32(0), 0, 8)
    object_reflector, tint, cube = e._frame_tables
    device.launch(scalar, ((width + 7) // 8, height), e._params(r.scene.background), e.target.words, g.pos, g.color,
                  g.tris, object_reflector, tint, e.lookup, device.placeholder(), cube, np.uint32(0), r.atlas.words,
                  image, counters, local_size=r.plan.work_group)
    lanes, ours = np.empty((height, width, 3), np.float32), np.empty((height, width, 3), np.float32)
    cl.enqueue_copy(q, lanes, e.image)
    cl.enqueue_copy(q, ours, image)
    np.testing.assert_array_equal(lanes.view(np.uint32), ours.view(np.uint32))
    counted = np.empty(2, np.uint32)
    cl.enqueue_copy(q, counted, counters)
    assert counted[0] == frame.stats["reflective_pixels"] == mirror.sum()
    assert counted[1] == frame.stats["empty_lookups"]
