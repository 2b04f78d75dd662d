"""float64 numpy reference of the point kernels' sampling (kernels/points_*.h): a literal port, function by function.

Names follow the kernels with a leading underscore (gsplat's convention): `_closest_on_triangle`,
`_lattice_frame`, `_pair_for_points`, `_triangle_spacing`, `_over_cap`, `_row_cells`, `_lattice_rows`,
`_count_points`, `_clamp_to_triangle`, `_emit_points`. Everything is scalar Python on float64
numbers (the float32 inputs are widened first), written to be read next to the kernel, not fast.

Besides the kernel's outputs, `_count_points` reports how close the computation came to one of
its discrete decisions (`margin`): the smallest distance, in units of its own tolerance, of any
floor/ceil argument to an integer, of the two longest edges to a tie, of a reflector center to
the triangle's plane, of the area to the degeneracy threshold, and (the reach test) of a vertex to
a cube-face seam and of a texel center's ray to the triangle's edge planes. A float32 kernel may decide
such a borderline case the other way; the tests compare counts exactly where margin >= 1 and
count the rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

VIR_TEXEL_FACTOR = math.sqrt(2.0) / 3.0   # s <= d * sqrt(2)/3 / res at a face corner
VIR_SAFETY = 0.9                          # points_spacing.h VIR_SAFETY
F32_EPS = 2.0 ** -23

# Tolerances of the borderline detector (see module docstring).
RATIO_ABS_TOL = 1e-4      # a floor/ceil argument x is borderline within 1e-4 of an integer ...
RATIO_REL_TOL = 2e-5      # ... plus 2e-5 |x| (the spacing's own float32 error, times x) ...
RATIO_REL_TOL_AT_S = 1e-6 # ... or 1e-6 |x| when counting at the kernel's own spacing ...
COORD_ULPS = 16.0         # ... plus 16 float32 ulps of the triangle's coordinates, in cells
EDGE_TIE_REL = 1e-5       # longest-edge choice: two edges within 1e-5 relative
PLANE_REL = 1e-5          # facing test: |n . (c - A)| within 1e-5 |c - A|
SEAM_REL = 1e-5           # reach test: a vertex's two largest |coordinates| within 1e-5 relative
REACH_EDGE_REL = 1e-5     # reach test: dot(d, e) within 1e-5 (|e|_1 + |p_i| |p_i+1|) of its threshold
REACH_MAX_CENTERS = 4     # points_direct.h: the largest box of centers the reach test walks
DIRECT_CENTERS = 64       # direct_centers of the points path (GPUs' default): boxes of at most this many centers the count writes


def reach_big_texels(direct_centers):
    """points_direct.h's REACH_BIG_TEXELS: bounding-sphere diameter (texels) above which no pair test runs."""
    return 4.0 + 0.25 * direct_centers


BIG_REL = 1e-4            # that size test: within 1e-4 relative of the threshold


def _v(x):
    return np.asarray(x, np.float64)[:3].copy()


def _length(x):
    return float(math.sqrt(float(np.dot(x, x))))


@dataclass
class Margin:
    """Smallest normalized distance to a discrete decision seen so far (>= 1: safe)."""

    value: float = math.inf
    why: str = ""
    rel_tol: float = RATIO_REL_TOL

    def note(self, m: float, why: str):
        if m < self.value:
            self.value, self.why = m, why


def _ratio(x: float, scale: float, margin: Margin, what: str) -> float:
    """Record how close x (about to be floored/ceiled) is to an integer; returns x."""
    # x > 0 near 0 is safe: every argument here is >= 0, ceil of (0, 1) is 1 and floor is 0
    if margin is not None and x != 0.0 and math.isfinite(x) and not (0.0 < x < 0.5):
        tol = RATIO_ABS_TOL + margin.rel_tol * abs(x) + scale
        margin.note(abs(x - round(x)) / tol, what)
    return x


