"""The rasterizer's group back-face cull (group_backface): a group of eight triangles is skipped
only when its normal cone proves that raster.cl's per-triangle float32 back-face test would drop
every one of them. Same bits on and off (MVR's cube maps and the eye buffer, both raster kernels,
one and eight triangles a work item), including a grazing scene whose groups sit at the margin;
a float64 port of the kernel's test with half its margin culls only groups whose every triangle the
float32 test drops; and cones that claim too much (poisoned) do change the image, so the bitwise
comparison would catch a cull that dropped a drawn triangle."""

from __future__ import annotations

import numpy as np
import pytest

import epr

# eye just under a floor (its back side) and beside a plane tilted a few degrees, both seen
# nearly edge-on; a ball (half its groups face away), a mirrored box (the rewound winding) and a
# squashed sphere (not a similarity: never culled)
GRAZING = """
[camera]
fov = 70.0
resolution = [96, 64]
[camera.orbit]
center = [0.0, 1.0, 0.0]
radius = 1.6
height = 0.9995
target = [0.0, 1.0, 0.0]
[animation]
frames = 4
spin = 0.25
orbit = 0.1
[[object]]
name = "room"
generator = "room"
params = { extents = [6.0, 4.0, 6.0] }
translate = [0.0, 2.0, 0.0]
smooth = false
[[object]]
name = "floor"
generator = "plane"
params = { extents = [4.0, 4.0], segments = 64 }
translate = [0.0, 1.0, 0.0]
smooth = false
[[object]]
name = "tilted"
generator = "plane"
params = { extents = [2.0, 2.0], segments = 32 }
translate = [0.0, 1.02, -0.5]
rotate = [2.0, 0.0, 1.0]
smooth = false
[[object]]
name = "ball"
generator = "sphere"
params = { radius = 0.4, subdivisions = 4 }
translate = [0.6, 1.3, 0.2]
reflective = true
[[object]]
name = "flipped_box"
generator = "box"
params = { extents = [0.3, 0.5, 0.4], segments = 4 }
translate = [-0.6, 1.2, 0.3]
scale = [-1.0, 1.0, 1.0]
rotate = [0.0, 30.0, 0.0]
smooth = false
[[object]]
name = "squashed"
generator = "sphere"
params = { radius = 0.3, subdivisions = 3 }
translate = [-0.3, 1.4, -0.6]
scale = [1.0, 0.4, 1.0]
"""


@pytest.fixture(scope="module")
def grazing_scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("group_backface") / "grazing.toml"
    path.write_text(GRAZING)
    return epr.load_scene(str(path))


def _scene(name, load_test_scene, grazing_scene):
    return grazing_scene if name == "grazing" else load_test_scene(name)


def _frames(device, scene, knobs, frame=1):
    r = epr.Renderer(scene, "mvr", 32, device=device, size=(96, 64), **knobs)
    return r, r.render(frame)


def _assert_same(a, b):
    assert np.isfinite(epr.decode(a.eye_words)[0]).any()
    np.testing.assert_array_equal(a.eye_words, b.eye_words)
    for x, y in zip(a.cubemaps, b.cubemaps):
        np.testing.assert_array_equal(x, y)


def _buffers(device, r):
    import pyopencl as cl

    g = r.geometry
    items = np.empty((g.n_items, 4), np.float32)
    cones = np.empty((2 * g.n_items, 4), np.float32)
    pos = np.empty((g.n_vertices, 4), np.float32)
    for host, buf in ((items, g.items), (cones, g.cones), (pos, g.pos)):
        cl.enqueue_copy(device.queue, host, buf)
    device.queue.finish()
    return items, cones.reshape(-1, 2, 4), pos


def port_group_back_facing(items, cones, margin=1.0):
    """raster.cl's group_back_facing for the eye's view (origin 0) in float64, its margin terms
    times `margin`: which groups it skips."""
    c, r = items[:, :3].astype(np.float64), items[:, 3].astype(np.float64)
    cn = cones.astype(np.float64)
    a, sh, k1, k2, se, thick = cn[:, 0, :3], cn[:, 0, 3], cn[:, 1, 0], cn[:, 1, 1], cn[:, 1, 2], cn[:, 1, 3]
    ok = np.isfinite(r) & (k1 > 0)
    with np.errstate(all="ignore"):
        cos_a, sin_a = 1.0 - 2.0 * sh * sh, 2.0 * sh * np.sqrt(1.0 - sh * sh)
        d = np.linalg.norm(c, axis=1)
        delta = 5e-7 * (d + 2.0 * se) + 1.2e-7 * (d + r)
        rr = r + 2.0 * delta
        big_r = d + rr
        h = ((a * c).sum(axis=1) * cos_a - np.linalg.norm(np.cross(a, c), axis=1) * sin_a - thick
             - (2.0 * sh + 1e-4) * rr - margin * (delta + 1e-5 * big_r))
        return ok & (h > margin * 2.0 * (4.0 * delta * big_r * k1 + delta * k2 + 4e-6 * big_r * k2))


