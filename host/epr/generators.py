"""Named procedural meshes and the procedural breakfast room.

Every mesh generator returns `(vertices (V,3) float64, faces (F,3) int32)` in its own local
frame, Y up. Closed meshes are consistently wound counter-clockwise seen from outside (outward
normals); `room` is the one exception and faces inward; `plane` is open and faces +Y.

Generators are called by name through `generate_mesh(name, params, source)`, which validates
`params` strictly (unknown names, wrong types and out-of-range values raise `InputError`
naming `source`). Groups of objects (`breakfast_room`) are called through `generate_group`;
they return object tables in the same form as a scene file's `[[object]]` entries.

The small checking helpers here (`check_float`, `check_vec`, ...) are the scene's checks, shared
with `epr.scene` (scene files) and `epr.build` (scenes built in code).
"""

from __future__ import annotations

import math

import numpy as np

from epr.errors import InputError

# Ceiling on the triangles one generated mesh may have, so a typo cannot exhaust memory.
MAX_GENERATED_TRIANGLES = 8_000_000

# --------------------------------------------------------------------------------------------
# Checking helpers (shared with epr.scene and epr.build). `where` is the key path named in the message.
# --------------------------------------------------------------------------------------------


def fmt(value) -> str:
    """A short repr of a bad value for an error message."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _interval(lo, hi, lo_open, hi_open) -> str:
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    a = "-inf" if lo is None else f"{lo:g}"
    b = "inf" if hi is None else f"{hi:g}"
    return f"{left}{a}, {b}{right}"


def _in_range(x, lo, hi, lo_open, hi_open) -> bool:
    if lo is not None and (x <= lo if lo_open else x < lo):
        return False
    if hi is not None and (x >= hi if hi_open else x > hi):
        return False
    return True


def check_float(value, where, source, lo=None, hi=None, lo_open=False, hi_open=False) -> float:
    """A finite number (int or float, not bool) in the given interval, as float."""
    if not is_number(value):
        raise InputError(source, f"{where} must be a number, got {fmt(value)}")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise InputError(source, f"{where} must be a finite number, got {fmt(value)}")
    if not _in_range(x, lo, hi, lo_open, hi_open):
        raise InputError(
            source, f"{where} must be in {_interval(lo, hi, lo_open, hi_open)}, got {fmt(value)}"
        )
    return x


def check_int(value, where, source, lo=None, hi=None) -> int:
    """An integer (not bool) in [lo, hi]."""
    if not isinstance(value, int) or isinstance(value, bool):
        raise InputError(source, f"{where} must be an integer, got {fmt(value)}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise InputError(source, f"{where} must be in {_interval(lo, hi, False, False)}, got {fmt(value)}")
    return int(value)


def check_bool(value, where, source) -> bool:
    if not isinstance(value, bool):
        raise InputError(source, f"{where} must be true or false, got {fmt(value)}")
    return value


def check_str(value, where, source) -> str:
    if not isinstance(value, str) or not value:
        raise InputError(source, f"{where} must be a non-empty string, got {fmt(value)}")
    return value


def check_vec(value, where, source, n=3, lo=None, hi=None, lo_open=False, hi_open=False,
              nonzero=False) -> np.ndarray:
    """A list of exactly n finite numbers, each in the interval (and nonzero if asked)."""
    if not isinstance(value, (list, tuple)) or len(value) != n or not all(is_number(x) for x in value):
        raise InputError(source, f"{where} must be a list of {n} numbers, got {fmt(value)}")
    out = np.array([check_float(x, where, source, lo, hi, lo_open, hi_open) for x in value],
                   dtype=np.float64)
    if nonzero and np.any(out == 0.0):
        raise InputError(source, f"{where} components must be nonzero, got {fmt(value)}")
    return out


def check_table(value, where, source, allowed) -> dict:
    """A table (dict) whose keys are all in `allowed`."""
    if not isinstance(value, dict):
        raise InputError(source, f"{where} must be a table, got {fmt(value)}")
    for key in value:
        if key not in allowed:
            names = ", ".join(sorted(allowed)) or "none"
            raise InputError(source, f"unknown key {where}.{key} (allowed: {names})" if where
                             else f"unknown key {key} (allowed: {names})")
    return value


# --------------------------------------------------------------------------------------------
# Parameter specifications. Each checker is f(value, where, source) -> validated value.
# --------------------------------------------------------------------------------------------


def _num(lo=None, hi=None, lo_open=False, hi_open=False):
    return lambda v, w, s: check_float(v, w, s, lo, hi, lo_open, hi_open)


def _int(lo, hi):
    return lambda v, w, s: check_int(v, w, s, lo, hi)


def _vec(n, lo=None, hi=None, lo_open=False):
    return lambda v, w, s: check_vec(v, w, s, n, lo, hi, lo_open)


def _segs(n, lo, hi):
    """An int (used for all n counts) or a list of n ints, each in [lo, hi]."""

    def check(v, w, s):
        if isinstance(v, list):
            if len(v) != n:
                raise InputError(s, f"{w} must be an integer or a list of {n} integers, got {fmt(v)}")
            return tuple(check_int(x, w, s, lo, hi) for x in v)
        return (check_int(v, w, s, lo, hi),) * n

    return check


def _profile(v, w, s):
    """A list of >= 2 [radius, height] pairs, radius >= 0 (> 0 except at the two ends)."""
    if not isinstance(v, list) or len(v) < 2 or len(v) > 10_000:
        raise InputError(s, f"{w} must be a list of at least 2 [radius, height] pairs, got {fmt(v)}")
    pts = np.array([check_vec(p, f"{w}[{i}]", s, 2) for i, p in enumerate(v)])
    if np.any(pts[:, 0] < 0) or np.any(pts[1:-1, 0] <= 0):
        raise InputError(s, f"{w} radii must be > 0 (>= 0 at the two ends), got {fmt(v)}")
    if np.any(np.linalg.norm(np.diff(pts, axis=0), axis=1) == 0):
        raise InputError(s, f"{w} has repeated consecutive points")
    if pts[0, 0] == 0 and pts[-1, 0] == 0 and len(pts) == 2:
        raise InputError(s, f"{w} encloses no surface")
    return pts


_LEN = _num(0.0, 1e6, lo_open=True)  # a positive length

# --------------------------------------------------------------------------------------------
# Mesh building blocks
# --------------------------------------------------------------------------------------------


def signed_volume(vertices, faces) -> float:
    """Signed volume of a closed triangle mesh (> 0 when wound outward)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _orient(vertices, faces, outward=True):
    """Flip a consistently wound closed mesh, if needed, so its normals face out (or in)."""
    if (signed_volume(vertices, faces) > 0) != outward:
        faces = faces[:, ::-1]
    return vertices, np.ascontiguousarray(faces, dtype=np.int32)


