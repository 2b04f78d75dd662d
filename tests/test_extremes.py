"""Numerical extremes: every case renders with MVR, VIR and EPR and is checked against a
reference — the float64 trimesh ray cast (tests/reference.py), an analytic distance, a ray cast
of the eye's view, MVR, or the same render before a translation/scaling — never only "it ran".

Tolerances (why):
  * cube maps vs the ray cast (`check_cube`): relative distance <= reference.distance_tolerance
    (2e-5 float32 + the rasterizer's 1/256-px snapping at the texel's incidence angle; the
    point techniques intersect the exact texel-center ray with the triangle's plane, so the
    same bound holds for them with room to spare) on >= 99.5 % of the texels both hit; texels
    whose emptiness differs must lie in the one-texel band around the reference's silhouette
    (an edge moved by snapping/rounding can only flip texel centers next to it), at most
    max(4, 0.5 %) of them. VIR's spacing guarantees a point per texel only up to float32
    rounding of the lattice, so VIR may also leave up to 0.1 % of covered texels empty.
  * the eye pass vs an eye ray cast: the same rules per pixel (distance and triangle id).
  * translated by 1e5: the host subtracts the eye in float64 before the float32 upload, so the
    device sees the same numbers up to one float32 rounding of ~1e5*2^-52: cube maps and images
    are required bitwise equal on >= 99.9 % of texels/pixels and within 1e-5 relative elsewhere.
  * scaled by 1e-3 / 1e3 (not powers of two: every float32 coordinate rounds differently):
    distances scale (rel 1e-4 on >= 99.5 %), emptiness flips only at silhouettes, image pixels
    within 2/255 on >= 99 % (an edge pixel may change triangle).
  * geometry at 1e-5 from a cube center: vertices travel eye-relative in float32, so a point
    1e-5 from a center D from the eye carries an absolute error ~ D * 2^-23 — with D ~ 4 that
    is ~5e-7, 5 % of 1e-5. The suite checks the exact (dyadic) layout at the standard
    tolerance and a generic layout at the documented quantization bound (see
    test_geometry_1em5_from_center_generic_layout).
"""

from __future__ import annotations

import copy
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import epr
import reference as R
from epr.tuning import DIRECT_ALL
from epr.cubemap import EMPTY
from knobs import points_path

HERE = Path(__file__).resolve().parent
SCENES = HERE / "scenes"
TECHS = ["mvr", "vir", "epr"]
MIN_FRACTION = 0.995
SIZE = (16, 12)

HEADER = """
background = [0.0, 0.0, 0.0]
[camera]
fov = 60.0
resolution = [16, 12]
[camera.orbit]
center = [0.0, 0.5, 0.0]
radius = 4.0
height = 0.5
start = 0.0
target = [0.0, 0.0, 0.0]
[light]
position = [0.5, 2.0, 3.0]
ambient = 0.4
"""
PROBE = """
[[object]]
name = "probe"
generator = "box"
params = {{ extents = [{e!r}, {e!r}, {e!r}] }}
translate = [{c[0]!r}, {c[1]!r}, {c[2]!r}]
reflective = true
smooth = false
"""


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------

def front(tri, center=(0.0, 0.0, 0.0)):
    """The triangle wound counter-clockwise seen from `center` (its front faces the center)."""
    t = np.asarray(tri, np.float64)
    n = np.cross(t[1] - t[0], t[2] - t[0])
    return t if np.dot(n, t[0] - np.asarray(center)) < 0 else t[[0, 2, 1]]


def write_scene(tmp_path, tag, tris, probe=0.0625, center=(0.0, 0.0, 0.0), header=HEADER, extra=""):
    """A scene of `tris` (one OBJ object holding them all, flat shaded) plus a reflective box of
    side `probe` at `center` (its cube map is the one under test), plus `extra` TOML."""
    lines = [header]
    if len(tris):
        obj = tmp_path / f"{tag}.obj"
        body = []
        for i, t in enumerate(tris):
            body += ["v %r %r %r" % tuple(map(float, p)) for p in t]
        body += [f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}" for i in range(len(tris))]
        obj.write_text("\n".join(body) + "\n")
        lines.append(f'[[object]]\nname = "geom"\nmesh = "{obj.name}"\nsmooth = false\ncolor = [0.9, 0.5, 0.2]\n')
    lines.append(extra)
    lines.append(PROBE.format(e=float(probe), c=[float(x) for x in center]))
    path = tmp_path / f"{tag}.toml"
    path.write_text("\n".join(lines))
    return epr.load_scene(str(path))


def probe_index(scene):
    return next(i for i, o in enumerate(scene.objects) if o.name == "probe")