def _closest_on_triangle(p, a, b, c):
    """Closest point of triangle abc to p (the kernel's Voronoi-region walk)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.dot(ab, ap), np.dot(ac, ap)
    if d1 <= 0.0 and d2 <= 0.0:
        return a
    bp = p - b
    d3, d4 = np.dot(ab, bp), np.dot(ac, bp)
    if d3 >= 0.0 and d4 <= d3:
        return b
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        return a + ab * (d1 / (d1 - d3))
    cp = p - c
    d5, d6 = np.dot(ab, cp), np.dot(ac, cp)
    if d6 >= 0.0 and d5 <= d6:
        return c
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        return a + ac * (d2 / (d2 - d6))
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
    den = 1.0 / (va + vb + vc)
    return a + ab * (vb * den) + ac * (vc * den)


@dataclass
class Lattice:
    A: np.ndarray
    u: np.ndarray
    v: np.ndarray
    n: np.ndarray
    L: float
    h: float
    cu: float
    order: tuple  # vertex indices in A, B, C order


def _lattice_frame(pos, tri, margin: Margin | None = None):
    """The lattice frame of triangle `tri` (3 vertex indices), or None if degenerate."""
    ia, ib, ic = int(tri[0]), int(tri[1]), int(tri[2])
    a, b, c = _v(pos[ia]), _v(pos[ib]), _v(pos[ic])
    l0, l1, l2 = _length(b - a), _length(c - b), _length(a - c)
    if margin is not None:
        top = sorted([l0, l1, l2])
        if top[2] > 0 and top[2] != top[1]:  # an exact tie is decided the same way in float32
            margin.note((top[2] - top[1]) / (EDGE_TIE_REL * top[2]), "edge tie")
    # rotate (keeping the winding) so the longest edge comes first; ties as in the kernel
    if l1 > l0 and l1 >= l2:
        A, B, C, order, L = b, c, a, (ib, ic, ia), l1
    elif l2 > l0 and l2 > l1:
        A, B, C, order, L = c, a, b, (ic, ia, ib), l2
    else:
        A, B, C, order, L = a, b, c, (ia, ib, ic), l0
    cr = np.cross(B - A, C - A)
    area2 = _length(cr)
    if margin is not None and L > 0 and area2 > 0:
        ratio = area2 / (1e-12 * L * L)
        margin.note(abs(math.log(ratio)) / 0.5, "degeneracy threshold")  # within a factor e^0.5
    if not (L > 0.0) or not (area2 > 1e-12 * L * L) or not math.isfinite(area2):
        return None
    n = cr / area2
    u = (B - A) / L
    v = np.cross(n, u)
    h = float(np.dot(C - A, v))
    cu = min(max(float(np.dot(C - A, u)), 0.0), L)
    if not h > 0.0:
        return None
    return Lattice(A, u, v, n, L, h, cu, order)


def _cube_face(d, margin: Margin | None = None):
    """(face, sc, tc, ma) of direction d, as epr.h's cube_face (ties to the lower axis)."""
    ax, ay, az = abs(d[0]), abs(d[1]), abs(d[2])
    if margin is not None:
        top = sorted([ax, ay, az])
        if top[2] > 0:
            margin.note((top[2] - top[1]) / (SEAM_REL * top[2]), "reach: vertex at a face seam")
    if ax >= ay and ax >= az:
        return (0, -d[2], -d[1], ax) if d[0] >= 0 else (1, d[2], -d[1], ax)
    if ay >= az:
        return (2, d[0], d[2], ay) if d[1] >= 0 else (3, d[0], -d[2], ay)
    return (4, d[0], -d[1], az) if d[2] >= 0 else (5, -d[0], -d[1], az)


def _face_direction(f, sc, tc):
    return np.array([(1.0, -tc, -sc), (-1.0, -tc, sc), (sc, 1.0, tc), (sc, -1.0, -tc), (sc, -tc, 1.0),
                     (-sc, -tc, -1.0)][f])


@dataclass
class DirectTexel:
    """A texel count_points writes itself: atlas index, distance, linear color (before RGBA8);
    not `sure` when its center ray passes within tolerance of an edge plane or the triangle's plane
    passes within tolerance of the center (float32 may decide it either way: then it may be written
    or not, and is listed either way)."""

    index: int
    dist: float
    color: np.ndarray
    sure: bool = True


def _face_coords(g, d):
    """(sc, tc, ma) of d in face g's frame, as epr.h's face_coords."""
    x, y, z = float(d[0]), float(d[1]), float(d[2])
    return [(-z, -y, x), (z, -y, -x), (x, z, y), (x, -z, -y), (x, -y, z), (-x, -y, -z)][g]