def _rings(rings, closed=False, start_pole=None, end_pole=None):
    """Faces joining rings of points into one consistently wound surface.

    rings: (R, M, 3) points; ring r, point m; points wrap around (m = M-1 joins m = 0).
    closed: ring R-1 joins ring 0 (a tube closed into a loop). start_pole / end_pole: a point
    joined by a triangle fan to ring 0 / ring R-1 (closes the ends).
    """
    R, M, _ = rings.shape
    verts = [rings.reshape(-1, 3)]
    r = np.arange(R if closed else R - 1)
    m = np.arange(M)
    rr, mm = np.meshgrid(r, m, indexing="ij")
    a = rr * M + mm
    b = ((rr + 1) % R) * M + mm
    c = ((rr + 1) % R) * M + (mm + 1) % M
    d = rr * M + (mm + 1) % M
    faces = [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    n = R * M
    if start_pole is not None:
        verts.append(np.asarray(start_pole, np.float64)[None])
        faces.append(np.stack([np.full(M, n), m, (m + 1) % M], -1))
        n += 1
    if end_pole is not None:
        verts.append(np.asarray(end_pole, np.float64)[None])
        last = (R - 1) * M
        faces.append(np.stack([np.full(M, n), last + (m + 1) % M, last + m], -1))
    return np.concatenate(verts), np.concatenate(faces).astype(np.int32)


def _budget(n_tris):
    if n_tris > MAX_GENERATED_TRIANGLES:
        raise ValueError("too many triangles")  # turned into InputError by generate_mesh


# --------------------------------------------------------------------------------------------
# Mesh generators
# --------------------------------------------------------------------------------------------


def _box_corners(extents):
    """Axis-aligned box centered at the origin."""
    h = np.asarray(extents, np.float64) / 2.0
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)],
                       np.float64) * h
    # Corner index = 4*ix + 2*iy + iz. Each face is listed CCW seen from outside.
    quads = [(0, 1, 3, 2), (4, 6, 7, 5),  # -x, +x
             (0, 4, 5, 1), (2, 3, 7, 6),  # -y, +y
             (0, 2, 6, 4), (1, 5, 7, 3)]  # -z, +z
    faces = np.array([[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads])
    return _orient(corners, faces, outward=True)


def box(extents, segments=1):
    """An axis-aligned box centered at the origin, each side split into a segments x segments
    grid (large triangles are costly for the point techniques)."""
    if segments == 1:
        return _box_corners(extents)
    _budget(12 * segments * segments)
    h = np.asarray(extents, np.float64) / 2
    g = np.linspace(-1.0, 1.0, segments + 1)
    gu, gv = np.meshgrid(g, g, indexing="ij")
    i, j = np.meshgrid(np.arange(segments), np.arange(segments), indexing="ij")
    a = (i * (segments + 1) + j).ravel()
    b, c, d = a + segments + 1, a + segments + 2, a + 1
    verts, faces = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            # in-plane axes (u, w) with u x w = sign * e_axis, the outward normal
            u_ax, w_ax = (axis + 1) % 3, (axis + 2) % 3
            p = np.zeros((gu.size, 3))
            p[:, axis] = sign
            p[:, u_ax] = gu.ravel() * sign
            p[:, w_ax] = gv.ravel()
            base = sum(len(x) for x in verts)
            verts.append(p * h)
            faces.append(np.stack([a, b, c], 1) + base)
            faces.append(np.stack([a, c, d], 1) + base)
    return _orient(np.concatenate(verts), np.concatenate(faces), outward=True)


def room(extents, segments=1):
    """A box whose triangles face inward (walls, floor and ceiling seen from inside)."""
    v, f = box(extents, segments)
    return _orient(v, f, outward=False)


def plane(extents, segments=1):
    """A rectangle in the XZ plane (y = 0) facing +Y, split into a segments x segments grid."""
    _budget(2 * segments * segments)
    sx, sz = extents
    xs = np.linspace(-sx / 2, sx / 2, segments + 1)
    zs = np.linspace(-sz / 2, sz / 2, segments + 1)
    X, Z = np.meshgrid(xs, zs, indexing="ij")
    v = np.stack([X, np.zeros_like(X), Z], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(segments), np.arange(segments), indexing="ij")
    a = i * (segments + 1) + j
    b, c, d = a + 1, a + segments + 2, a + segments + 1
    # a=(x_i,z_j), b=(x_i,z_j+1), d=(x_i+1,z_j): (d-a) x (b-a) = +x cross +z = -y, so use a,b,c.
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                        np.stack([a, c, d], -1).reshape(-1, 3)])
    return v, f.astype(np.int32)