def render(scene, technique, res, device, frame=0, size=SIZE, **knobs):
    r = epr.Renderer(scene, technique, res, device=device, size=size, **knobs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the cap warning: tested on its own
        f = r.render(frame)
    return r, f


def assert_frame_sane(f, r):
    assert f.image.dtype == np.float32 and np.isfinite(f.image).all()
    assert (f.image >= 0).all() and (f.image <= 1.0 + 1e-6).all()
    s = f.stats
    for k in ("points", "reflective_pixels", "empty_lookups"):
        assert isinstance(s[k], int) and s[k] >= 0, (k, s[k])
    assert s["empty_lookups"] <= s["reflective_pixels"] <= r.width * r.height
    for k, v in s.items():
        if k.endswith("_ms"):
            assert math.isfinite(v) and v >= 0, (k, v)
    for c in f.cubemaps:
        d, _ = epr.decode(c)
        assert not np.isnan(d).any() and (d[np.isfinite(d)] > 0).all()


def check_points(r, f):
    """The point buffer of the last frame: finite, within the cap, per-triangle counts too."""
    if r.config.technique == "mvr" or f.stats["points"] == 0 or r.plan.fused:
        return  # (fused: the cloud never exists in memory)
    if f.stats["chunks"] == 1:
        pts = r.technique.read_points(f.stats["points"])
        for name in ("pos", "axis_u", "normal"):
            assert np.isfinite(pts[name]).all(), f"non-finite {name} in the point buffer"
        assert (pts["pos"][:, 3] > 0).all(), "a point with spacing <= 0"
        assert np.isin(pts["triangle"], r.technique.tri_ids).all()  # a listed triangle (full mesh or level)
    offs, sp = r.technique.read_counts()
    counts = np.diff(offs.astype(np.int64))
    assert counts.max() <= epr.points.MAX_POINTS_PER_TRIANGLE
    assert np.isfinite(sp).all() and (sp >= 0).all()
    assert int(offs[-1]) == f.stats["points"]


def check_cube(words, ref, res, technique, min_fraction=MIN_FRACTION, extra_tol=0.0, band=1, what=""):
    """Cube map `words` of `technique` against the ray cast `ref` (see the module docstring)."""
    assert words.shape == (6, res, res) and words.dtype == np.uint64
    dist, _ = epr.decode(words)
    hit = np.isfinite(dist)
    rh = ref.front_hit
    flips = hit != rh
    sil = R.silhouette_band(rh, band)
    holes = rh & ~hit & ~sil
    allowed_holes = int(0.001 * rh.sum()) if technique == "vir" else 0
    assert not (flips & ~sil & ~holes).any(), f"{what}: {int((flips & ~sil & ~holes).sum())} texels drawn where the ray cast sees nothing"
    assert holes.sum() <= allowed_holes, f"{what}: {int(holes.sum())} holes away from silhouettes"
    assert flips.sum() <= max(4, 0.005 * dist.size) + allowed_holes, f"{what}: {int(flips.sum())} silhouette flips"
    # texels next to a change of the visible object (a depth discontinuity) may show either
    # surface: a moved edge flips their center ray's owner; everywhere else the distance agrees
    both = hit & rh & ~object_band(ref, band)
    if both.any():
        rel = np.abs(dist[both] - ref.front_dist[both]) / ref.front_dist[both]
        tol = R.distance_tolerance(ref, res)[both] + extra_tol
        frac = (rel <= tol).mean()
        assert frac >= min_fraction, f"{what}: {frac:.4%} within tolerance (max rel {rel.max():.3g})"
    return dist


def object_band(ref, width=1):
    """Texels within `width` of a texel whose nearest visible object differs (same face)."""
    band = np.zeros(ref.obj.shape, bool)
    for o in np.unique(ref.obj):
        band |= R.silhouette_band(ref.obj == o, width)
    return band


def ref_cube(scene, r, res, frame=0):
    return R.reference_cubemap(scene, frame, probe_index(scene), res, r.near)


def eye_raycast(scene, frame, width, height):
    """(depth along the view axis, triangle id) per pixel of the eye's view by a float64 ray cast
    through pixel centers (the eye pass keeps the nearest front face; closed scenes: the nearest
    face; it stores that depth, which orders a pixel's surfaces as their distances do)."""
    import trimesh
    from trimesh.ray.ray_triangle import RayMeshIntersector
    from epr.views import camera_basis

    eye, target = scene.eye(frame)
    right, up, fwd = camera_basis(eye, target)
    # the basis is a convention, not under test; its properties are
    np.testing.assert_allclose(np.array([right, up, fwd]) @ np.array([right, up, fwd]).T, np.eye(3), atol=1e-12)
    f = np.asarray(target, np.float64) - eye
    np.testing.assert_allclose(fwd, f / np.linalg.norm(f), atol=1e-12)
    tan_y = math.tan(math.radians(scene.camera.fov) / 2)
    tan_x = tan_y * width / height
    xs = ((np.arange(width) + 0.5) / width * 2 - 1) * tan_x
    ys = (1 - (np.arange(height) + 0.5) / height * 2) * tan_y
    X, Y = np.meshgrid(xs, ys)
    dirs = fwd + X[..., None] * right + Y[..., None] * up
    dirs = (dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)).reshape(-1, 3)
    tris, _ = R.scene_triangles(scene.posed(frame))
    mesh = trimesh.Trimesh(vertices=tris.reshape(-1, 3), faces=np.arange(3 * len(tris)).reshape(-1, 3),
                           process=False, validate=False)
    itri, iray, loc = RayMeshIntersector(mesh).intersects_id(np.broadcast_to(eye, dirs.shape), dirs,
                                                             multiple_hits=True, return_locations=True)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    frontf = np.einsum("ij,ij->i", n[itri], tris[itri, 0] - eye) < 0
    itri, iray, loc = itri[frontf], iray[frontf], loc[frontf]
    d = np.linalg.norm(loc - eye, axis=1)
    depth = (loc - eye) @ fwd
    dist = np.full(len(dirs), np.inf)
    tid = np.full(len(dirs), -1, np.int64)
    order = np.argsort(d, kind="stable")
    first = np.unique(iray[order], return_index=True)[1]
    sel = order[first]
    dist[iray[sel]] = depth[sel]
    tid[iray[sel]] = itri[sel]
    return dist.reshape(height, width), tid.reshape(height, width)