def _face_rect(fc, res, eps, margin: Margin | None):
    """points_common.h's face_rect: the texel-center index box (i0, i1, j0, j1) of face coordinates the
    polygon fc can cover once its corners behind ma = eps are clipped away, or None."""
    xs, ys = [], []
    for i in range(len(fc)):
        a, b = fc[i], fc[(i + 1) % len(fc)]
        if a[2] > eps:
            xs.append(a[0] / a[2])
            ys.append(a[1] / a[2])
        if (a[2] > eps) != (b[2] > eps):  # the edge crosses the clip plane: from its inside end
            p, q = (a, b) if a[2] > eps else (b, a)
            t = (p[2] - eps) / (p[2] - q[2])
            xs.append((p[0] + (q[0] - p[0]) * t) / eps)
            ys.append((p[1] + (q[1] - p[1]) * t) / eps)
    if not xs:
        return None
    h = 0.5 * res
    x0, x1 = max((min(xs) + 1.0) * h, -1.0), min((max(xs) + 1.0) * h, res + 1.0)
    y0, y1 = max((min(ys) + 1.0) * h, -1.0), min((max(ys) + 1.0) * h, res + 1.0)
    i0 = max(math.ceil(_ratio(x0 - 0.5, 0.0, margin, "faces: box x low")), 0)
    i1 = min(math.floor(_ratio(x1 - 0.5, 0.0, margin, "faces: box x high")), res - 1)
    j0 = max(math.ceil(_ratio(y0 - 0.5, 0.0, margin, "faces: box y low")), 0)
    j1 = min(math.floor(_ratio(y1 - 0.5, 0.0, margin, "faces: box y high")), res - 1)
    if i0 > i1 or j0 > j1:
        return None
    return i0, i1, j0, j1


def _direct_texels(a, b, c, res, centers, n, nq, colors, offset, direct):
    """Append to `direct` the texels of `centers` [(face, x, y)] whose rays pass inside the three
    edge planes of a triangle (vertices relative to the center) facing it (nq < 0): count_points'
    direct_box. Nothing where the triangle's plane surely does not face the center."""
    plane_sure = abs(nq) >= PLANE_REL * _length(a) * _length(n)
    if not nq < 0.0 and plane_sure:
        return
    verts = (a, b, c)
    planes = [np.cross(verts[i], verts[(i + 1) % 3]) for i in range(3)]
    tols = [REACH_EDGE_REL * (float(np.abs(e).sum()) + _length(verts[i]) * _length(verts[(i + 1) % 3]))
            for i, e in enumerate(planes)]
    inv = 2.0 / res
    for f, x, y in centers:
        if direct is None:
            break
        d = _face_direction(f, (x + 0.5) * inv - 1.0, (y + 0.5) * inv - 1.0)
        dots = [float(np.dot(d, e)) for e in planes]
        sure = plane_sure and all(abs(dt) >= tol for dt, tol in zip(dots, tols))
        if all(dt <= 0.0 for dt in dots) or not sure:
            w0, w1, w2 = dots  # each the hit's barycentric of the vertex opposite its edge, times det
            wsum = w0 + w1 + w2
            col = (w1 * colors[0] + w2 * colors[1] + w0 * colors[2]) / wsum if wsum != 0 else np.zeros(3)
            nd = float(np.dot(n, d))
            direct.append(DirectTexel(offset + f * res * res + y * res + x,
                                      nq / nd * _length(d) if nd != 0 else math.inf, col, sure))


def _pair_across_faces(a, b, c, res, n, nq, colors, offset, margin, direct_centers, direct):
    """_pair_for_points for vertices on different major faces (or one at the center): per face, the
    box of centers of the triangle's part in front of the plane ma = dist / 2 (dist: its distance
    from the center), widened a texel; at most `direct_centers` of them in all are written by the
    count (direct), more are the points'. A triangle through the center is the points'."""
    dist = _length(_closest_on_triangle(np.zeros(3), a, b, c))
    if not dist > 0.0:
        return True
    centers = []
    for g in range(6):
        r = _face_rect([_face_coords(g, p) for p in (a, b, c)], res, 0.5 * dist, margin)
        if r is None:
            continue
        i0, i1, j0, j1 = max(r[0] - 1, 0), min(r[1] + 1, res - 1), max(r[2] - 1, 0), min(r[3] + 1, res - 1)
        centers += [(g, x, y) for y in range(j0, j1 + 1) for x in range(i0, i1 + 1)]
    if len(centers) > direct_centers:
        return True
    _direct_texels(a, b, c, res, centers, n, nq, colors, offset, direct)
    return False