def sphere(radius=1.0, subdivisions=3):
    """Icosphere."""
    import trimesh

    _budget(20 * 4**subdivisions)
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return _orient(np.asarray(m.vertices, np.float64), np.asarray(m.faces), outward=True)


def torus(major=1.0, minor=0.25, major_segments=48, minor_segments=24):
    """Torus around the Y axis."""
    _budget(2 * major_segments * minor_segments)
    th = np.linspace(0, 2 * np.pi, major_segments, endpoint=False)[:, None]
    ph = np.linspace(0, 2 * np.pi, minor_segments, endpoint=False)[None, :]
    rad = major + minor * np.cos(ph)
    pts = np.stack(np.broadcast_arrays(rad * np.cos(th), minor * np.sin(ph), rad * np.sin(th)), -1)
    return _orient(*_rings(pts, closed=True))


def twisted_torus(major=1.0, minor=(0.3, 0.12), twists=3, major_segments=96, minor_segments=24):
    """Torus with an elliptical cross-section that turns `twists` half-turns around the loop."""
    _budget(2 * major_segments * minor_segments)
    th = np.linspace(0, 2 * np.pi, major_segments, endpoint=False)[:, None]
    ph = np.linspace(0, 2 * np.pi, minor_segments, endpoint=False)[None, :]
    alpha = twists * th / 2.0
    u0, w0 = minor[0] * np.cos(ph), minor[1] * np.sin(ph)
    u = u0 * np.cos(alpha) - w0 * np.sin(alpha)
    w = u0 * np.sin(alpha) + w0 * np.cos(alpha)
    rad = major + u
    pts = np.stack(np.broadcast_arrays(rad * np.cos(th), w, rad * np.sin(th)), -1)
    return _orient(*_rings(pts, closed=True))


def cylinder(radius=0.5, height=1.0, segments=32):
    """Capped cylinder along Y, centered at the origin."""
    return lathe([[0.0, -height / 2], [radius, -height / 2], [radius, height / 2], [0.0, height / 2]],
                 segments=segments)


def _spow(x, e):
    return np.sign(x) * np.abs(x) ** e


def superquadric(radii=(1.0, 1.0, 1.0), exponents=(1.0, 1.0), segments=(32, 16)):
    """Superellipsoid: exponents (latitude, longitude); 1 = ellipsoid, < 1 boxy, > 1 pinched.

    segments = (around, rings); rings >= 2 latitude bands between the two poles.
    """
    around, bands = segments
    _budget(2 * around * bands)
    e1, e2 = exponents
    eta = np.linspace(-np.pi / 2, np.pi / 2, bands + 1)[1:-1, None]
    om = np.linspace(0, 2 * np.pi, around, endpoint=False)[None, :]
    ce, se = _spow(np.cos(eta), e1), _spow(np.sin(eta), e1)
    pts = np.stack(np.broadcast_arrays(radii[0] * ce * _spow(np.cos(om), e2), radii[1] * se,
                                       radii[2] * ce * _spow(np.sin(om), e2)), -1)
    return _orient(*_rings(pts, start_pole=(0, -radii[1], 0), end_pole=(0, radii[1], 0)))


def _resample(profile, n):
    """Profile polyline with about n segments, keeping its corners, spread by length."""
    seg = np.linalg.norm(np.diff(profile, axis=0), axis=1)
    if n <= len(seg):
        return profile
    counts = np.maximum(1, np.round(n * seg / seg.sum()).astype(int))
    parts = [profile[i] + (profile[i + 1] - profile[i]) * (np.arange(k)[:, None] / k)
             for i, k in enumerate(counts)]
    return np.concatenate(parts + [profile[-1:]])


def lathe(profile, segments=32, profile_segments=0, twist=0.0, lobes=0, lobe_amplitude=0.0):
    """Surface of revolution of a (radius, height) profile around Y; open ends are capped.

    profile_segments: resample the profile into about this many segments (0: as given).
    lobes / lobe_amplitude / twist: radius times (1 + amplitude * cos(lobes * (angle + t * twist)))
    with t going 0 -> 1 along the profile, twist in degrees: fluted and twisted vases.
    """
    pts = _resample(np.asarray(profile, np.float64), profile_segments)
    _budget(2 * segments * len(pts))
    t = np.linspace(0.0, 1.0, len(pts))[:, None]
    om = np.linspace(0, 2 * np.pi, segments, endpoint=False)[None, :]
    r = pts[:, :1] * (1.0 + lobe_amplitude * np.cos(lobes * (om + t * np.radians(twist))))
    ring = np.stack(np.broadcast_arrays(r * np.cos(om), pts[:, 1:2], r * np.sin(om)), -1)
    start = (0.0, pts[0, 1], 0.0)
    end = (0.0, pts[-1, 1], 0.0)
    lo, hi = (1 if pts[0, 0] == 0 else 0), (len(pts) - 1 if pts[-1, 0] == 0 else len(pts))
    return _orient(*_rings(ring[lo:hi], start_pole=start, end_pole=end))