def check_eye(f, scene, frame=0, min_fraction=0.98):
    h, w = f.eye_words.shape
    rd, rt = eye_raycast(scene, frame, w, h)
    words = f.eye_words
    d = (words >> np.uint64(32)).astype(np.uint32).view(np.float32).astype(np.float64)
    hit = words != EMPTY
    d[~hit] = np.inf
    tid = np.where(hit, (words & np.uint64(0xFFFFFFFF)).astype(np.int64), -1)
    rh = np.isfinite(rd)
    if w * h == 1:
        assert hit[0, 0] == rh[0, 0] and tid[0, 0] == rt[0, 0]
    both = hit & rh
    assert (hit == rh).mean() >= min_fraction, f"eye coverage agrees on {(hit == rh).mean():.3f}"
    if both.any():
        same = (tid[both] == rt[both]) | (np.abs(d[both] - rd[both]) <= 1e-3 * rd[both])
        assert same.mean() >= min_fraction
        ok = np.abs(d[both] - rd[both]) <= 1e-3 * rd[both]
        assert ok.mean() >= min_fraction, f"eye depths agree on {ok.mean():.3f}"
    return rh


# ---------------------------------------------------------------------------------------------
# triangles and the reflector's bounding sphere
# ---------------------------------------------------------------------------------------------

def _sphere_case(kind, r):
    """A triangle touching (closest point at distance r), crossing (plane at r/2, extending out
    of the sphere) or inside (all within r/2) the probe's bounding sphere of radius r."""
    if kind == "touching":
        return front([[-3 * r, -3 * r, r], [3 * r, -3 * r, r], [0.0, 3 * r, r]])
    if kind == "crossing":
        return front([[-4 * r, -4 * r, r / 2], [4 * r, -4 * r, r / 2], [0.0, 4 * r, r / 2]])
    return front([[-r / 4, -r / 4, r / 4], [r / 4, -r / 4, r / 4], [0.0, r / 4, r / 4]])


@pytest.mark.parametrize("technique", TECHS)
@pytest.mark.parametrize("kind", ["touching", "crossing", "inside"])
def test_triangle_vs_bounding_sphere(device, tmp_path, kind, technique):
    """A triangle touching / crossing / inside the reflector's bounding sphere (EPR's path bound
    max(0, d - r) is 0 there) is drawn in the cube map as the ray cast sees it."""
    probe = 0.25
    r_sphere = math.sqrt(3) * probe / 2
    scene = write_scene(tmp_path, kind, [_sphere_case(kind, r_sphere)], probe=probe,
                        extra='[[object]]\nname = "room"\ngenerator = "room"\nparams = { extents = [6.0, 6.0, 6.0] }\nsmooth = false\n')
    assert math.isclose(scene.objects[probe_index(scene)].mesh.bounding_radius, r_sphere, rel_tol=1e-12)
    r, f = render(scene, technique, 16, device)
    assert_frame_sane(f, r)
    check_points(r, f)
    ref = ref_cube(scene, r, 16)
    assert (ref.obj == 0).sum() > 20, "the triangle must be visible in the cube map"
    dist = check_cube(f.cubemaps[0], ref, 16, technique, what=kind)
    tri_texels = (ref.obj == 0) & ~R.silhouette_band(ref.obj == 0)
    rel = np.abs(dist[tri_texels] - ref.front_dist[tri_texels]) / ref.front_dist[tri_texels]
    assert (rel <= R.distance_tolerance(ref, 16)[tri_texels]).all(), f"max rel {rel.max():.3g} on the triangle"


@pytest.mark.parametrize("technique", TECHS)
def test_eye_inside_bounding_sphere(device, technique):
    """extreme_mirror_floor: the eye is 0.5 above a 4x4 mirror (bounding radius 2.83). The cube
    map matches the ray cast, the eye pass its own ray cast, the image is finite and has
    reflective pixels with no empty lookup; adaptive resolution gives the maximum."""
    scene = epr.load_scene(str(SCENES / "extreme_mirror_floor.toml"))
    mirror = scene.reflectors[0]
    eye, _ = scene.eye(0)
    assert np.linalg.norm(eye - scene.posed(0)[mirror].center) < scene.posed(0)[mirror].radius
    r, f = render(scene, technique, 16, device, size=(24, 16), adaptive=True, min_cube_res=4, max_cube_res=16)
    assert f.stats["cube_res"] == [16]
    assert_frame_sane(f, r)
    check_points(r, f)
    ref = R.reference_cubemap(scene, 0, mirror, 16, r.near)
    check_cube(f.cubemaps[0], ref, 16, technique, what="mirror floor")
    assert f.stats["reflective_pixels"] > 100 and f.stats["empty_lookups"] == 0
    check_eye(f, scene)
    if technique != "mvr":  # the reflection agrees with MVR's
        _, fm = render(scene, "mvr", 16, device, size=(24, 16), adaptive=True, min_cube_res=4, max_cube_res=16)
        assert np.abs(f.image - fm.image).mean() < 0.02


# ---------------------------------------------------------------------------------------------
# very near and very far geometry
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("technique", TECHS)
def test_geometry_1e5_from_center(device, tmp_path, technique):
    """A triangle 1e5 from the cube center (side 2e5, so it covers a visible part of the +Z
    face): near = 1e-6 x scene radius = 0.1, nothing clipped, distances right to float32."""
    tri = front([[-1e5, -1e5, 1e5], [1e5, -1e5, 1e5], [0.0, 1e5, 1e5]])
    scene = write_scene(tmp_path, "far", [tri])
    r, f = render(scene, technique, 16, device)
    assert math.isclose(r.near, 1e-6 * r.geometry.scene_radius) and r.near > 0.1
    assert_frame_sane(f, r)
    check_points(r, f)
    ref = ref_cube(scene, r, 16)
    assert ref.front_hit.sum() > 50
    dist = check_cube(f.cubemaps[0], ref, 16, technique, what="1e5")
    assert np.nanmin(np.where(np.isfinite(dist), dist, np.nan)) >= 1e5 * (1 - 1e-5)


