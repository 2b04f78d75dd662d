"""MVR cube maps against the independent ray-cast reference (tests/reference.py).

Tolerances (see reference.distance_tolerance):
  * distance: per texel, relative error <= 2e-5 + 2 tan(theta) delta, delta = sqrt(2)/512 * 2/res
    rad: the rasterizer snaps projected vertices to 1/256 pixel (rounding moves a vertex at most
    sqrt(2)/512 px) and interpolates the exact vertices with the snapped barycentrics, so the
    stored point is on the right plane along a ray at most delta off the texel center; at
    incidence theta that changes the distance by ~d tan(theta) delta. 2e-5 covers float32
    (~2^-15 after a few operations). Required on >= 99.5% of the texels both hit; the rest may
    sit where the nearest surface changes (a depth discontinuity moved by the snapping).
  * empty texels: identical, except texels in the one-texel band around the reference's
    silhouette (snapping moves an edge by < 1/256 px, so only texel centers within that distance
    of a silhouette can flip), and at most MAX_SILHOUETTE_FLIPS of those per cube map.
"""

from __future__ import annotations

import numpy as np
import pytest

import epr
import reference as R

MIN_FRACTION = 0.995
MAX_SILHOUETTE_FLIPS = 4
SIZE = (16, 12)  # the eye pass is not under test here: keep it tiny

CASES = [  # (scene, cube res, frames)
    ("room", 32, (0, 1)),
    ("room", 64, (0,)),
    ("outside", 32, (0, 1)),
    ("outside", 64, (0,)),
    ("inside", 32, (0, 1)),
]

_renderers = {}


def render(device, name, res, frame, scene, **knobs):
    key = (id(device), name, res, tuple(sorted(knobs.items())))
    r = _renderers.get(key)
    if r is None:
        r = _renderers[key] = epr.Renderer(scene, "mvr", res, device=device, size=SIZE, **knobs)
    return r, r.render(frame)


def compare(f, r, ref, k, res):
    """Assert the cube map of reflector slot k matches the reference; returns (dist, ref)."""
    np.testing.assert_allclose(f.cube_centers[k], ref.center, rtol=0, atol=1e-12)
    words = f.cubemaps[k]
    assert words.shape == (6, res, res) and words.dtype == np.uint64
    dist, _ = epr.decode(words)
    # consistently wound closed scenes: the nearest surface always faces the center, so culling
    # back faces never uncovers anything (the reference's nearest-any and nearest-front agree)
    assert (ref.facing >= 0).all()
    np.testing.assert_array_equal(ref.hit, ref.front_hit)
    mvr_hit = np.isfinite(dist)
    flips = mvr_hit != ref.front_hit
    band = R.silhouette_band(ref.front_hit)
    assert not (flips & ~band).any(), f"{int((flips & ~band).sum())} texels differ in emptiness away from silhouettes"
    assert flips.sum() <= MAX_SILHOUETTE_FLIPS, f"{int(flips.sum())} silhouette texels differ in emptiness"
    both = mvr_hit & ref.front_hit
    rel = np.abs(dist[both] - ref.front_dist[both]) / ref.front_dist[both]
    tol = R.distance_tolerance(ref, res)[both]
    frac = (rel <= tol).mean()
    assert frac >= MIN_FRACTION, f"only {frac:.4%} of texels within the distance tolerance (max rel {rel.max():.3g})"
    assert (dist[mvr_hit] > 0).all()
    return dist, ref