def knot(p=2, q=3, major=1.0, minor=0.4, tube=0.12, segments=(256, 16)):
    """Tube around a (p, q) torus knot: winds p times around Y and q times through the hole."""
    along, around = segments
    _budget(2 * along * around)
    s = np.linspace(0, 2 * np.pi, along, endpoint=False)
    r = major + minor * np.cos(q * s)
    c = np.stack([r * np.cos(p * s), minor * np.sin(q * s), r * np.sin(p * s)], -1)
    dr = -minor * q * np.sin(q * s)
    tan = np.stack([dr * np.cos(p * s) - r * p * np.sin(p * s), minor * q * np.cos(q * s),
                    dr * np.sin(p * s) + r * p * np.cos(p * s)], -1)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    radial = np.stack([np.cos(p * s), np.zeros_like(s), np.sin(p * s)], -1)
    bi = np.cross(tan, radial)  # never zero: the tangent always has a component r*p along phi
    bi /= np.linalg.norm(bi, axis=1, keepdims=True)
    nor = np.cross(bi, tan)
    ps = np.linspace(0, 2 * np.pi, around, endpoint=False)[None, :, None]
    pts = c[:, None] + tube * (np.cos(ps) * nor[:, None] + np.sin(ps) * bi[:, None])
    return _orient(*_rings(pts, closed=True))


def _knot_pq(v, w, s):
    return check_int(v, w, s, 0, 64)


# name -> (function, {param: (checker, default or REQUIRED)})
REQUIRED = object()
MESH_GENERATORS = {
    "box": (box, {"extents": (_vec(3, 0.0, 1e6, True), (1.0, 1.0, 1.0)),
                  "segments": (_int(1, 2000), 1)}),
    "room": (room, {"extents": (_vec(3, 0.0, 1e6, True), (8.0, 3.0, 6.0)),
                    "segments": (_int(1, 2000), 1)}),
    "plane": (plane, {"extents": (_vec(2, 0.0, 1e6, True), (1.0, 1.0)),
                      "segments": (_int(1, 2000), 1)}),
    "sphere": (sphere, {"radius": (_LEN, 1.0), "subdivisions": (_int(0, 7), 3)}),
    "torus": (torus, {"major": (_LEN, 1.0), "minor": (_LEN, 0.25),
                      "major_segments": (_int(3, 10_000), 48),
                      "minor_segments": (_int(3, 10_000), 24)}),
    "twisted_torus": (twisted_torus, {"major": (_LEN, 1.0),
                                      "minor": (_vec(2, 0.0, 1e6, True), (0.3, 0.12)),
                                      "twists": (_int(0, 64), 3),
                                      "major_segments": (_int(3, 10_000), 96),
                                      "minor_segments": (_int(3, 10_000), 24)}),
    "cylinder": (cylinder, {"radius": (_LEN, 0.5), "height": (_LEN, 1.0),
                            "segments": (_int(3, 100_000), 32)}),
    "superquadric": (superquadric, {"radii": (_vec(3, 0.0, 1e6, True), (1.0, 1.0, 1.0)),
                                    "exponents": (_vec(2, 0.05, 5.0), (1.0, 1.0)),
                                    "segments": (_segs(2, 3, 10_000), (32, 16))}),
    "lathe": (lathe, {"profile": (_profile, REQUIRED), "segments": (_int(3, 100_000), 32),
                      "profile_segments": (_int(0, 100_000), 0),
                      "twist": (_num(-1e5, 1e5), 0.0), "lobes": (_int(0, 1000), 0),
                      "lobe_amplitude": (_num(0.0, 0.9), 0.0)}),
    "knot": (knot, {"p": (_knot_pq, 2), "q": (_knot_pq, 3), "major": (_LEN, 1.0),
                    "minor": (_LEN, 0.4), "tube": (_LEN, 0.12),
                    "segments": (_segs(2, 3, 100_000), (256, 16))}),
}
MESH_GENERATORS["quad"] = MESH_GENERATORS["plane"]


def _validate(spec, params, source, where):
    check_table(params, where, source, spec)
    out = {}
    for key, (checker, default) in spec.items():
        if key in params:
            out[key] = checker(params[key], f"{where}.{key}", source)
        elif default is REQUIRED:
            raise InputError(source, f"{where}.{key} is required")
        else:
            out[key] = default
    return out