@pytest.mark.parametrize("technique", TECHS)
def test_geometry_1em5_from_center_exact_layout(device, tmp_path, technique):
    """A triangle 2^-17 (7.6e-6) ... 2^-16 from the cube center, side ~3e-5, with every
    coordinate (eye, center, vertices) dyadic, so the eye-relative float32 upload is exact. The
    near plane (1e-6 x scene radius; the scene holds a room of radius ~5 so near ~ 5e-6) lies
    in front of it: it is drawn, and matches the ray cast at the standard tolerance."""
    a = 2.0 ** -16
    tri = front([[-a, -a, a / 2], [a, -a, a / 2], [0.0, a, a]])
    scene = write_scene(tmp_path, "near", [tri],
                        extra='[[object]]\nname = "room"\ngenerator = "room"\nparams = { extents = [4.0, 4.0, 4.0] }\nsmooth = false\n')
    r, f = render(scene, technique, 16, device)
    assert r.near < a / 2 * 0.5, "the near plane must not clip this triangle"
    assert_frame_sane(f, r)
    check_points(r, f)
    ref = ref_cube(scene, r, 16)
    on_tri = ref.obj == 0
    assert on_tri.sum() > 100, "the triangle must cover much of the +Z face"
    dist = check_cube(f.cubemaps[0], ref, 16, technique, what="1e-5")
    assert (dist[on_tri & ~R.silhouette_band(on_tri)] < 4 * a).all()


def test_geometry_1em5_from_center_generic_layout(device, tmp_path):
    """The same triangle about a cube center at a generic (non-dyadic) position 4.3 from the
    eye: vertices reach the device eye-relative in float32, so each coordinate relative to the
    center is off by up to ~2 ulp(4.3) = 9.5e-7 (a documented limit: ~10 % of 1e-5). MVR is
    checked against the ray cast at that bound: distance error <= 2*sqrt(3)*ulp(D) + the
    usual tolerance, emptiness flips within a band of ceil(err/d / texel angle) + 1 texels."""
    a = 2.0 ** -16
    c = np.array([0.3, 0.7, 0.1])
    tri = front(c + np.array([[-a, -a, a / 2], [a, -a, a / 2], [0.0, a, a]]), c)
    scene = write_scene(tmp_path, "near_generic", [tri], center=c,
                        extra='[[object]]\nname = "room"\ngenerator = "room"\nparams = { extents = [4.0, 4.0, 4.0] }\nsmooth = false\n')
    r, f = render(scene, "mvr", 16, device)
    eye, _ = scene.eye(0)
    D = np.abs(c - eye).max()
    ulp = np.spacing(np.float32(D))
    err = 2 * math.sqrt(3) * float(ulp)
    ref = ref_cube(scene, r, 16)
    on_tri = ref.obj == 0
    assert on_tri.sum() > 100
    dist, _ = epr.decode(f.cubemaps[0])
    band = int(math.ceil(err / (a / 2) / (2 / 16 / 3))) + 1
    core = on_tri & ~R.silhouette_band(on_tri, band)
    assert core.sum() > 20
    assert np.isfinite(dist[core]).all()
    rel = np.abs(dist[core] - ref.front_dist[core]) / ref.front_dist[core]
    assert rel.max() <= err / (a / 2) + 1e-3, f"max rel {rel.max():.3g} beyond the quantization bound"


# ---------------------------------------------------------------------------------------------
# huge, needle and zero-area triangles; seams and corners
# ---------------------------------------------------------------------------------------------

def _huge_triangle():
    """One triangle of the plane n . x = -1, n = (1,1,1)/sqrt(3), extending ~1e3: from the origin
    it covers almost the hemisphere around -n, which reaches into all six cube faces."""
    n = np.ones(3) / math.sqrt(3)
    u = np.array([1.0, -1.0, 0.0]) / math.sqrt(2)
    v = np.cross(n, u)
    p0 = -n
    L = 1e3
    return front([p0 + L * u, p0 + L * (-0.5 * u + 0.866 * v), p0 + L * (-0.5 * u - 0.866 * v)])


@pytest.mark.parametrize("technique", TECHS)
def test_enormous_triangle_spans_all_six_faces(device, tmp_path, technique):
    """Every technique matches the ray cast on all six faces. The triangle needs ~1e10 points for
    VIR (and EPR's points path): over MAX_POINTS_PER_TRIANGLE it gets none and is rasterized into
    the maps its points would have served instead (counted as capped, no warning: nothing is
    lost), so VIR leaves no hole. EPR as CPUs run it by default (the count writing every pair
    itself) needs no points and no raster."""
    scene = write_scene(tmp_path, "huge", [_huge_triangle()])
    r = epr.Renderer(scene, technique, 16, device=device, size=SIZE, **(points_path() if technique == "epr" else {}))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        f = r.render(0)
        f2 = r.render(0)
    assert not [x for x in w if issubclass(x.category, RuntimeWarning)]
    assert_frame_sane(f, r)
    check_points(r, f)
    ref = ref_cube(scene, r, 16)
    assert all(ref.front_hit[k].any() for k in range(6)), "the triangle must reach every face"
    check_cube(f.cubemaps[0], ref, 16, technique, what="huge")
    np.testing.assert_array_equal(f.cubemaps[0], f2.cubemaps[0])
    if technique == "mvr":
        return
    assert f.stats["capped_triangles"] == 1 == f2.stats["capped_triangles"]
    assert f.stats["points"] == 0 and f.stats["raster_ms"] > 0
    if technique == "epr":
        d = epr.Renderer(scene, technique, 16, device=device, size=SIZE, direct_centers=DIRECT_ALL)
        fd = d.render(0)
        assert fd.stats["points"] == 0 and fd.stats["capped_triangles"] == 0
        assert_frame_sane(fd, d)
        check_cube(fd.cubemaps[0], ref, 16, technique, what="huge, written by the count")