def _pair_for_points(a, b, c, res, n=None, nq=0.0, colors=None, offset=0, margin: Margin | None = None,
                     reach_cull=True, direct_centers=DIRECT_CENTERS, direct=None):
    """Whether a (triangle, cube map) pair is left to the points (vertices relative to the map's
    center). False when all three vertices share a major face and the box of their projections
    holds no texel center; or at most `direct_centers` of them (the count writes those itself:
    appended to `direct` as DirectTexels, each center whose ray passes inside the three edge
    planes of a triangle facing the center, nq = n . (a - center) < 0); or, with the reach cull,
    at most REACH_MAX_CENTERS and no center's ray passes inside within the kernel's margin. Pairs
    across faces: _pair_across_faces."""
    faces = [_cube_face(p, margin) for p in (a, b, c)]
    if len({fc[0] for fc in faces}) != 1 or not all(fc[3] > 0.0 for fc in faces):
        return _pair_across_faces(a, b, c, res, n, nq, colors, offset, margin, direct_centers, direct)
    f = faces[0][0]
    xs = [fc[1] / fc[3] for fc in faces]
    ys = [fc[2] / fc[3] for fc in faces]
    h = 0.5 * res
    eps = 0.01 + 1e-5 * h

    def centers(lo, hi, what):
        x0 = _ratio((lo + 1.0) * h - 0.5 - eps, 0.0, margin, what + " low")
        x1 = _ratio((hi + 1.0) * h - 0.5 + eps, 0.0, margin, what + " high")
        return max(math.ceil(x0), 0), min(math.floor(x1), res - 1)

    i0, i1 = centers(min(xs), max(xs), "reach: box x")
    j0, j1 = centers(min(ys), max(ys), "reach: box y")
    if i0 > i1 or j0 > j1:
        return False
    box = [(f, x, y) for y in range(j0, j1 + 1) for x in range(i0, i1 + 1)]
    if len(box) <= direct_centers:
        _direct_texels(a, b, c, res, box, n, nq, colors, offset, direct)
        return False
    if not reach_cull or len(box) > REACH_MAX_CENTERS:
        return True
    verts = (a, b, c)
    planes = [np.cross(verts[i], verts[(i + 1) % 3]) for i in range(3)]
    tols = [REACH_EDGE_REL * (float(np.abs(e).sum()) + _length(verts[i]) * _length(verts[(i + 1) % 3]))
            for i, e in enumerate(planes)]
    thresh = [1e-5 * float(np.abs(e).sum()) for e in planes]
    inv = 2.0 / res
    hit = False
    for g, x, y in box:
        d = _face_direction(g, (x + 0.5) * inv - 1.0, (y + 0.5) * inv - 1.0)
        dots = [float(np.dot(d, e)) for e in planes]
        if margin is not None:
            for dt, m, tol in zip(dots, thresh, tols):
                margin.note(abs(dt - m) / tol, "reach: center ray at an edge plane")
        if all(dt <= m for dt, m in zip(dots, thresh)):
            hit = True
    return hit


def _triangle_spacing(f: Lattice, a, b, c, obj, refl, meta, eye, eye_angle, density_scale, epr,
                      margin: Margin | None = None, texel_clamp=True, reach_cull=True, reach=None,
                      direct_centers=DIRECT_CENTERS, colors=None, direct=None, big_texels=None):
    """Spacing over every cube map the triangle can reach; 0 if none. With EPR's pair tests, maps
    none of whose texel centers can see the triangle, or whose texels the count writes itself
    (appended to `direct`), do not count (and, if `reach` is a list, the slots the kernel's reach
    mask keeps are appended to it)."""
    s_vir, s_epr = math.inf, math.inf
    mid = (a + b + c) / 3.0
    r2 = max(float(np.dot(p - mid, p - mid)) for p in (a, b, c))
    for k in range(len(meta)):
        res, offset, robj = int(meta[k][0]), int(meta[k][1]), int(meta[k][2])
        if res == 0 or robj == int(obj):
            continue
        ck, rk = _v(refl[k]), float(refl[k][3])
        side = float(np.dot(f.n, ck - f.A))
        if margin is not None:
            margin.note(abs(side) / (PLANE_REL * max(_length(ck - f.A), 1e-30)), "facing test")
        if side <= 0.0:  # faces away from this cube's center (the mask keeps it: the splat decides)
            if reach is not None:
                reach.append(k)
            continue
        if epr and (reach_cull or direct_centers > 0):
            # the test is skipped (the map kept) for a bounding sphere wider than REACH_BIG_TEXELS
            big = reach_big_texels(direct_centers) if big_texels is None else big_texels
            lhs, rhs = r2 * (res / big) ** 2, float(np.dot(mid - ck, mid - ck))
            if margin is not None and rhs > 0:
                margin.note(abs(lhs / rhs - 1.0) / BIG_REL, "reach: size test")
            if lhs <= rhs and not _pair_for_points(a - ck, b - ck, c - ck, res, f.n, float(np.dot(f.n, a - ck)),
                                                   colors, offset, margin, reach_cull, direct_centers, direct):
                continue
        if reach is not None:
            reach.append(k)
        d = _length(_closest_on_triangle(ck, a, b, c) - ck)
        s_vir = min(s_vir, d * (VIR_TEXEL_FACTOR * VIR_SAFETY) / res)
        path = max(0.0, d - rk) + max(0.0, _length(_v(eye) - ck) - rk)
        s_eye = path * eye_angle / density_scale
        if texel_clamp:  # EPR_TEXEL_CLAMP: no cell finer than cube k's largest texel (2/res)
            s_eye = max(s_eye, d * 2.0 / res / density_scale)
        s_epr = min(s_epr, s_eye)
    if s_vir == math.inf:
        return 0.0
    return max(s_epr, s_vir) if epr else s_vir