def generate_mesh(name, params=None, source="generator", where="params"):
    """Vertices (V,3) float64 and faces (F,3) int32 of the named generator, params validated."""
    if not isinstance(name, str) or name not in MESH_GENERATORS:
        raise InputError(source, f"unknown mesh generator {fmt(name)} "
                                 f"(known: {', '.join(sorted(MESH_GENERATORS))})")
    fn, spec = MESH_GENERATORS[name]
    p = _validate(spec, {} if params is None else params, source, where)
    if name == "knot":
        if math.gcd(p["p"], p["q"]) != 1:
            raise InputError(source, f"{where}.p and {where}.q must be coprime, got {p['p']}, {p['q']}")
        if p["minor"] >= p["major"]:
            raise InputError(source, f"{where}.minor must be smaller than {where}.major")
    if name == "torus" and p["minor"] >= p["major"]:
        raise InputError(source, f"{where}.minor must be smaller than {where}.major")
    if name == "twisted_torus" and max(p["minor"]) >= p["major"]:
        raise InputError(source, f"{where}.minor must be smaller than {where}.major")
    try:
        v, f = fn(**p)
    except ValueError:
        raise InputError(source, f"{where} would make more than {MAX_GENERATED_TRIANGLES} triangles") from None
    return np.ascontiguousarray(v, np.float64), np.ascontiguousarray(f, np.int32)


# --------------------------------------------------------------------------------------------
# The breakfast room (after the paper's test scene [McG17]: 1.5M non-reflective triangles)
# --------------------------------------------------------------------------------------------

NONREFLECTIVE_TRIANGLES = 1_500_000  # at size = 1.0
REFLECTOR_TRIANGLES = 45_000  # each, at size = 1.0
MAX_REFLECTORS = 64
TABLE_TOP = 0.75

PALETTE = {
    "wall": [0.86, 0.80, 0.68], "floor": [0.45, 0.30, 0.18], "rug": [0.55, 0.16, 0.14],
    "wood": [0.52, 0.34, 0.20], "dark_wood": [0.32, 0.20, 0.12], "table": [0.62, 0.44, 0.27],
    "china": [0.93, 0.93, 0.90], "blue_china": [0.30, 0.45, 0.75], "teal": [0.20, 0.55, 0.55],
    "apple": [0.75, 0.10, 0.08], "green_apple": [0.45, 0.70, 0.20], "orange": [0.95, 0.50, 0.08],
    "lemon": [0.95, 0.85, 0.20], "bread": [0.78, 0.55, 0.28], "brass": [0.80, 0.65, 0.30],
    "lamp": [0.95, 0.90, 0.75], "jar": [0.40, 0.60, 0.45], "frame": [0.25, 0.18, 0.12],
    "picture": [0.35, 0.55, 0.70],
}
MIRROR_TINTS = [[0.95, 0.95, 0.95], [0.95, 0.85, 0.60], [0.85, 0.90, 0.98], [0.95, 0.75, 0.70],
                [0.80, 0.95, 0.85]]


def _grid_counts(tris, aspect, min_a=6, min_b=3):
    """(a, b) with 2*a*b ~ tris and a/b ~ aspect."""
    b = max(min_b, int(round(math.sqrt(max(tris, 1) / (2.0 * aspect)))))
    a = max(min_a, int(round(tris / (2.0 * b))))
    return a, b


class _Room:
    """Collects object tables (translate = where the generator's own origin goes: a lathe's
    profile height 0, the center of centered shapes); triangle triangle budgets are weights scaled to the total at the end."""

    def __init__(self, rng):
        self.rng = rng
        self.items = []  # (weight or None, object table, fn(tris) -> params or None)

    def add(self, name, generator, params, translate, color, rotate=(0, 0, 0), smooth=True,
            weight=None, sized=None):
        obj = {"name": name, "generator": generator, "params": params,
               "translate": [float(x) for x in translate],
               "rotate": [float(x) for x in rotate], "color": list(color),
               "smooth": smooth, "reflective": False}
        self.items.append((weight, obj, sized))

    def lathe(self, name, profile, translate, color, weight, aspect=2.0, **extra):
        n = len(profile) - 1

        def sized(tris):
            around, along = _grid_counts(tris, aspect)
            return {"profile": profile, "segments": around,
                    "profile_segments": max(n, along), **extra}

        self.add(name, "lathe", None, translate, color, weight=weight, sized=sized)

    def blob(self, name, radii, exponents, translate, color, weight, rotate=(0, 0, 0)):
        def sized(tris):
            return {"radii": list(radii), "exponents": list(exponents),
                    "segments": list(_grid_counts(tris, 2.0))}

        self.add(name, "superquadric", None, translate, color, rotate=rotate, weight=weight,
                 sized=sized)

    def finish(self, total):
        wsum = sum(w for w, _, _ in self.items if w)
        out = []
        for w, obj, sized in self.items:
            if sized is not None:
                obj["params"] = sized(total * w / wsum)
            out.append(obj)
        return out