@pytest.mark.parametrize("technique", TECHS)
def test_needles_and_zero_area_triangles(device, tmp_path, technique):
    """Zero-area triangles (a repeated vertex, three collinear vertices) draw nothing and make
    no point: the cube map and image equal those of the scene without them, bitwise. A needle
    (length 1, width 1e-7) costs O(length/s) points, never O((length/s)^2), and every texel
    it writes lies on its plane, within one texel of its segment."""
    base = front([[-0.5, -0.5, 1.0], [0.5, -0.5, 1.0], [0.0, 0.5, 1.0]])
    zero = [np.array([[0.2, 0.1, -1.0], [0.2, 0.1, -1.0], [0.4, 0.3, -1.0]]),
            np.array([[-0.3, 0.0, -1.0], [0.0, 0.0, -1.0], [0.3, 0.0, -1.0]])]
    _, f0 = render(write_scene(tmp_path, "base", [base]), technique, 16, device)
    r1, f1 = render(write_scene(tmp_path, "zero", [base] + zero), technique, 16, device)
    np.testing.assert_array_equal(f0.cubemaps[0], f1.cubemaps[0])
    np.testing.assert_array_equal(f0.image.view(np.uint32), f1.image.view(np.uint32))
    assert f0.stats["points"] == f1.stats["points"]
    if technique != "mvr" and not r1.plan.fused:
        offs, sp = r1.technique.read_counts()
        counts = np.diff(offs.astype(np.int64))
        assert (counts[1:] == 0).all() and (sp[1:] == 0).all()
    check_points(r1, f1)
    # the needle, along x at z = -1 (the -Z face), 1e-7 wide
    w = 1e-7
    needle = front([[-0.5, 0.0, -1.0], [0.5, 0.0, -1.0], [0.0, w, -1.0]])
    rn, fn = render(write_scene(tmp_path, "needle", [needle]), technique, 64, device)
    assert_frame_sane(fn, rn)
    check_points(rn, fn)
    if technique != "mvr":
        s_min = 1.0 * math.sqrt(2) / 3 * 0.9 / 64  # VIR spacing at the needle's nearest point
        assert fn.stats["points"] <= 4 * (1.2 / s_min + 2), "a needle must cost O(length / s) points"
    dist, _ = epr.decode(fn.cubemaps[0])
    hit = np.isfinite(dist)
    dirs = R.gl_texel_directions(64)
    assert not hit[:4].any() and not hit[4].any(), "the needle is only visible in -Z"
    d = dirs[hit]
    t = -1.0 / d[:, 2]                       # where the texel's ray meets the plane z = -1
    np.testing.assert_allclose(dist[hit], t, rtol=1e-4)
    p = d * t[:, None]
    texel = 2.0 / 64 * math.sqrt(2) * np.abs(t)  # one texel's footprint on the plane
    assert (np.abs(p[:, 1]) <= texel + w).all() and (np.abs(p[:, 0]) <= 0.5 + texel).all()


@pytest.mark.parametrize("technique", TECHS)
@pytest.mark.parametrize("res", [5, 16])
def test_vertices_on_face_seams_and_corners(device, technique, res):
    """extreme_cube_room: the room's 8 vertices lie exactly on the cube-map corner directions
    (|x| = |y| = |z|), its 12 edges on face seams or face diagonals (through texel centers at
    any resolution). No texel may be empty (watertight across seams and corners) and each
    distance is the analytic sqrt(1 + sc^2 + tc^2)."""
    scene = epr.load_scene(str(SCENES / "extreme_cube_room.toml"))
    r, f = render(scene, technique, res, device)
    assert_frame_sane(f, r)
    check_points(r, f)
    dist, _ = epr.decode(f.cubemaps[0])
    assert np.isfinite(dist).all(), f"{int((~np.isfinite(dist)).sum())} holes"
    c = R.texel_center_sc(res, np.arange(res))
    tc, sc = np.meshgrid(c, c, indexing="ij")
    exact = np.sqrt(1 + sc ** 2 + tc ** 2)
    np.testing.assert_allclose(dist, np.broadcast_to(exact, dist.shape), rtol=R.distance_tolerance(
        R.RefCube(None, None, None, None, None, None, np.broadcast_to(1 / exact, dist.shape)), res).max())
    check_cube(f.cubemaps[0], R.reference_cubemap(scene, 0, 1, res, r.near), res, technique, what="seams")


# ---------------------------------------------------------------------------------------------
# the whole scene translated and scaled
# ---------------------------------------------------------------------------------------------

def transformed(scene, shift=(0.0, 0.0, 0.0), scale=1.0):
    """A copy of `scene` with every position scaled about the origin by `scale`, then shifted."""
    s = copy.deepcopy(scene)
    shift = np.asarray(shift, np.float64)
    for o in s.objects:
        o.translate = o.translate * scale + shift
        o.scale = o.scale * scale
    orb = s.camera.orbit
    orb.center = orb.center * scale + shift
    orb.target = orb.target * scale + shift
    orb.radius *= scale
    orb.height = orb.height * scale + shift[1]
    s.light.position = s.light.position * scale + shift
    return s


@pytest.mark.parametrize("technique", TECHS)
def test_scene_translated_by_1e5(device, load_test_scene, technique):
    scene = load_test_scene("room")
    moved = transformed(scene, shift=(1e5, -1e5, 1e5))
    _, a = render(scene, technique, 16, device, frame=1, size=(32, 24))
    rb, b = render(moved, technique, 16, device, frame=1, size=(32, 24))
    assert_frame_sane(b, rb)
    np.testing.assert_allclose(b.cube_centers, a.cube_centers + [1e5, -1e5, 1e5], rtol=0, atol=1e-9)
    for x, y in zip(a.cubemaps, b.cubemaps):
        assert (x == y).mean() >= 0.999
        dx, _ = epr.decode(x)
        dy, _ = epr.decode(y)
        np.testing.assert_array_equal(np.isfinite(dx), np.isfinite(dy))
        m = np.isfinite(dx)
        np.testing.assert_allclose(dy[m], dx[m], rtol=1e-5)
    same = (a.image == b.image).all(axis=-1)
    assert same.mean() >= 0.999
    np.testing.assert_allclose(b.image, a.image, atol=1e-5)