def _over_cap(L, h, max_points, s, margin: Margin | None = None, scale=0.0) -> bool:
    """Whether the lattice's bounding rectangle at spacing s has more than max_points cells
    (the kernel's over_cap: such a triangle gets no points and is rasterized)."""
    lim = float(max_points)
    if not (s >= max(L, h) / lim):
        return True
    est = (math.ceil(_ratio(h / s, scale / s, margin, "cap h/s")) + 1.0) * \
          (math.ceil(_ratio(L / s, scale / s, margin, "cap L/s")) + 1.0)
    return est > lim


def _row_cells(f: Lattice, s, j, margin: Margin | None = None, scale=0.0):
    """(i0, n): the cells [i0, i0 + n) of row j."""
    v0 = j * s
    t = min(v0 / f.h, 1.0)
    ul, ur = f.cu * t, f.L + (f.cu - f.L) * t
    a = math.floor(_ratio(ul / s, scale / s, margin, f"row {j} left"))
    b = math.ceil(_ratio(ur / s, scale / s, margin, f"row {j} right"))
    return a, max(b - a, 1)


def _lattice_rows(f: Lattice, s, margin: Margin | None = None, scale=0.0):
    return max(math.ceil(_ratio(f.h / s, scale / s, margin, "rows h/s")), 1)


@dataclass
class Sampled:
    """One triangle's sampling: what count_points writes, and what emit_points would."""

    count: int = 0
    spacing: float = 0.0
    capped: bool = False
    lattice: Lattice | None = None
    margin: Margin = field(default_factory=Margin)
    reach: list | None = None  # the slots count_points' reach mask keeps (None: degenerate, not written)
    direct: list = field(default_factory=list)  # EPR: the DirectTexels count_points writes itself


def _count_points(pos, tri, refl, meta, eye, eye_angle, density_scale, max_points, epr, spacing=None,
                  texel_clamp=True, reach_cull=True, direct_centers=DIRECT_CENTERS, color=None, big_texels=None):
    """count_points for one triangle (tri: 3 vertex indices + object id).

    With `spacing` given (e.g. the kernel's own float32 spacing), the spacing and cap steps are
    skipped and the lattice is counted at that spacing. A triangle over the cap gets spacing 0
    and no points (`capped`)."""
    out = Sampled(margin=Margin(rel_tol=RATIO_REL_TOL if spacing is None else RATIO_REL_TOL_AT_S))
    f = _lattice_frame(pos, tri, out.margin)
    out.lattice = f
    if f is None:
        return out
    # float32 resolution of the coordinates the kernel works with, as an absolute length
    scale = COORD_ULPS * F32_EPS * (float(np.abs(f.A).max()) + f.L)
    if spacing is None:
        a, b, c = (_v(pos[int(i)]) for i in tri[:3])
        out.reach = []
        colors = [_v(color[int(i)]) if color is not None else np.zeros(3) for i in tri[:3]]
        s = _triangle_spacing(f, a, b, c, tri[3], refl, meta, eye, eye_angle, density_scale, epr, out.margin,
                              texel_clamp, reach_cull, out.reach, direct_centers, colors, out.direct, big_texels)
        if s > 0.0 and _over_cap(f.L, f.h, max_points, s, out.margin, scale):
            out.capped, s = True, 0.0
    else:
        s = float(spacing)
    out.spacing = s
    if s > 0.0:
        rows = _lattice_rows(f, s, out.margin, scale)
        out.count = sum(_row_cells(f, s, j, out.margin, scale)[1] for j in range(rows))
    return out