def _table_and_chairs(room):
    c = PALETTE
    room.add("table_top", "box", {"extents": [2.4, 0.06, 1.2]}, [0, TABLE_TOP - 0.03, 0],
             c["table"], smooth=False)
    room.add("table_apron", "box", {"extents": [2.1, 0.1, 0.95]}, [0, TABLE_TOP - 0.11, 0],
             c["wood"], smooth=False)
    leg = [[0.0, 0.0], [0.035, 0.0], [0.03, 0.08], [0.05, 0.12], [0.04, 0.2], [0.028, 0.45],
           [0.04, 0.55], [0.045, 0.6], [0.045, 0.69], [0.0, 0.69]]
    for i, (x, z) in enumerate([(-1.05, -0.45), (1.05, -0.45), (-1.05, 0.45), (1.05, 0.45)]):
        room.lathe(f"table_leg{i}", leg, [x, 0.0, z], c["wood"], weight=24, aspect=1.0)
    seats = [(-0.6, 0.85, 180), (0.6, 0.85, 180), (-0.6, -0.85, 0), (0.6, -0.85, 0),
             (-1.55, 0.0, 90), (1.55, 0.0, 270)]
    chair_leg = [[0.0, 0.0], [0.022, 0.0], [0.02, 0.05], [0.03, 0.09], [0.018, 0.3],
                 [0.026, 0.38], [0.026, 0.43], [0.0, 0.43]]
    post = [[0.0, 0.0], [0.022, 0.0], [0.02, 0.35], [0.028, 0.42], [0.022, 0.5], [0.0, 0.5]]
    spindle = [[0.0, 0.0], [0.012, 0.0], [0.018, 0.12], [0.012, 0.28], [0.0, 0.28]]
    for k, (x, z, yaw) in enumerate(seats):
        rot = np.radians(yaw)
        cs, sn = math.cos(rot), math.sin(rot)

        def at(lx, y, lz):  # chair-local (x, z) -> world; the chair's back is at local -z
            return [x + cs * lx + sn * lz, y, z - sn * lx + cs * lz]

        room.add(f"chair{k}_seat", "box", {"extents": [0.46, 0.04, 0.46]}, at(0, 0.45, 0),
                 c["dark_wood"], rotate=(0, yaw, 0), smooth=False)
        for j, (lx, lz) in enumerate([(-0.19, -0.19), (0.19, -0.19), (-0.19, 0.19), (0.19, 0.19)]):
            room.lathe(f"chair{k}_leg{j}", chair_leg, at(lx, 0.0, lz), c["dark_wood"],
                       weight=7, aspect=1.0)
        for j, lx in enumerate((-0.19, 0.19)):
            room.lathe(f"chair{k}_post{j}", post, at(lx, 0.47, -0.2), c["dark_wood"], weight=5,
                       aspect=1.0)
        room.add(f"chair{k}_rail", "box", {"extents": [0.42, 0.07, 0.03]}, at(0, 0.93, -0.2),
                 c["dark_wood"], rotate=(0, yaw, 0), smooth=False)
        for j, lx in enumerate((-0.09, 0.0, 0.09)):
            room.lathe(f"chair{k}_spindle{j}", spindle, at(lx, 0.47, -0.2), c["wood"], weight=2,
                       aspect=1.0)
    return seats


def _handle(tris):
    a, b = _grid_counts(tris, 3.0)
    return {"major": 0.022, "minor": 0.006, "major_segments": a, "minor_segments": b}


def _dishes(room, seats):
    c, rng = PALETTE, room.rng
    top = TABLE_TOP
    plate = [[0.0, 0.0], [0.06, 0.0], [0.065, 0.006], [0.11, 0.01], [0.13, 0.022],
             [0.125, 0.024], [0.105, 0.014], [0.06, 0.01], [0.0, 0.01]]
    bowl = [[0.0, 0.0], [0.035, 0.0], [0.04, 0.01], [0.07, 0.03], [0.085, 0.07], [0.08, 0.072],
            [0.065, 0.035], [0.035, 0.016], [0.0, 0.014]]
    cup = [[0.0, 0.0], [0.03, 0.0], [0.035, 0.01], [0.042, 0.05], [0.045, 0.085], [0.04, 0.085],
           [0.037, 0.05], [0.03, 0.012], [0.0, 0.01]]
    for k, (x, z, _) in enumerate(seats):
        px, pz = x * 0.6, z * 0.5  # pull the setting in from the chair toward the table
        if abs(x) > 1.0:
            px, pz = math.copysign(0.92, x), 0.0
        room.lathe(f"plate{k}", plate, [px, top, pz], c["china"], weight=22, aspect=6.0)
        room.lathe(f"bowl{k}", bowl, [px, top + 0.01, pz],
                   c["blue_china"] if k % 2 else c["teal"], weight=18, aspect=4.0)
        side = 1.0 if k % 2 else -1.0
        cx, cz = (px + 0.2 * side, pz) if abs(x) < 1.0 else (px, pz + 0.22 * side)
        room.lathe(f"cup{k}", cup, [cx, top, cz], c["china"], weight=14, aspect=3.0)
        hx = cx + (0.052 if abs(x) < 1.0 else 0.0)
        hz = cz + (0.0 if abs(x) < 1.0 else 0.052)
        room.add(f"cup{k}_handle", "torus", None, [hx, top + 0.05, hz], c["china"],
                 rotate=(90, 0 if abs(x) < 1.0 else 90, 0), weight=4, sized=_handle)
    # Center piece: a fruit bowl with fruit, a pitcher, a bread board with a loaf.
    fruit_bowl = [[0.0, 0.0], [0.06, 0.0], [0.065, 0.015], [0.14, 0.05], [0.19, 0.1],
                  [0.18, 0.104], [0.13, 0.058], [0.06, 0.026], [0.0, 0.024]]
    room.lathe("fruit_bowl", fruit_bowl, [0, top, 0], c["brass"], weight=40, aspect=5.0)
    kinds = [("apple", [0.042, 0.038, 0.042], [0.9, 1.0]), ("green_apple", [0.04, 0.037, 0.04], [0.9, 1.0]),
             ("orange", [0.045, 0.043, 0.045], [1.0, 1.0]), ("lemon", [0.03, 0.03, 0.042], [1.0, 1.0])]
    for k in range(9):
        kind, radii, ex = kinds[int(rng.integers(len(kinds)))]
        ang = rng.uniform(0, 2 * np.pi)
        ring = 0.0 if k == 0 else (0.08 if k < 6 else 0.13)
        ang = k * 2 * np.pi / 5 + rng.uniform(-0.2, 0.2) if 0 < k < 6 else ang
        y = top + (0.085 if k == 0 else (0.065 if k < 6 else 0.095))
        room.blob(f"fruit{k}", radii, ex, [ring * math.cos(ang), y, ring * math.sin(ang)],
                  c[kind], weight=15, rotate=(rng.uniform(-20, 20), rng.uniform(0, 360), 0))
    for k in range(3):  # loose fruit on the table
        kind, radii, ex = kinds[int(rng.integers(len(kinds)))]
        x = rng.uniform(0.3, 0.45) * (1 if k % 2 else -1)
        z = rng.uniform(-0.2, 0.2)
        room.blob(f"loose_fruit{k}", radii, ex, [x, top + radii[1], z], c[kind], weight=15,
                  rotate=(0, rng.uniform(0, 360), 0))
    pitcher = [[0.0, 0.0], [0.05, 0.0], [0.055, 0.01], [0.07, 0.06], [0.065, 0.12], [0.05, 0.17],
               [0.055, 0.2], [0.06, 0.215], [0.055, 0.215], [0.045, 0.19], [0.055, 0.12],
               [0.058, 0.06], [0.045, 0.012], [0.0, 0.01]]
    room.lathe("pitcher", pitcher, [-0.2, top, 0.28], c["blue_china"], weight=40,
               aspect=1.5)
    room.add("bread_board", "box", {"extents": [0.36, 0.02, 0.2]}, [0.15, top + 0.01, -0.3],
             c["wood"], rotate=(0, 15, 0), smooth=False)
    room.blob("bread", [0.12, 0.045, 0.06], [0.6, 0.8], [0.15, top + 0.065, -0.3], c["bread"],
              weight=25, rotate=(0, 15, 0))