def float32_back_facing(pos, tris):
    """raster.cl's per-triangle test, operation by operation in float32 (no contraction): dropped."""
    q0, q1, q2 = (pos[tris[:, k].astype(np.int64), :3].astype(np.float32) for k in range(3))
    e1, e2 = q1 - q0, q2 - q0
    crx = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
    cry = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
    crz = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    return crx * q0[:, 0] + cry * q0[:, 1] + crz * q0[:, 2] >= np.float32(0.0)


@pytest.mark.parametrize("lanes", [1, 8])
@pytest.mark.parametrize("name", ["room", "outside", "inside", "grazing"])
def test_group_backface_agrees_bitwise(device, load_test_scene, grazing_scene, name, lanes):
    """The eye buffer and MVR's cube maps are the same bits with and without the group cull."""
    scene = _scene(name, load_test_scene, grazing_scene)
    _, a = _frames(device, scene, dict(raster_lanes=lanes, group_backface=False))
    _, b = _frames(device, scene, dict(raster_lanes=lanes, group_backface=True))
    _assert_same(a, b)


@pytest.mark.parametrize("frame", [0, 2])
@pytest.mark.parametrize("name", ["room", "grazing"])
def test_group_backface_skips_only_back_faces(device, load_test_scene, grazing_scene, name, frame):
    """Every group the kernel's test would skip even at half its margin holds only triangles that
    the per-triangle float32 test drops; the test has groups to skip (many in the grazing scene,
    at distances from the margin down to a few times it); the squashed sphere gets no cone."""
    scene = _scene(name, load_test_scene, grazing_scene)
    r, _ = _frames(device, scene, dict(group_backface=True), frame)
    items, cones, pos = _buffers(device, r)
    g = r.geometry
    tris = g.tris_host[:g.n_triangles]
    pad = np.concatenate([tris, np.repeat(tris[-1:], 8 * g.n_items - len(tris), axis=0)])
    back = float32_back_facing(pos, pad).reshape(-1, 8)
    loose = port_group_back_facing(items, cones, margin=0.5)
    strict = port_group_back_facing(items, cones)
    assert strict.sum() > (200 if name == "grazing" else 0)
    assert not (loose & ~back.all(axis=1)).any(), "a skipped group holds a triangle the per-triangle test draws"
    if name == "grazing":
        # groups near the margin exist: skipped at half the margin, not at the whole one
        assert (loose & ~strict).sum() > 0
        squashed = [i for i, o in enumerate(scene.objects) if o.name == "squashed"][0]
        t0, t1 = int(g.triangle_base[squashed]), int(g.triangle_base[squashed + 1])
        assert (cones[t0 // 8 + 1:t1 // 8 - 1, 1, 0] == 0).all()


def test_poisoned_cones_change_the_image(device, load_test_scene):
    """Cones that claim every normal lies on its axis (angle 0) and no margin skip groups that
    hold front faces: the image differs, so the bitwise comparisons above can see a wrong cull."""
    import pyopencl as cl

    scene = load_test_scene("room")
    _, a = _frames(device, scene, dict(group_backface=False))
    r = epr.Renderer(scene, "mvr", 32, device=device, size=(96, 64), group_backface=True)
    g = r.geometry
    local = np.empty((2 * g.n_items, 4), np.float32)
    cl.enqueue_copy(device.queue, local, g._cone_local)
    local = local.reshape(-1, 2, 4)
    live = local[:, 1, 0] > 0
    local[live, 0, 3], local[live, 1, 3] = 0.0, 0.0           # angle 0, flat
    local[live, 1, 0], local[live, 1, 1] = 1e-30, 1e-30       # no margin
    cl.enqueue_copy(device.queue, g._cone_local, local.reshape(-1, 4))
    b = r.render(1)
    assert not np.array_equal(a.eye_words, b.eye_words)


@pytest.mark.parametrize("name", ["room", "grazing"])
def test_cones_turned_only_where_matrices_changed(device, load_test_scene, grazing_scene, name):
    """item_cones redoes only the objects whose 3x3 part changed: after a sequence of frames (the
    reflectors spin, the eye orbits) the cones are the bits a fresh renderer makes for the last
    frame, and every frame's eye buffer and cube maps are those without the cull."""
    scene = _scene(name, load_test_scene, grazing_scene)
    on = epr.Renderer(scene, "mvr", 32, device=device, size=(96, 64), group_backface=True)
    off = epr.Renderer(scene, "mvr", 32, device=device, size=(96, 64), group_backface=False)
    for frame in range(4):
        _assert_same(off.render(frame), on.render(frame))
    fresh, _ = _frames(device, scene, dict(group_backface=True), 3)
    np.testing.assert_array_equal(_buffers(device, on)[1], _buffers(device, fresh)[1])