@pytest.mark.parametrize("technique", TECHS)
@pytest.mark.parametrize("k", [1e-3, 1e3])
def test_scene_scaled(device, load_test_scene, technique, k):
    scene = load_test_scene("room")
    _, a = render(scene, technique, 16, device, frame=1, size=(32, 24))
    rb, b = render(transformed(scene, scale=k), technique, 16, device, frame=1, size=(32, 24))
    assert_frame_sane(b, rb)
    assert math.isclose(rb.near, 1e-6 * rb.geometry.scene_radius)
    for x, y in zip(a.cubemaps, b.cubemaps):
        dx, _ = epr.decode(x)
        dy, _ = epr.decode(y)
        hx, hy = np.isfinite(dx), np.isfinite(dy)
        flips = hx != hy
        assert not (flips & ~R.silhouette_band(hx)).any() and flips.sum() <= 8
        m = hx & hy
        rel = np.abs(dy[m] / k - dx[m]) / dx[m]
        assert (rel <= 1e-4).mean() >= MIN_FRACTION, f"max rel {rel.max():.3g}"
    close = (np.abs(b.image - a.image) <= 2 / 255).all(axis=-1)
    assert close.mean() >= 0.99


# ---------------------------------------------------------------------------------------------
# cube-map resolutions, reflector counts
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("technique", TECHS)
@pytest.mark.parametrize("res", [1, 2, 3, 5])
def test_small_cube_resolutions(device, load_test_scene, technique, res):
    """Resolutions 1, 2, 3, 5 (non powers of two) of the room scene's two reflectors against
    the ray cast; at res 1 each face is its center ray (no silhouette band: exact hits)."""
    scene = load_test_scene("room")
    r, f = render(scene, technique, res, device)
    assert f.stats["cube_res"] == [res, res]
    assert_frame_sane(f, r)
    check_points(r, f)
    for k, oi in enumerate(scene.reflectors):
        ref = R.reference_cubemap(scene, 0, oi, res, r.near)
        check_cube(f.cubemaps[k], ref, res, technique, what=f"res {res} reflector {k}")
        d, _ = epr.decode(f.cubemaps[k])
        assert np.isfinite(d).all(), "the closed room fills every texel"


@pytest.mark.parametrize("technique", ["mvr", "epr"])
def test_cube_resolution_1024(device, tmp_path, technique):
    """Res 1024 on a tiny scene: one triangle on the +Z face (plane z = 1) against the analytic
    reference (texel centers inside the triangle in face coordinates, distance sqrt(1+sc^2+tc^2)),
    emptiness allowed to differ only within one texel of its edges."""
    res = 1024
    verts = np.array([[-0.25, -0.25, 1.0], [0.25, -0.25, 1.0], [0.0, 0.25, 1.0]])
    scene = write_scene(tmp_path, "r1024", [front(verts)])
    r, f = render(scene, technique, res, device, size=(8, 6))
    check_points(r, f)
    dist, _ = epr.decode(f.cubemaps[0])
    assert not np.isfinite(dist[[0, 1, 2, 3, 5]]).any()
    c = R.texel_center_sc(res, np.arange(res))
    tc, sc = np.meshgrid(c, c, indexing="ij")
    x, y = sc, -tc          # +Z face: sc = x, tc = -y at z = 1
    P = np.stack([x, y], -1)

    def edge(a, b):
        return (b[0] - a[0]) * (P[..., 1] - a[1]) - (b[1] - a[1]) * (P[..., 0] - a[0])

    v = verts[:, :2]
    e = np.stack([edge(v[0], v[1]), edge(v[1], v[2]), edge(v[2], v[0])])
    lens = np.array([np.linalg.norm(v[(i + 1) % 3] - v[i]) for i in range(3)])
    sd = (e / lens[:, None, None]).min(axis=0)   # signed distance (face units) to the nearest edge
    inside = sd > 0
    near_edge = np.abs(sd) <= 2.0 / res * 1.5
    hit = np.isfinite(dist[4])
    assert not ((hit != inside) & ~near_edge).any()
    exact = np.sqrt(1 + sc ** 2 + tc ** 2)
    np.testing.assert_allclose(dist[4][hit], exact[hit], rtol=2e-5)
    assert inside.sum() > 0.02 * res * res


@pytest.mark.parametrize("technique", TECHS)
def test_zero_reflectors(device, load_test_scene, technique):
    """No mirror: no cube map, no point, every technique gives the bitwise same image, and the
    eye pass matches the eye ray cast."""
    scene = copy.deepcopy(load_test_scene("room"))
    for o in scene.objects:
        o.reflective = False
    scene.reflectors = []
    r, f = render(scene, technique, 16, device, size=(32, 24))
    assert f.cubemaps == [] and f.cube_centers.shape == (0, 3)
    assert f.stats["reflectors"] == 0 and f.stats["points"] == 0 and f.stats["reflective_pixels"] == 0
    assert_frame_sane(f, r)
    check_eye(f, scene)
    _, fm = render(scene, "mvr", 16, device, size=(32, 24))
    np.testing.assert_array_equal(f.image.view(np.uint32), fm.image.view(np.uint32))