def _room_shell(room, size):
    # big flat surfaces are split so no triangle needs a huge share of the point budget
    seg = max(1, round(24 * size ** 0.5))
    c = PALETTE
    room.add("room", "room", {"extents": [8.0, 3.0, 6.0], "segments": seg}, [0, 1.5, 0], c["wall"], smooth=False)
    room.add("floor", "box", {"extents": [7.98, 0.02, 5.98], "segments": seg}, [0, 0.01, 0], c["floor"],
             smooth=False)
    room.add("rug", "box", {"extents": [3.6, 0.01, 2.8], "segments": max(1, seg // 2)}, [0, 0.025, 0], c["rug"], smooth=False)
    # Sideboard against the +x wall with jars and a vase.
    room.add("sideboard", "box", {"extents": [0.45, 0.9, 1.8]}, [3.75, 0.47, 0], c["dark_wood"],
             smooth=False)
    jar = [[0.0, 0.0], [0.07, 0.0], [0.08, 0.02], [0.08, 0.2], [0.05, 0.24], [0.05, 0.27],
           [0.0, 0.27]]
    for k, z in enumerate((-0.6, -0.3, 0.3)):
        room.lathe(f"jar{k}", jar, [3.72, 0.92, z], c["jar"], weight=30, aspect=1.5)
    vase = [[0.0, 0.0], [0.06, 0.0], [0.11, 0.1], [0.09, 0.25], [0.05, 0.33], [0.07, 0.4],
            [0.0, 0.4]]
    room.lathe("vase", vase, [3.72, 0.92, 0.65], c["teal"], weight=40, aspect=1.0,
               lobes=8, lobe_amplitude=0.08, twist=60.0)
    # Ceiling lamp over the table: a cord and a shade (a thin lathe).
    room.add("lamp_cord", "cylinder", {"radius": 0.008, "height": 0.5, "segments": 12},
             [0, 2.75, 0], c["frame"])
    shade = [[0.0, 0.12], [0.03, 0.12], [0.1, 0.05], [0.22, 0.0], [0.215, -0.005],
             [0.095, 0.045], [0.025, 0.112], [0.0, 0.112]]
    room.lathe("lamp_shade", shade, [0, 2.44, 0], c["lamp"], weight=30, aspect=4.0)
    # A framed picture on the -z wall.
    room.add("picture_frame", "box", {"extents": [1.2, 0.8, 0.04]}, [0, 1.7, -2.98], c["frame"],
             smooth=False)
    room.add("picture", "box", {"extents": [1.05, 0.65, 0.01]}, [0, 1.7, -2.955], c["picture"],
             smooth=False)


def _reflector_shapes(rng, n, tris):
    """n reflector object tables (without position), a mix of shapes, and their bound radii."""
    shapes = []
    for i in range(n):
        kind = ("torus", "knot", "superquadric", "twisted_lathe", "twisted_torus")[i % 5]
        r = float(rng.uniform(0.09, 0.125))  # bounding radius
        rot = [float(rng.uniform(-60, 60)), float(rng.uniform(0, 360)), float(rng.uniform(-60, 60))]
        if kind == "torus":
            minor = r * rng.uniform(0.25, 0.4)
            a, b = _grid_counts(tris, 3.0)
            params = {"major": r - minor, "minor": minor, "major_segments": a, "minor_segments": b}
            gen = "torus"
        elif kind == "twisted_torus":
            mw = r * 0.35
            a, b = _grid_counts(tris, 4.0)
            params = {"major": r - mw, "minor": [mw, mw * 0.45], "twists": int(rng.integers(1, 4)),
                      "major_segments": a, "minor_segments": b}
            gen = "twisted_torus"
        elif kind == "knot":
            p, q = [(2, 3), (3, 2), (2, 5), (3, 4)][int(rng.integers(4))]
            tube = r * 0.16
            minor = r * 0.3
            a, b = _grid_counts(tris, 12.0)
            params = {"p": p, "q": q, "major": r - minor - tube, "minor": minor, "tube": tube,
                      "segments": [a, b]}
            gen = "knot"
        elif kind == "superquadric":
            ex = [float(rng.uniform(0.3, 0.7)), float(rng.uniform(0.3, 2.0))]
            radii = [r * 0.55, r * 0.5, r * 0.35]
            params = {"radii": radii, "exponents": ex, "segments": list(_grid_counts(tris, 2.0))}
            gen = "superquadric"
        else:
            h = r * 1.2
            prof = [[0.0, -h / 2], [0.45 * r, -h / 2], [0.6 * r, -h / 4], [0.35 * r, 0.0],
                    [0.55 * r, h / 4], [0.3 * r, h / 2], [0.0, h / 2]]
            a, b = _grid_counts(tris, 2.0)
            params = {"profile": prof, "segments": a, "profile_segments": b,
                      "lobes": int(rng.integers(3, 7)), "lobe_amplitude": 0.2,
                      "twist": float(rng.uniform(90, 270))}
            gen = "lathe"
        shapes.append(({"name": f"reflector{i}", "generator": gen, "params": params,
                        "rotate": rot, "color": MIRROR_TINTS[i % len(MIRROR_TINTS)],
                        "reflective": True, "smooth": True}, r))
    return shapes


def _place(rng, radii, gap=0.02):
    """Centers for spheres of the given radii above the table, none overlapping (rejection)."""
    lo = np.array([-1.1, TABLE_TOP + 0.35, -0.5])
    hi = np.array([1.1, 2.15, 0.5])
    centers = np.zeros((0, 3))
    placed = []
    for r in radii:
        grow = 0.0
        while True:
            cand = rng.uniform(lo + r - [grow, 0, grow], hi - r + [grow, grow, grow], size=(256, 3))
            if len(placed):
                d = np.linalg.norm(cand[:, None] - centers[None], axis=2)
                ok = np.all(d >= np.asarray(placed)[None] + r + gap, axis=1)
            else:
                ok = np.ones(len(cand), bool)
            if ok.any():
                c = cand[np.argmax(ok)]
                break
            grow += 0.05  # crowded: widen the region a little (deterministic)
        centers = np.vstack([centers, c])
        placed.append(r)
    return centers


def _fixed_triangles(obj):
    """Triangles of an unweighted (fixed-size) box or room entry."""
    return 12 * int(obj.get("params", {}).get("segments", 1)) ** 2


def breakfast_room(reflectors=20, size=1.0, seed=1):
    """Object tables of the breakfast room: ~1.5M*size diffuse triangles, `reflectors` mirrors.

    Reflectors i < k are the same for every k >= i with one seed (a prefix), so scenes with
    more reflectors only add objects.
    """
    rng = np.random.default_rng(seed)
    room = _Room(rng)
    _room_shell(room, size)
    seats = _table_and_chairs(room)
    _dishes(room, seats)
    fixed = sum(_fixed_triangles(obj) for w, obj, _ in room.items if w is None)
    # 1.02: grid rounding and pole fans come out about 2% under the budget.
    objects = room.finish(max(1.02 * NONREFLECTIVE_TRIANGLES * size - fixed, 1000 * size))
    # Reflectors: a separate stream so diffuse objects do not depend on the reflector count.
    rrng = np.random.default_rng([seed, 7])
    shapes = _reflector_shapes(rrng, MAX_REFLECTORS, REFLECTOR_TRIANGLES * size)
    centers = _place(rrng, [r for _, r in shapes])
    for (obj, _), c in list(zip(shapes, centers))[:reflectors]:
        obj["translate"] = [float(x) for x in c]
        objects.append(obj)
    return objects


def _size(v, w, s):
    return check_float(v, w, s, 0.0, 4.0, lo_open=True)


GROUP_GENERATORS = {
    "breakfast_room": (breakfast_room, {"reflectors": (_int(0, MAX_REFLECTORS), 20),
                                        "size": (_size, 1.0), "seed": (_int(0, 2**63 - 1), 1)}),
}


def generate_group(name, params, source, where="generator"):
    """Object tables (dicts in [[object]] form) of the named group generator, params validated."""
    if not isinstance(name, str) or name not in GROUP_GENERATORS:
        raise InputError(source, f"unknown scene generator {where}.name = {fmt(name)} "
                                 f"(known: {', '.join(sorted(GROUP_GENERATORS))})")
    fn, spec = GROUP_GENERATORS[name]
    return fn(**_validate(spec, params, source, where))