@pytest.mark.parametrize("name,res,frames", CASES, ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_cubemaps_match_reference(device, load_test_scene, reference_cube, name, res, frames):
    scene = load_test_scene(name)
    for frame in frames:
        r, f = render(device, name, res, frame, scene)
        assert f.stats["cube_res"] == [res] * len(scene.reflectors)
        for k, oi in enumerate(scene.reflectors):
            compare(f, r, reference_cube(name, frame, oi, res, r.near), k, res)


def test_reflector_near_wall(device, load_test_scene, reference_cube):
    """The 'wall' reflector is 0.1 from a wall: its side faces see that wall at grazing angles."""
    scene = load_test_scene("room")
    k = [scene.objects[i].name for i in scene.reflectors].index("wall")
    r, f = render(device, "room", 32, 0, scene)
    dist, ref = compare(f, r, reference_cube("room", 0, scene.reflectors[k], 32, r.near), k, 32)
    # the +X face looks straight at the wall: distance 0.1 at its center, never more than 0.1*sqrt(3)
    np.testing.assert_allclose(dist[0].min(), 0.1 * np.sqrt(1 + 2 * (1 / 32) ** 2), rtol=1e-4)
    assert dist[0].max() <= 0.1 * np.sqrt(3) * (1 + 1e-4)


def test_straddles_face_seam(device, load_test_scene, reference_cube):
    """The corner box sits on the +X/+Y/+Z corner of 'center''s cube and the tilted ring crosses
    every side seam: every face that sees them agrees with the reference along the seams too."""
    scene = load_test_scene("room")
    names = [o.name for o in scene.objects]
    r, f = render(device, "room", 32, 0, scene)
    ref = reference_cube("room", 0, names.index("center"), 32, r.near)
    dist, _ = compare(f, r, ref, 0, 32)
    box = ref.obj == names.index("corner_box")
    assert box[0].any() and box[2].any() and box[4].any(), "the box must straddle +X, +Y and +Z"
    ring = ref.obj == names.index("ring")
    assert all(ring[fc].any() for fc in (0, 1, 4, 5)), "the ring must cross the side faces"
    # along the seams (the outermost texel rows/cols of every face) the distances agree too
    edge = np.zeros((6, 32, 32), bool)
    edge[:, [0, -1], :] = True
    edge[:, :, [0, -1]] = True
    rel = np.abs(dist[edge] - ref.front_dist[edge]) / ref.front_dist[edge]
    assert (rel <= R.distance_tolerance(ref, 32)[edge]).mean() >= MIN_FRACTION


def test_watertight_inside_closed_mesh(device, load_test_scene):
    """From inside the closed inward icosphere (1280 triangles) no texel is empty."""
    scene = load_test_scene("inside")
    for res in (32, 64, 50):
        for frame in (0, 1):
            _, f = render(device, "inside", res, frame, scene)
            assert (f.cubemaps[0] != epr.cubemap.EMPTY).all(), f"holes at res {res}, frame {frame}"


def test_watertight_inside_without_culling(device, load_test_scene):
    """Same with back-face culling off: the back faces of the torus are drawn too, still no hole."""
    scene = load_test_scene("inside")
    _, f = render(device, "inside", 40, 0, scene, cull_backfaces=False)
    assert (f.cubemaps[0] != epr.cubemap.EMPTY).all()


def test_watertight_outside_silhouette(device, load_test_scene, reference_cube):
    """A closed torus and cylinder seen from outside: no empty texel inside their silhouettes
    (reference hit texels whose 8 neighbours also hit), at a resolution not a power of two."""
    scene = load_test_scene("outside")
    for res in (32, 48):
        r, f = render(device, "outside", res, 0, scene)
        ref = reference_cube("outside", 0, scene.reflectors[0], res, r.near)
        interior = ref.front_hit & ~R.silhouette_band(ref.front_hit)
        assert interior.sum() > 0.03 * interior.size
        hole = interior & (f.cubemaps[0] == epr.cubemap.EMPTY)
        assert not hole.any(), f"{int(hole.sum())} holes inside the silhouette at res {res}"


def test_mirrored_object_keeps_its_front_faces(device, load_test_scene, reference_cube):
    scene = load_test_scene("mirrored")
    r, f = render(device, "mirrored", 32, 0, scene)
    compare(f, r, reference_cube("mirrored", 0, scene.reflectors[0], 32, r.near), 0, 32)


# ---- the fill rule: shared edges drawn exactly once --------------------------------------------

BOX_REFLECTOR = """
[[object]]
name = "probe"
generator = "box"
params = { extents = [0.0625, 0.0625, 0.0625] }
reflective = true
"""
HEADER = """
[camera]
fov = 60.0
resolution = [8, 8]
[camera.orbit]
center = [0.0, 0.0, 0.0]
radius = 4.0
height = 0.5
start = 0.0
"""


def _fan(face, res, depth_center, depth_rim, span=8):
    """A closed fan of 16 triangles on `face` around the texel center (res/2, res/2): the rim is a
    square of side 2*span texels, the spokes point at rim texel centers (slopes 0, 1/2, 1, 2, inf),
    so every spoke passes exactly through texel centers. Returns triangles (16, 3, 3) float64,
    front-facing the origin, and the (row, col) of the center texel."""
    c = res // 2
    rim = []
    for a in range(-span, span, span // 2):        # walk the square's boundary at every span/2 texels
        rim.append((span, a))
    for a in range(span, -span, -(span // 2)):
        rim.append((a, span))
    for a in range(span, -span, -(span // 2)):
        rim.append((-span, a))
    for a in range(-span, span, span // 2):
        rim.append((a, -span))
    rim = [(dx, dy) for dx, dy in rim]

    def point(dcol, drow, depth):
        sc = R.texel_center_sc(res, c + dcol)
        tc = R.texel_center_sc(res, c + drow)
        return R.gl_face_point(face, sc, tc) * depth

    ctr = point(0, 0, depth_center)
    tris = []
    for i in range(len(rim)):
        a = point(*rim[i], depth_rim)
        b = point(*rim[(i + 1) % len(rim)], depth_rim)
        t = np.array([ctr, a, b])
        if np.dot(np.cross(t[1] - t[0], t[2] - t[0]), t[0]) >= 0:  # make it face the origin
            t = t[[0, 2, 1]]
        tris.append(t)
    return np.array(tris), (c, c)


def _write_scene(tmp_path, tag, tris):
    lines = [HEADER]
    for i, t in enumerate(tris):
        obj = tmp_path / f"{tag}_{i}.obj"
        obj.write_text("".join("v %r %r %r\n" % tuple(map(float, p)) for p in t) + "f 1 2 3\n")
        lines.append(f'[[object]]\nname = "t{i}"\nmesh = "{obj.name}"\nsmooth = false\n'
                     f'color = [{(i % 4) / 4}, {(i // 4) / 4}, 0.5]\n')
    lines.append(BOX_REFLECTOR)
    path = tmp_path / f"{tag}.toml"
    path.write_text("\n".join(lines))
    return epr.load_scene(str(path))


FANS = [  # (face, res, center depth, rim depth): dyadic -> exact float32 coordinates everywhere
    (4, 32, 1.0, 1.0),    # +Z, flat
    (1, 32, 0.75, 1.5),   # -X, a cone (perspective-correct interpolation across the spokes)
    (3, 64, 2.0, 1.0),    # -Y, an inverted cone, other resolution
    (0, 40, 1.3, 1.7),    # +X, non-dyadic: spokes not exactly through centers, still no crack/double
]


@pytest.mark.parametrize("face,res,dc,dr", FANS, ids=[f"face{f[0]}-res{f[1]}" for f in FANS])
@pytest.mark.parametrize("atomics", ["64", "fallback"])
def test_shared_edges_drawn_once(device, tmp_path, face, res, dc, dr, atomics):
    """Each fan triangle is rendered alone (its own scene), then all together: the per-triangle
    coverages must be disjoint (no double hit on a shared edge or the shared center vertex) and
    their union must contain every texel center inside the fan (no crack); the combined render
    is the union. Every texel center on a spoke is drawn by exactly one of its two triangles."""
    if atomics == "64" and not device.caps.int64_atomics:
        pytest.skip("no 64-bit atomics")
    tris, (crow, ccol) = _fan(face, res, dc, dr)
    count = np.zeros((6, res, res), np.int64)
    for i, t in enumerate(tris):
        scene = _write_scene(tmp_path, f"one{i}", [t])
        f = epr.Renderer(scene, "mvr", res, device=device, size=(8, 8), atomics=atomics).render(0)
        covered = f.cubemaps[0] != epr.cubemap.EMPTY
        assert covered[face].any(), f"triangle {i} drew nothing"
        assert not np.delete(covered, face, axis=0).any()
        count += covered
    assert count.max() <= 1, f"{int((count > 1).sum())} texels drawn by two triangles (double hit)"
    rows, cols = np.meshgrid(np.arange(res), np.arange(res), indexing="ij")
    inside = (np.abs(rows - crow) < 8) & (np.abs(cols - ccol) < 8)   # strictly inside the rim square
    crack = inside & (count[face] == 0)
    assert not crack.any(), f"{int(crack.sum())} texels inside the fan drawn by no triangle (crack)"
    assert count[face][crow, ccol] == 1  # the shared center vertex: exactly one owner
    f = epr.Renderer(_write_scene(tmp_path, "all", tris), "mvr", res, device=device, size=(8, 8),
                     atomics=atomics).render(0)
    np.testing.assert_array_equal(f.cubemaps[0] != epr.cubemap.EMPTY, count > 0)


# ---- the near plane ---------------------------------------------------------------------------

def _tri_scene(tmp_path, tag, tri):
    return _write_scene(tmp_path, tag, [np.asarray(tri, np.float64)])


def test_triangle_behind_center_is_never_drawn(device, tmp_path):
    """A huge triangle entirely at z < 0 (behind the +Z face's view) appears only in texels whose
    direction points into z < 0, and exactly where the ray cast hits it: its vertices, behind
    the +Z view, would project to wrapped-around positions if W's sign were mishandled."""
    tri = np.array([[-50.0, -50.0, -1.0], [50.0, -50.0, -1.0], [0.0, 50.0, -1.0]])
    tri = tri if np.dot(np.cross(tri[1] - tri[0], tri[2] - tri[0]), tri[0]) < 0 else tri[[0, 2, 1]]
    scene = _tri_scene(tmp_path, "behind", tri)
    r = epr.Renderer(scene, "mvr", 32, device=device, size=(8, 8))
    f = r.render(0)
    covered = f.cubemaps[0] != epr.cubemap.EMPTY
    d = R.gl_texel_directions(32)
    assert not covered[4].any(), "the +Z face drew a triangle behind its center"
    assert (d[covered][:, 2] < 0).all()
    ref = R.raycast_cube(tri[None], np.zeros(1, np.int64), np.zeros(3), 32, r.near)
    flips = covered != ref.front_hit
    assert not (flips & ~R.silhouette_band(ref.front_hit)).any()
    assert flips.sum() <= MAX_SILHOUETTE_FLIPS


def test_triangle_crossing_the_center_plane_is_clipped(device, tmp_path):
    """A triangle passing beside the center from z = -3 to z = +3 crosses W = 0 of the +-Z views
    and is clipped there; the result equals the ray cast (no wrap-around, no lost part)."""
    tri = np.array([[0.4, -0.3, -3.0], [0.5, 0.6, 3.0], [1.2, -0.2, 0.5]])
    tri = tri if np.dot(np.cross(tri[1] - tri[0], tri[2] - tri[0]), tri[0]) < 0 else tri[[0, 2, 1]]
    scene = _tri_scene(tmp_path, "cross", tri)
    r = epr.Renderer(scene, "mvr", 32, device=device, size=(8, 8))
    f = r.render(0)
    dist, _ = epr.decode(f.cubemaps[0])
    ref = R.raycast_cube(tri[None], np.zeros(1, np.int64), np.zeros(3), 32, r.near)
    assert ref.front_hit[4].any() and ref.front_hit[5].any()
    flips = np.isfinite(dist) != ref.front_hit
    assert not (flips & ~R.silhouette_band(ref.front_hit)).any()
    assert flips.sum() <= MAX_SILHOUETTE_FLIPS
    both = np.isfinite(dist) & ref.front_hit
    rel = np.abs(dist[both] - ref.front_dist[both]) / ref.front_dist[both]
    assert (rel <= R.distance_tolerance(ref, 32)[both]).mean() >= MIN_FRACTION


def test_back_face_culled_toward_center(device, tmp_path):
    """A triangle wound clockwise seen from the center is not drawn (culling); reversed, it is."""
    tri = np.array([[-0.5, -0.5, 1.0], [0.5, -0.5, 1.0], [0.0, 0.5, 1.0]])
    front = tri if np.dot(np.cross(tri[1] - tri[0], tri[2] - tri[0]), tri[0]) < 0 else tri[[0, 2, 1]]
    back = front[[0, 2, 1]]
    fr = epr.Renderer(_tri_scene(tmp_path, "front", front), "mvr", 16, device=device, size=(8, 8)).render(0)
    bk = epr.Renderer(_tri_scene(tmp_path, "back", back), "mvr", 16, device=device, size=(8, 8)).render(0)
    assert (fr.cubemaps[0] != epr.cubemap.EMPTY).any()
    assert (bk.cubemaps[0] == epr.cubemap.EMPTY).all()


@pytest.mark.parametrize("name", ["room", "outside", "inside"])
def test_raster_lanes_agree_bitwise(device, load_test_scene, name):
    """The rasterizer's vector cull (eight triangles a work item) drops only triangles that draw
    nothing: MVR's cube maps and the eye buffer are the same bits as one triangle a work item,
    here at an eye large enough to have triangles inside, beside and behind the view."""
    _assert_mvr_frames_agree(device, load_test_scene(name), dict(raster_lanes=1), dict(raster_lanes=8))


def _assert_mvr_frames_agree(device, scene, knobs_a, knobs_b):
    """MVR's frame 1 under two option sets: the same eye words and cube maps, bit for bit;
    returns the second renderer and frame."""
    frames = []
    for knobs in (knobs_a, knobs_b):
        r = epr.Renderer(scene, "mvr", 32, device=device, size=(96, 64), **knobs)
        frames.append(r.render(1))
    a, b = frames
    assert np.isfinite(epr.decode(a.eye_words)[0]).any()
    np.testing.assert_array_equal(a.eye_words, b.eye_words)
    for x, y in zip(a.cubemaps, b.cubemaps):
        np.testing.assert_array_equal(x, y)
    return r, b


def _groups_outside(spheres, rx, ry, rw, width, height, near, origin):
    """raster.cl's sphere_outside in float64 without its margins: which groups' spheres lie
    wholly outside one of a view's frustum planes (a lower bound on what the kernel culls is not
    needed here, only that the cull has groups to drop)."""
    c = spheres[:, :3].astype(np.float64) - np.asarray(origin, np.float64)
    r = spheres[:, 3].astype(np.float64)
    finite = np.isfinite(r)
    c, r = c[finite], r[finite]
    rx, ry, rw = (np.asarray(a, np.float64)[:3] for a in (rx, ry, rw))
    out = np.zeros(len(c), bool)
    for row, off in ((rx, 0.0), (ry, 0.0)):
        out |= c @ row + np.linalg.norm(row) * r < off
    for row, size in ((rx, width), (ry, height)):
        d = row - size * rw
        out |= c @ d - np.linalg.norm(d) * r > 0.0
    out |= c @ rw + np.linalg.norm(rw) * r < near
    return out


@pytest.mark.parametrize("lanes", [1, 8])
@pytest.mark.parametrize("name", ["room", "outside", "inside"])
def test_view_cull_agrees_bitwise(device, load_test_scene, name, lanes):
    """The rasterizer's cull of whole groups of eight triangles outside a view's frustum
    (view_cull) drops only triangles that draw nothing: MVR's cube maps and the eye buffer are the
    same bits without it, with the vector cull and without; and the cube faces' views have groups
    to drop (spheres wholly outside one of their planes)."""
    import pyopencl as cl

    from epr.views import cube_face_rows

    scene = load_test_scene(name)
    r, b = _assert_mvr_frames_agree(device, scene, dict(raster_lanes=lanes, view_cull=False),
                                    dict(raster_lanes=lanes, view_cull=True))
    g = r.geometry
    spheres = np.empty((g.n_items, 4), np.float32)
    cl.enqueue_copy(device.queue, spheres, g.items)
    eye = np.asarray(scene.eye(1)[0], np.float64)
    outside = 0
    for center in b.cube_centers:
        for face in range(6):
            rx, ry, rw = cube_face_rows(face, 32)
            outside += int(_groups_outside(spheres, rx, ry, rw, 32, 32, r.near, center - eye).sum())
    assert outside > 0