def test_64_reflectors(device):
    """The breakfast room with its maximum of 64 mirrors (size 0.002): 64 cube maps; MVR matches
    the ray cast (4 of them), VIR and EPR match MVR on >= 99 % of every cube's covered texels."""
    scene = epr.load_scene("breakfast", generator={"reflectors": 64, "size": 0.002},
                           camera={"resolution": [32, 18]})
    assert len(scene.reflectors) == 64
    frames = {}
    for t in TECHS:
        r, f = render(scene, t, 8, device, size=(32, 18))
        assert len(f.cubemaps) == 64 and f.stats["cube_res"] == [8] * 64
        assert_frame_sane(f, r)
        check_points(r, f)
        frames[t] = (r, f)
    r, fm = frames["mvr"]
    for k in (0, 21, 42, 63):
        check_cube(fm.cubemaps[k], R.reference_cubemap(scene, 0, scene.reflectors[k], 8, r.near), 8, "mvr",
                   what=f"reflector {k}")
    for t in ("vir", "epr"):
        f = frames[t][1]
        agree = covered = 0
        for a, b in zip(fm.cubemaps, f.cubemaps):
            dm, _ = epr.decode(a)
            dt, _ = epr.decode(b)
            cov = np.isfinite(dm)
            agree += int((cov & (np.abs(dt - dm) <= 1e-2 * dm)).sum())
            covered += int(cov.sum())
        assert covered > 0 and agree >= 0.99 * covered, f"{t}: {agree}/{covered}"
        assert np.abs(f.image - fm.image).mean() < 0.02


# ---------------------------------------------------------------------------------------------
# the eye: straight up / down, extreme fields of view, one pixel
# ---------------------------------------------------------------------------------------------

def _eye_scene(tmp_path, tag, fov=60.0, target=None, res=(24, 16)):
    """The room test scene's geometry with its own camera: the eye at (0.3, 1.0, 0.6)."""
    tgt = target if target is not None else [0.3, 1.0, -1.0]
    header = f"""
background = [0.0, 0.0, 0.0]
[camera]
fov = {float(fov)!r}
resolution = [{res[0]}, {res[1]}]
[camera.orbit]
center = [0.3, 1.0, 0.0]
radius = 0.6
height = 1.0
start = 0.0
target = [{tgt[0]!r}, {tgt[1]!r}, {tgt[2]!r}]
[light]
position = [0.5, 2.5, 0.5]
ambient = 0.3
"""
    text = (SCENES / "room.toml").read_text()
    objects = text[text.index("[[object]]"):]
    p = tmp_path / f"{tag}.toml"
    p.write_text(header + objects)
    return epr.load_scene(str(p))


@pytest.mark.parametrize("technique", TECHS)
@pytest.mark.parametrize("direction", ["up", "down"])
def test_camera_straight_up_or_down(device, tmp_path, direction, technique):
    """The orbit target straight above / below the eye (forward = +-Y, parallel to the default
    up): the basis stays orthonormal, the eye pass matches the eye ray cast."""
    target = [0.3, 2.9, 0.6] if direction == "up" else [0.3, 0.2, 0.6]
    scene = _eye_scene(tmp_path, direction, target=target)
    r, f = render(scene, technique, 8, device, size=(24, 16))
    assert_frame_sane(f, r)
    rh = check_eye(f, scene)
    assert rh.all(), "inside the closed room every pixel sees a wall"


@pytest.mark.parametrize("technique", TECHS)
@pytest.mark.parametrize("fov", [1.0, 170.0])
def test_extreme_fov(device, tmp_path, fov, technique):
    """fov 1 deg (the mirror "center" fills the view) and 170 deg: the eye pass matches the eye
    ray cast, the image is finite, and the EPR spacing (from a tiny / huge pixel angle) still
    gives finite, capped points."""
    scene = _eye_scene(tmp_path, f"fov{int(fov)}", fov=fov, target=[0.3, 1.1, -0.2])
    r, f = render(scene, technique, 8, device, size=(24, 16))
    assert_frame_sane(f, r)
    check_points(r, f)
    check_eye(f, scene, min_fraction=0.97)
    if fov == 1.0:
        assert f.stats["reflective_pixels"] == 24 * 16, "the mirror fills a 1-degree view"
    assert f.stats["empty_lookups"] == 0


@pytest.mark.parametrize("technique", TECHS)
def test_eye_resolution_1x1(device, tmp_path, technique):
    """A 1x1 eye image sees along the view axis: the same pixel as the center of a 3x3 image."""
    scene = _eye_scene(tmp_path, "one", target=[0.31, 1.08, -0.2])  # off the sphere's vertices
    r1, f1 = render(scene, technique, 8, device, size=(1, 1), adaptive=True, min_cube_res=2, max_cube_res=8)
    assert f1.image.shape == (1, 1, 3)
    assert_frame_sane(f1, r1)
    check_eye(f1, scene)
    _, f3 = render(scene, technique, 8, device, size=(3, 3), adaptive=True, min_cube_res=2, max_cube_res=8)
    assert f1.eye_words[0, 0] & np.uint64(0xFFFFFFFF) == f3.eye_words[1, 1] & np.uint64(0xFFFFFFFF)
    np.testing.assert_allclose(f1.image[0, 0], f3.image[1, 1], atol=2e-2)