def _clamp_to_triangle(q, L, h, cu):
    """Closest point of q in the 2-D triangle (0,0), (L,0), (cu,h)."""
    P = [np.array([0.0, 0.0]), np.array([L, 0.0]), np.array([cu, h])]
    A, B, C = P
    eb = (B[0] - A[0]) * (q[1] - A[1]) - (B[1] - A[1]) * (q[0] - A[0])
    ec = (C[0] - B[0]) * (q[1] - B[1]) - (C[1] - B[1]) * (q[0] - B[0])
    ea = (A[0] - C[0]) * (q[1] - C[1]) - (A[1] - C[1]) * (q[0] - C[0])
    if eb >= 0.0 and ec >= 0.0 and ea >= 0.0:
        return q
    best, bd = A, math.inf
    for e in range(3):
        p0, d = P[e], P[(e + 1) % 3] - P[e]
        tt = min(max(float(np.dot(q - p0, d)) / max(float(np.dot(d, d)), 1e-30), 0.0), 1.0)
        c = p0 + tt * d
        dd = float(np.dot(q - c, q - c))
        if dd < bd:
            bd, best = dd, c
    return best


def _emit_points(pos, color, sampled: Sampled, epr):
    """emit_points for one triangle: (positions (n,3), colors (n,3) linear floats, cells (n,2) ints).

    EPR points are the lattice cells' centers; VIR points are the triangle's nearest points to
    them. Colors interpolate the vertex colors at the nearest point (before RGBA8 packing)."""
    f, s = sampled.lattice, sampled.spacing
    if f is None or not s > 0.0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2), np.int64)
    ca, cb, cc = (_v(color[i]) if color is not None else np.zeros(3) for i in f.order)
    P, C, cells = [], [], []
    for j in range(_lattice_rows(f, s)):
        i0, n = _row_cells(f, s, j)
        for i in range(n):
            q = np.array([(i0 + i + 0.5) * s, (j + 0.5) * s])
            qc = _clamp_to_triangle(q, f.L, f.h, f.cu)
            lc = qc[1] / f.h
            lb = (qc[0] - lc * f.cu) / f.L
            C.append((1.0 - lb - lc) * ca + lb * cb + lc * cc)
            at = q if epr else qc
            P.append(f.A + at[0] * f.u + at[1] * f.v)
            cells.append((i0 + i, j))
    return np.array(P), np.array(C), np.array(cells, np.int64)


def pack_rgba8(c):
    """epr.h's pack_rgba8 (round half to even of clamp(c) * 255, alpha 255)."""
    q = np.rint(np.clip(np.asarray(c, np.float64), 0.0, 1.0) * 255.0).astype(np.uint32)
    return q[..., 0] | (q[..., 1] << 8) | (q[..., 2] << 16) | np.uint32(255 << 24)


def reflector_tables(scene, frame, res, eye=None):
    """The per-frame reflector tables the renderer uploads, recomputed from the scene (float64):
    (refl (K,4): center relative to the eye + radius, meta (K,4): res, offset, object, 0, eye)."""
    eye_pos = np.asarray(scene.eye(frame)[0] if eye is None else eye, np.float64)
    refl_ids = list(scene.reflectors)
    models = np.asarray(scene.model_matrices(frame), np.float64).reshape(-1, 4, 4)
    refl = np.zeros((len(refl_ids), 4))
    meta = np.zeros((len(refl_ids), 4), np.int64)
    off = 0
    for k, i in enumerate(refl_ids):
        refl[k, :3] = models[i, :3, 3] - eye_pos
        refl[k, 3] = scene.objects[i].mesh.bounding_radius * np.abs(
            np.linalg.svd(models[i, :3, :3], compute_uv=False)).max()
        r = int(res[k]) if np.ndim(res) else int(res)
        meta[k] = (r, off, i, 0)
        off += 6 * r * r
    return refl, meta, eye_pos