# ---------------------------------------------------------------------------------------------
# the sampling formulas at their limits
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("technique", ["vir", "epr"])
def test_point_buffer_finite_and_capped_at_the_limits(device, tmp_path, technique):
    """One scene holding every extreme at once (a triangle 1e5 away, one 2^-17 from the center,
    one enormous, a needle, zero-area ones, one inside the bounding sphere), with density_scale
    at its bounds: no inf or NaN anywhere in the point buffer, no triangle over the cap sampled
    (those get no points: they are rasterized)."""
    a = 2.0 ** -16
    tris = [front([[-1e5, -1e5, 1e5], [1e5, -1e5, 1e5], [0.0, 1e5, 1e5]]),
            front([[-a, -a, -a / 2], [a, -a, -a / 2], [0.0, a, -a]]),
            _huge_triangle(),
            front([[-0.5, 2.0, -1.0], [0.5, 2.0, -1.0], [0.0, 2.0 + 1e-7, -1.0]]),
            np.array([[0.2, 0.1, -3.0], [0.2, 0.1, -3.0], [0.4, 0.3, -3.0]]),
            front([[-0.01, -0.01, 0.02], [0.01, -0.01, 0.02], [0.0, 0.01, 0.02]])]
    scene = write_scene(tmp_path, "all", tris)
    for density in (1e-3, 1.0, 1e3):
        r, f = render(scene, technique, 32, device, density_scale=density, **points_path())
        assert_frame_sane(f, r)
        check_points(r, f)
        if density >= 1.0:  # coarser EPR spacing (density 1e-3) can leave it under the cap
            assert f.stats["capped_triangles"] >= 1  # the enormous one at least
        elif technique == "vir":
            assert f.stats["capped_triangles"] >= 1  # VIR ignores density_scale
        if r.plan.fused:
            continue
        offs, sp = r.technique.read_counts()
        counts = np.diff(offs.astype(np.int64))
        assert counts[4] == 0 and sp[4] == 0  # the zero-area one
        assert counts.max() <= epr.points.MAX_POINTS_PER_TRIANGLE
        if density >= 1.0 or technique == "vir":
            assert counts[2] == 0 and sp[2] == 0  # the enormous one: over the cap, rasterized, no points
    if technique == "epr":  # as CPUs render it by default: the count writes every pair it can itself
        for density in (1e-3, 1.0, 1e3):
            r, f = render(scene, technique, 32, device, density_scale=density, direct_centers=DIRECT_ALL)
            assert_frame_sane(f, r)
            check_points(r, f)
            assert f.stats["capped_triangles"] == 0 and f.stats["texels_direct"] > 0


# ---------------------------------------------------------------------------------------------
# memory budget
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("atomics", ["auto", "fallback"])
@pytest.mark.parametrize("technique", ["vir", "epr"])
def test_tiny_memory_budget_chunks_bitwise_equal(device, load_test_scene, technique, atomics):
    """A budget of ~1/7 of the cloud: the frame is emitted and splatted in chunks whose cube
    maps, eye buffer and image are bitwise those of the one-chunk frame; also in the two-pass
    fallback, where every chunk's distances must land before any chunk's payload pass."""
    scene = load_test_scene("outside")
    res = 64 if technique == "epr" else 16  # EPR writes every pair of a 16^2 frame itself: no cloud
    rw, whole = render(scene, technique, res, device, frame=1, fused=False, **points_path())  # the cloud in memory
    assert whole.stats["chunks"] == 1
    offs, _ = rw.technique.read_counts()
    biggest = int(np.diff(offs.astype(np.int64)).max())
    budget = max(whole.stats["points"] // 7, biggest) * epr.points.POINT.itemsize
    assert budget < whole.stats["points"] * epr.points.POINT.itemsize // 2
    r, parts = render(scene, technique, res, device, frame=1, memory_budget=budget, fused=False, atomics=atomics,
                      **points_path())
    offs, _ = r.technique.read_counts()
    biggest = int(np.diff(offs.astype(np.int64)).max())
    assert biggest * epr.points.POINT.itemsize <= budget, "test setup: every triangle must fit"
    assert parts.stats["chunks"] > 1
    assert parts.stats["points"] == whole.stats["points"]
    for x, y in zip(whole.cubemaps, parts.cubemaps):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(whole.eye_words, parts.eye_words)
    np.testing.assert_array_equal(whole.image.view(np.uint32), parts.image.view(np.uint32))


@pytest.mark.parametrize("technique", ["vir", "epr"])
def test_memory_budget_below_one_triangle_is_refused(device, load_test_scene, technique):
    scene = load_test_scene("outside")
    for res in (16, 64):  # a cube-map size at which some triangle needs more than one point
        rw, _ = render(scene, technique, res, device, frame=0, fused=False, **points_path())
        offs, _ = rw.technique.read_counts()
        biggest = int(np.diff(offs.astype(np.int64)).max())
        if biggest >= 2:
            break
    assert biggest >= 2, "test setup: some triangle must need two points"
    r = epr.Renderer(scene, technique, res, device=device, size=SIZE, fused=False,  # fused keeps no cloud to budget
                     memory_budget=(biggest - 1) * epr.points.POINT.itemsize, **points_path())
    with pytest.raises(epr.InputError, match="--memory-budget") as e:
        r.render(0)
    assert "raise it to at least" in str(e.value)


# ---------------------------------------------------------------------------------------------
# determinism
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("technique", TECHS)
def test_bitwise_equal_across_work_groups_and_atomics(device, load_test_scene, technique):
    scene = load_test_scene("room")
    variants = [dict(work_group=None), dict(work_group=0), dict(work_group=1), dict(work_group=7), dict(work_group=64),
                dict(atomics="fallback"), dict(atomics="fallback", work_group=7)]
    if device.caps.int64_atomics:
        variants.append(dict(atomics="64", work_group=7))
    out = [render(scene, technique, 16, device, frame=1, size=(20, 15), **v)[1] for v in variants]
    ref = out[0]
    assert all((c != EMPTY).mean() > 0.5 for c in ref.cubemaps)
    for v, f in zip(variants[1:], out[1:]):
        for a, b in zip(ref.cubemaps, f.cubemaps):
            np.testing.assert_array_equal(a, b, err_msg=str(v))
        np.testing.assert_array_equal(ref.eye_words, f.eye_words, err_msg=str(v))
        np.testing.assert_array_equal(ref.image.view(np.uint32), f.image.view(np.uint32), err_msg=str(v))
        assert f.stats["points"] == ref.stats["points"]
