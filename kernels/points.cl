/* points.cl -- the point techniques, VIR and EPR: one traversal of the geometry per frame
 * makes a point cloud for every cube map at once, which is then splatted into all of them.
 *
 *   count_points:  per triangle, a lattice spacing s and the number of lattice cells
 *   (host scan):   exclusive prefix sum of the counts -> each triangle's first point
 *   emit_points:   per triangle, the points of its lattice
 *   splat_points:  per point and reflector, atom_min into the texels it covers
 *   generate_splat: the three in one (the `fused` option): per triangle, its points made and
 *                  splatted at once, never stored
 *
 * All run over the frame's list of triangles to sample, in sampling groups: each (object, level of
 * detail) in use, with the mask of the reflector slots whose cube maps it serves (a slot is never
 * the object's own, nor one without a map this frame). count_points narrows that mask per listed
 * triangle (its reach mask: EPR drops the maps none of whose texel centers can see the
 * triangle, and those few enough of whose centers can that it writes their texels itself), and
 * points are splatted by their triangle's reach mask.
 * The lattice lies in the triangle's plane with its u axis along the longest edge, cells of side
 * s. Every cell overlapping the triangle yields one point, so the cells tile the triangle: the
 * cloud is watertight for its spacing, and a sliver costs about area/s^2 + length/s + rows
 * points rather than (length/s)^2. */
#include "epr.h"

/* 1: EPR (spacing from the eye, footprints splat every covered texel); 0: VIR (spacing from
 * the cube maps' texels, one texel per point). */
#ifndef EPR_TECHNIQUE_EPR
#define EPR_TECHNIQUE_EPR 1
#endif
/* EPR: no cell finer than the cube map's texels (the texel, not the eye, limits what a reflection
 * can show when the cube map is coarser than the eye's view of it). */
#ifndef EPR_TEXEL_CLAMP
#define EPR_TEXEL_CLAMP 1
#endif
/* VIR: write a point's texel only if the texel's center ray passes inside the point's triangle
 * (0: as published, the texel under the point whatever its center sees). */
#ifndef EPR_VIR_EDGE_TEST
#define EPR_VIR_EDGE_TEST 1
#endif
/* Point splats: 8, a work item splats a run of eight points, in float8 lanes (what CPUs want; only
 * with EPR_VECTOR_EXACT, else one after another): a triangle's points with its cube maps one after
 * another, or, where fewer than SPLAT_RUN_MIN of the run's points share their triangle, one point
 * at a time (EPR: eight maps a pass); 1, one point a work item and a scalar loop over the maps.
 * The same bits. */
#ifndef EPR_SPLAT_LANES
#define EPR_SPLAT_LANES 1
#endif
/* EPR: a triangle's points skip every cube map in which no texel center ray can pass inside the
 * triangle (every EPR write needs one), found once per (triangle, map) by count_points. */
#ifndef EPR_REACH_CULL
#define EPR_REACH_CULL 1
#endif
/* EPR: a (triangle, cube map) pair whose texel centers fit a box of at most this many (across
 * face seams: boxes, one a face, of at most this many in all) is written by count_points itself
 * (ray-tested, colored at the hit), and its points skip that map: a small triangle then costs no
 * pairs of points that mostly write nothing. 0: points do every pair. */
#ifndef EPR_DIRECT_CENTERS
#define EPR_DIRECT_CENTERS 64
#endif
/* Read a texel before its atomic and skip when it already holds something nearer. */
#ifndef EPR_EARLY_Z
#define EPR_EARLY_Z 1
#endif
/* VIR spacing safety factor below the exact bound (the bound linearizes the cube projection). */
#ifndef EPR_VIR_SAFETY
#define EPR_VIR_SAFETY 0.9f
#endif
/* Relative slack of the footprint tests, so footprints of neighboring cells and triangles
 * overlap by a hair instead of leaving a crack to rounding. */
#ifndef EPR_FOOTPRINT_SLACK
#define EPR_FOOTPRINT_SLACK 1e-4f
#endif

/* Angular radius, in face units per texel, of the disk inscribed in the smallest texel of a
 * face: the gnomonic projection shrinks most (by 1/3) at the face corners. */
#define VIR_TEXEL_FACTOR (0.47140452f) /* sqrt(2)/3: s <= d * sqrt(2) * (1/(3 res)) */

/* A triangle's lattice frame: A->B is the longest edge (so C projects inside it), u along it,
 * v in the plane toward C; C = A + cu u + h v. */
typedef struct {
    float3 A, u, v, n;
    float L, h, cu;
    uint ia, ib, ic; /* vertex indices in A, B, C order */
} lattice_t;

/* Returns 0 for a degenerate triangle (zero area or length, or not finite). */
EPR_INLINE int lattice_frame(global const float4 *pos, uint4 tri, lattice_t *f)
{
    float3 a = pos[tri.x].xyz, b = pos[tri.y].xyz, c = pos[tri.z].xyz;
    float l0 = len3(b - a), l1 = len3(c - b), l2 = len3(a - c);
    /* rotate the vertices (keeping the winding) so the longest edge comes first */
    if (l1 > l0 && l1 >= l2) { f->A = b; f->ia = tri.y; f->ib = tri.z; f->ic = tri.x; f->L = l1; b = c; c = a; }
    else if (l2 > l0 && l2 > l1) { f->A = c; f->ia = tri.z; f->ib = tri.x; f->ic = tri.y; f->L = l2; float3 t = a; b = t; c = pos[tri.y].xyz; }
    else { f->A = a; f->ia = tri.x; f->ib = tri.y; f->ic = tri.z; f->L = l0; }
    float3 B = b, C = c;
    float3 cr = cross3(B - f->A, C - f->A);
    float area2 = len3(cr);
    if (!(f->L > 0.0f) || !(area2 > 1e-12f * f->L * f->L) || !isfinite(area2))
        return 0;
    f->n = cr / area2;
    f->u = (B - f->A) / f->L;
    f->v = cross3(f->n, f->u);
    f->h = dot3(C - f->A, f->v);
    f->cu = clampf(dot3(C - f->A, f->u), 0.0f, f->L);
    return f->h > 0.0f;
}

/* Whether a group's mask holds reflector slot k. */
EPR_INLINE int serves(global const uint *mask, uint k)
{
    return (mask[k >> 5] >> (k & 31u)) & 1u;
}

/* The triangle edge planes through the cube center, for the coverage test of a texel's
 * center ray d: for a front-facing triangle the ray passes inside iff dot3(d, cross3(p_i, p_i+1))
 * <= 0 for its three edges. The test is inclusive and contraction is off (epr.h), so the
 * neighbor across a shared edge, which computes cross3(b, a) = -cross3(a, b) bit for bit, covers
 * every ray this triangle misses there: no cracks without any slack. */
EPR_INLINE void triangle_planes(float3 a, float3 b, float3 c, float3 *e)
{
    e[0] = cross3(a, b); e[1] = cross3(b, c); e[2] = cross3(c, a);
}

/* Texel-center index range [lo, hi] of a res-texel face over face coordinates [x0, x1], widened
 * by eps texels. */
EPR_INLINE int2 center_range(float x0, float x1, float h, float eps, int res)
{
    return (int2)(max_i((int)epr_ceil((x0 + 1.0f) * h - 0.5f - eps), 0),
                  min_i((int)epr_floor((x1 + 1.0f) * h - 0.5f + eps), res - 1));
}

/* Keep the nearer word; with early-z, read the texel first and skip the atomic when it already
 * holds a word at least as near (the same result), else compare-and-swap from what was read. */
EPR_INLINE void splat_texel(TEXEL_BUF atlas, uint n_texels, uint idx, float dist, uint color)
{
#if EPR_EARLY_Z && EPR_ATOMICS64
    texel_min_seen(atlas, idx, pack_texel(dist, color), atlas[idx]);
#else
    texel_min(atlas, n_texels, idx, dist, color);
#endif
}

/* Whether the eye reads any texel of face box [rx] x [ry] (center indices, non-empty): four
 * reads of the face's summed-area table (cubemap.cl's read_sat_*), whose base is `face`. */
EPR_INLINE int read_in_box(global const uint *sat, uint face, int res, int2 rx, int2 ry)
{
    global const uint *hi = sat + face + (uint)(ry.y * res);
    uint n = hi[rx.y];
    if (rx.x > 0)
        n -= hi[rx.x - 1];
    if (ry.x > 0) {
        global const uint *lo = sat + face + (uint)((ry.x - 1) * res);
        n -= lo[rx.y];
        if (rx.x > 0)
            n += lo[rx.x - 1];
    }
    return n != 0u;
}

#if EPR_TECHNIQUE_EPR
/* What a (triangle, cube map) pair leaves to its points: */
#define PAIR_DONE 0   /* nothing: count_points wrote it, or no texel center can see it */
#define PAIR_POINTS 1 /* the points splat it, and its spacing counts */
#define PAIR_UNREAD 2 /* nothing the eye reads: its points skip it, but its spacing counts (without the read
                       * mask it would have been PAIR_POINTS, so the other maps get the same points) */

/* Largest box of texel centers the reach test walks; a larger triangle is taken to reach. */
#define REACH_MAX_CENTERS 4
/* Bounding-sphere diameter, in texels, above which neither the reach test nor a direct write is
 * tried (a heuristic: keeping a map is always safe); direct boxes may be longer than 4 texels. */
#define REACH_BIG_TEXELS (4.0f + 0.25f * (float)EPR_DIRECT_CENTERS)

/* A texel pair_for_points writes: its center ray's edge-plane values w0, w1, w2 (all <= 0) are
 * det(a, b, c) times the hit's barycentrics of c, a and b (dot3(d, cross3(a, b)) for c, and so on),
 * so its color is the vertex colors' blend there; a ray through a vertex has two zeros, never three
 * (the triangle is not degenerate). */
EPR_INLINE void direct_texel(TEXEL_BUF atlas, uint n_texels, uint idx, float dist, float w0, float w1, float w2,
                             float3 ca, float3 cb, float3 cc)
{
    float sum = w0 + w1 + w2;
    float3 col = sum < 0.0f ? (w1 * ca + w2 * cb + w0 * cc) / sum : (ca + cb + cc) * (1.0f / 3.0f);
    splat_texel(atlas, n_texels, idx, dist, pack_rgba8(col));
}

/* The centers [x0, x1] of box row rx, at face f's row coordinate ty, whose rays can pass inside the
 * edge planes e (x0 > x1: none). Along the row each plane's value is linear in the center's tx,
 * dot3(d, e) = alpha + beta tx, beta one of e's components (exact) and alpha rounded by less than
 * 2 ulp of |e|_1; the per-center float32 sum is within 3 ulp of |e|_1 of its exact value at the same
 * tx, so a center it passes has beta tx <= 1e-5 |e|_1 - alpha, which bounds tx on one side (taken a
 * center wider each way for the bound's own rounding). Rows of up to 16 centers are not narrowed:
 * their one or two passes cost less than the bounds. */
EPR_INLINE int2 row_span(int f, float ty, const float3 *e, int res, int2 rx)
{
    if (rx.y - rx.x < 16)
        return rx;
    float3 d0 = face_direction(f, 0.0f, ty);
    float3 dt = face_direction(f, 1.0f, ty) - d0; /* exact: +-1 in one component, 0 in the others */
    float h = 0.5f * (float)res;
    int lo = rx.x, hi = rx.y;
    for (int i = 0; i < 3; ++i) {
        float beta = dot3(dt, e[i]), alpha = dot3(d0, e[i]);
        float r = 1e-5f * (epr_fabs(e[i].x) + epr_fabs(e[i].y) + epr_fabs(e[i].z)) - alpha;
        if (beta > 0.0f)
            hi = min_i(hi, (int)epr_floor((clampf(r / beta, -2.0f, 2.0f) + 1.0f) * h - 0.5f) + 1);
        else if (beta < 0.0f)
            lo = max_i(lo, (int)epr_ceil((clampf(r / beta, -2.0f, 2.0f) + 1.0f) * h - 0.5f) - 1);
        else if (r < 0.0f)
            return (int2)(1, 0); /* constant along the row, and outside */
    }
    return (int2)(lo, hi);
}

/* Write the texels of face f's box rx x ry of centers whose rays pass inside a front-facing triangle
 * (edge planes e, through the cube center), at the splat's distance nq / dot3(n, d) |d|, colored by
 * the vertex colors at the hit (direct_texel); with a read mask (sat), only those the eye reads
 * (a box the eye reads a texel of mostly holds texels it does not). Returns how many. */
EPR_INLINE uint direct_box(int f, int2 rx, int2 ry, int res, uint map_offset, float3 n, float nq, const float3 *e,
                           float3 ca, float3 cb, float3 cc, TEXEL_BUF atlas, uint n_texels, global const uint *sat)
{
    float inv = 2.0f / (float)res;
    uint base = map_offset + (uint)f * (uint)(res * res), w = 0;
#if EPR_VECTOR_EXACT
    /* eight centers of a row a pass, lane by lane the loop's expressions below (the same bits) */
    const int8 lane = (int8)(0, 1, 2, 3, 4, 5, 6, 7);
    for (int y = ry.x; y <= ry.y; ++y) {
        float ty = ((float)y + 0.5f) * inv - 1.0f;
        int2 span = row_span(f, ty, e, res, rx); /* the rest of the row provably fails the edge test */
        if (sat && span.x <= span.y && !read_in_box(sat, base, res, span, (int2)(y)))
            continue; /* the eye reads none of it */
        for (int x0 = span.x; x0 <= span.y; x0 += 8) {
            if (sat && !read_in_box(sat, base, res, (int2)(x0, min_i(x0 + 7, span.y)), (int2)(y)))
                continue;
            int8 xi = x0 + lane;
            float8 tx = (__builtin_convertvector(xi, float8) + 0.5f) * inv - 1.0f;
            float8 dx, dy, dz; /* face_direction(f, tx, ty) */
            switch (f) {
            case 0: dx = (float8)(1.0f); dy = (float8)(-ty); dz = -tx; break;
            case 1: dx = (float8)(-1.0f); dy = (float8)(-ty); dz = tx; break;
            case 2: dx = tx; dy = (float8)(1.0f); dz = (float8)(ty); break;
            case 3: dx = tx; dy = (float8)(-1.0f); dz = (float8)(-ty); break;
            case 4: dx = tx; dy = (float8)(-ty); dz = (float8)(1.0f); break;
            default: dx = -tx; dy = (float8)(-ty); dz = (float8)(-1.0f); break;
            }
            float8 nd = n.x * dx + n.y * dy + n.z * dz;
            f8_t w0 = {dx * e[0].x + dy * e[0].y + dz * e[0].z}, w1 = {dx * e[1].x + dy * e[1].y + dz * e[1].z},
                 w2 = {dx * e[2].x + dy * e[2].y + dz * e[2].z};
            i8_t in = {(xi <= span.y) & (nd < 0.0f) & (w0.v <= 0.0f) & (w1.v <= 0.0f) & (w2.v <= 0.0f)};
            if (!any8(in.v))
                continue;
            f8_t dist = {nq / nd * sqrt8(dx * dx + dy * dy + dz * dz)};
            for (int l = 0; l < 8; ++l)
                if (in.a[l] && (!sat || read_in_box(sat, base, res, (int2)(x0 + l), (int2)(y)))) {
                    direct_texel(atlas, n_texels, base + (uint)(y * res + x0 + l), dist.a[l], w0.a[l], w1.a[l],
                                 w2.a[l], ca, cb, cc);
                    ++w;
                }
        }
    }
#else
    for (int y = ry.x; y <= ry.y; ++y) {
        int2 span = row_span(f, ((float)y + 0.5f) * inv - 1.0f, e, res, rx);
        for (int x = span.x; x <= span.y; ++x) {
            float3 d = face_direction(f, ((float)x + 0.5f) * inv - 1.0f, ((float)y + 0.5f) * inv - 1.0f);
            float nd = dot3(n, d);
            float w0 = dot3(d, e[0]), w1 = dot3(d, e[1]), w2 = dot3(d, e[2]);
            if (!((nd < 0.0f) & (w0 <= 0.0f) & (w1 <= 0.0f) & (w2 <= 0.0f))
                || (sat && !read_in_box(sat, base, res, (int2)(x), (int2)(y))))
                continue;
            direct_texel(atlas, n_texels, base + (uint)(y * res + x), nq / nd * len3(d), w0, w1, w2, ca, cb, cc);
            ++w;
        }
    }
#endif
    return w;
}

/* Texel-center index range of face f that a convex polygon fc[0..n-1] (relative to the cube
 * center, in face f's coordinates (sc, tc, ma)) can cover; 0 if none. Corners behind the plane
 * ma = eps are clipped away first. */
EPR_INLINE int face_rect(const float3 *fc, int n, int res, float eps, int4 *rect)
{
    float xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
    int any = 0;
    for (int i = 0; i < n; ++i) {
        float3 a = fc[i], b = fc[i + 1 == n ? 0 : i + 1];
        if (a.z > eps) {
            float x = a.x / a.z, y = a.y / a.z;
            xmin = epr_fmin(xmin, x); xmax = epr_fmax(xmax, x); ymin = epr_fmin(ymin, y); ymax = epr_fmax(ymax, y);
            any = 1;
        }
        if ((a.z > eps) != (b.z > eps)) { /* the edge crosses the clip plane ma = eps */
            float3 in_p = a.z > eps ? a : b, out_p = a.z > eps ? b : a;
            float3 c = in_p + (out_p - in_p) * ((in_p.z - eps) / (in_p.z - out_p.z));
            float x = c.x / eps, y = c.y / eps;
            xmin = epr_fmin(xmin, x); xmax = epr_fmax(xmax, x); ymin = epr_fmin(ymin, y); ymax = epr_fmax(ymax, y);
        }
    }
    if (!any)
        return 0;
    /* face units [-1, 1] -> texel-center indices (clamped first so huge values stay finite ints) */
    float h = 0.5f * (float)res;
    float x0 = epr_fmax((xmin + 1.0f) * h, -1.0f), x1 = epr_fmin((xmax + 1.0f) * h, (float)res + 1.0f);
    float y0 = epr_fmax((ymin + 1.0f) * h, -1.0f), y1 = epr_fmin((ymax + 1.0f) * h, (float)res + 1.0f);
    int i0 = max_i((int)epr_ceil(x0 - 0.5f), 0), i1 = min_i((int)epr_floor(x1 - 0.5f), res - 1);
    int j0 = max_i((int)epr_ceil(y0 - 0.5f), 0), j1 = min_i((int)epr_floor(y1 - 0.5f), res - 1);
    if (i0 > i1 || j0 > j1)
        return 0;
    *rect = (int4)(i0, i1, j0, j1);
    return 1;
}

/* A pair whose vertices span faces (or one touches the center): per face, the box of texel
 * centers of the triangle's part in front of the plane ma = eps (face_rect, widened a texel for
 * the projection's rounding), eps half its distance from the center: a center ray that sees it
 * hits it at some p with ma(p) >= |p| / sqrt(3) >= dist / sqrt(3) > eps, so inside that part.
 * Boxes of at most EPR_DIRECT_CENTERS centers in all are written here, each face's centers with
 * their own directions (direct_box: the same test and distance as a same-face pair's); more are
 * the points', unless (read mask) the eye reads none of the boxes. A triangle through the cube
 * center is the points'. */
EPR_INLINE int pair_across_faces(float3 a, float3 b, float3 c, float3 n, float nq, int res, uint map_offset,
                                 float3 ca, float3 cb, float3 cc, TEXEL_BUF atlas, uint n_texels, uint *written,
                                 global const uint *sat, int big)
{
    float dist = len3(closest_on_triangle((float3)(0.0f), a, b, c));
    if (!(dist > 0.0f))
        return PAIR_POINTS;
    int4 box[6];
    int faces = 0, read = 0, centers = 0;
    for (int g = 0; g < 6; ++g) {
        float3 fc[3] = {face_coords(g, a), face_coords(g, b), face_coords(g, c)};
        int4 r;
        if (!face_rect(fc, 3, res, 0.5f * dist, &r))
            continue;
        r = (int4)(max_i(r.x - 1, 0), min_i(r.y + 1, res - 1), max_i(r.z - 1, 0), min_i(r.w + 1, res - 1));
        box[g] = r;
        faces |= 1 << g;
        centers += (r.y - r.x + 1) * (r.w - r.z + 1);
        if (sat && read_in_box(sat, map_offset + (uint)g * (uint)(res * res), res, r.xy, r.zw))
            read |= 1 << g;
    }
    if (!faces)
        return big ? PAIR_UNREAD : PAIR_DONE; /* no center (a big pair is one the points would have had) */
    int points = !sat || read ? PAIR_POINTS : PAIR_UNREAD;
    if (big || centers > EPR_DIRECT_CENTERS)
        return points; /* too many centers to test here: the points do it */
    if (nq >= 0.0f || points == PAIR_UNREAD) /* the splat's facing test; or texels nobody reads */
        return PAIR_DONE;
    float3 e[3];
    triangle_planes(a, b, c, e);
    uint w = 0;
    for (int g = 0; g < 6; ++g)
        if ((faces >> g) & 1 && (!sat || (read >> g) & 1))
            w += direct_box(g, box[g].xy, box[g].zw, res, map_offset, n, nq, e, ca, cb, cc, atlas, n_texels, sat);
    *written += w;
    return PAIR_DONE;
}

/* Whether the eye reads any texel of any face that a ball (center c relative to the cube center,
 * radius r) could cover. Per face whose plane the ball lies in front of, the directions of its
 * points span face coordinates between the planes through the face's other axis tangent to it
 * (x = (c_s c_m -+ r sqrt(c_s^2 + c_m^2 - r^2)) / (c_m^2 - r^2), and so for y), widened a texel;
 * a face whose plane it straddles is taken whole, one it lies behind is skipped. */
EPR_INLINE int sphere_read(float3 c, float r, int res, uint map_offset, global const uint *sat)
{
    if (!(len3(c) > r))
        return 1;
    float h = 0.5f * (float)res;
    for (int g = 0; g < 6; ++g) {
        float3 fc = face_coords(g, c);
        if (fc.z < -r)
            continue;
        int2 rx = (int2)(0, res - 1), ry = rx;
        if (fc.z > r) {
            float den = fc.z * fc.z - r * r;
            float qs = r * epr_sqrt(fc.x * fc.x + den), qt = r * epr_sqrt(fc.y * fc.y + den);
            /* only [-1, 1] is the face: clamped first so a huge value stays a finite int */
            rx = center_range(clampf((fc.x * fc.z - qs) / den, -2.0f, 2.0f),
                              clampf((fc.x * fc.z + qs) / den, -2.0f, 2.0f), h, 1.0f, res);
            ry = center_range(clampf((fc.y * fc.z - qt) / den, -2.0f, 2.0f),
                              clampf((fc.y * fc.z + qt) / den, -2.0f, 2.0f), h, 1.0f, res);
            if (rx.x > rx.y || ry.x > ry.y)
                continue;
        }
        if (read_in_box(sat, map_offset + (uint)g * (uint)(res * res), res, rx, ry))
            return 1;
    }
    return 0;
}

/* Per sampling group (object, level): the cube maps whose read masks its bounding sphere touches,
 * a bit per slot in reads[g] (zeroed before). One work item per (group, slot). */
kernel void group_reads(points_params p, global const float4 *spheres, global const float4 *refl,
                        global const uint4 *meta, global const uint *read_sat, global uint *reads, uint n_groups)
{
    uint g = get_global_id(0), k = get_global_id(1);
    if (g >= n_groups || k >= p.n_reflectors)
        return;
    uint4 m = meta[k];
    float4 sp = spheres[g];
    if (m.x > 0u && sphere_read(sp.xyz - refl[k].xyz, sp.w, (int)m.x, m.y, read_sat))
        atomic_or(reads + g * p.mask_words + (k >> 5), 1u << (k & 31u));
}

/* The pair's PAIR_* from its vertices a, b, c relative to the cube's center. When all three
 * vertices share a major face, the triangle's directions lie in that face's cone (convex) and the
 * centers that can see it lie in the box of the projected vertices (widened for their rounding); no
 * other face's center can. A box of at most EPR_DIRECT_CENTERS centers is written here: each center
 * ray inside the three edge planes (the splat's own test, from the same planes, so a neighbor
 * splatted by points meets it without a crack) at the splat's distance nq / dot3(n, d) |d|, colored
 * by the vertex colors at the hit (the edge-plane values are its barycentrics). Else, with the reach
 * cull, a box of at most REACH_MAX_CENTERS is tested with a margin far above the rounding of any
 * order of summing the dot products, and dropped only when no center's ray passes inside.
 * With a read mask (sat non-null), a box (or, across faces, pair_across_faces' boxes) holding no texel the
 * eye reads is dropped first (every texel the pair's points or direct writes could touch lies in
 * it); `big` pairs (too wide for the other tests) get only that one. */
EPR_INLINE int pair_for_points(float3 a, float3 b, float3 c, float3 n, float nq, int res, uint map_offset,
                               float3 ca, float3 cb, float3 cc, TEXEL_BUF atlas, uint n_texels, uint *written,
                               global const uint *sat, int big)
{
    float sa, ta, ma, sb, tb, mb, sc, tc, mc;
    int f = cube_face(a, &sa, &ta, &ma);
    if (cube_face(b, &sb, &tb, &mb) != f || cube_face(c, &sc, &tc, &mc) != f || !(ma > 0.0f) || !(mb > 0.0f)
        || !(mc > 0.0f))
        return pair_across_faces(a, b, c, n, nq, res, map_offset, ca, cb, cc, atlas, n_texels, written, sat, big);
    float ia = 1.0f / ma, ib = 1.0f / mb, ic = 1.0f / mc;
    float xa = sa * ia, xb = sb * ib, xc = sc * ic, ya = ta * ia, yb = tb * ib, yc = tc * ic;
    float h = 0.5f * (float)res, eps = 0.01f + 1e-5f * h; /* texels: the projections' rounding */
    int2 rx = center_range(epr_fmin(xa, epr_fmin(xb, xc)), epr_fmax(xa, epr_fmax(xb, xc)), h, eps, res);
    int2 ry = center_range(epr_fmin(ya, epr_fmin(yb, yc)), epr_fmax(ya, epr_fmax(yb, yc)), h, eps, res);
    if (rx.x > rx.y || ry.x > ry.y)
        return big ? PAIR_UNREAD : PAIR_DONE; /* no center (a big pair is one the points would have had) */
    int centers = (rx.y - rx.x + 1) * (ry.y - ry.x + 1);
    /* what would be left to the points becomes PAIR_UNREAD where the eye reads none of the box */
    int points = sat && !read_in_box(sat, map_offset + (uint)f * (uint)(res * res), res, rx, ry) ? PAIR_UNREAD
                                                                                                 : PAIR_POINTS;
    if (big || (centers > EPR_DIRECT_CENTERS && (!EPR_REACH_CULL || centers > REACH_MAX_CENTERS)))
        return points; /* too many centers to test here: the points do it */
    float3 e[3];
    triangle_planes(a, b, c, e);
    float inv = 2.0f / (float)res;
    if (centers <= EPR_DIRECT_CENTERS) {
        if (nq >= 0.0f || points == PAIR_UNREAD) /* the splat's facing test; or texels nobody reads */
            return PAIR_DONE;
        *written += direct_box(f, rx, ry, res, map_offset, n, nq, e, ca, cb, cc, atlas, n_texels, sat);
        return PAIR_DONE;
    }
#if EPR_REACH_CULL
    /* |d_i| <= 1 for a face direction, so any order of summing dot3(d, e) rounds by less than
     * 4 ulp of the L1 norm of e */
    float m0 = 1e-5f * (epr_fabs(e[0].x) + epr_fabs(e[0].y) + epr_fabs(e[0].z));
    float m1 = 1e-5f * (epr_fabs(e[1].x) + epr_fabs(e[1].y) + epr_fabs(e[1].z));
    float m2 = 1e-5f * (epr_fabs(e[2].x) + epr_fabs(e[2].y) + epr_fabs(e[2].z));
    for (int y = ry.x; y <= ry.y; ++y)
        for (int x = rx.x; x <= rx.y; ++x) {
            float3 d = face_direction(f, ((float)x + 0.5f) * inv - 1.0f, ((float)y + 0.5f) * inv - 1.0f);
            if (dot3(d, e[0]) <= m0 && dot3(d, e[1]) <= m1 && dot3(d, e[2]) <= m2)
                return points;
        }
    return PAIR_DONE;
#else
    return points;
#endif
}
#endif

/* Cube map k's VIR and EPR spacings for a triangle at distance d from its center (rk: its
 * reflector's bounding radius); both non-decreasing in d, also as rounded. */
EPR_INLINE void map_spacing(const points_params *p, float d, float3 ck, float rk, uint res, float *sv, float *se)
{
    *sv = d * (VIR_TEXEL_FACTOR * EPR_VIR_SAFETY) / (float)res;
    /* shortest light path triangle -> bounding sphere -> eye, a lower bound */
    float path = epr_fmax(0.0f, d - rk) + epr_fmax(0.0f, len3(p->eye.xyz - ck) - rk);
    float s_eye = path * p->eye_angle / p->density_scale;
#if EPR_TEXEL_CLAMP
    /* a texel shows one color: cells smaller than cube k's largest texel (2/res at a face
     * center, at distance d) add points but nothing the cube map can hold */
    s_eye = epr_fmax(s_eye, d * 2.0f / (float)res / p->density_scale);
#endif
    *se = s_eye;
}

/* The sampling spacing of a triangle over every cube map its group serves, or 0 if it reaches
 * none (it faces away from all their centers). Writes the triangle's reach mask: the group's
 * slots, less (EPR) those whose texel centers provably cannot see it and those whose texels it
 * wrote itself (pair_for_points; their count added to *direct). With a read mask, the maps whose
 * read masks the group's bounding sphere does not touch (not in group_read) come last: each of
 * their pairs is PAIR_DONE or PAIR_UNREAD, so they matter only for a triangle some other map leaves
 * to its points, and only where they could lower its spacing, which the sphere bounds from below
 * (the same spacing as testing them all). */
EPR_INLINE float triangle_spacing(const points_params *p, const lattice_t *f, uint4 tri, global const float4 *pos,
                                  global const float4 *color, global const uint *mask, global const float4 *refl,
                                  global const uint4 *meta, global uint *reach, TEXEL_BUF atlas,
                                  global uint *direct, global const uint *read_sat, global const uint *group_read,
                                  float4 sphere)
{
    float3 a = pos[tri.x].xyz, b = pos[tri.y].xyz, c = pos[tri.z].xyz;
    float s_vir = INFINITY, s_epr = INFINITY;
    for (uint w = 0; w < p->mask_words; ++w)
        reach[w] = mask[w];
#if EPR_TECHNIQUE_EPR /* EPR tests its (triangle, map) pairs: reach cull, direct texels, the read mask */
    /* the triangle's bounding sphere (about its centroid), for skipping the pair test where it
     * spans many texels (keeping a map is always safe) */
    float3 mid = (a + b + c) * (1.0f / 3.0f);
    float r2 = epr_fmax(dot3(a - mid, a - mid), epr_fmax(dot3(b - mid, b - mid), dot3(c - mid, c - mid)));
    float3 ca = color[tri.x].xyz, cb = color[tri.y].xyz, cc = color[tri.z].xyz;
    uint written = 0;
    global const uint *sat = p->read_mask ? read_sat : 0;
    int splats = 0; /* whether any map is left to its points */
    for (int later = 0; later < 2; ++later) {
        if (later && !(sat && splats))
            break; /* no mask: every map was in the first pass; no map left to points: none matters */
#else
    {
        const int later = 0;
#endif
        for (uint k = 0; k < p->n_reflectors; ++k) {
            if (!serves(mask, k))
                continue;
#if EPR_TECHNIQUE_EPR
            if ((sat && !serves(group_read, k)) != later)
                continue;
#endif
            uint4 m = meta[k]; /* res, atlas offset, object, 0 */
            float3 ck = refl[k].xyz;
            float rk = refl[k].w;
            /* the splat decides facing from its own plane offset (not this one): slots this test
             * calls back-facing stay in the reach mask */
            if (dot3(f->n, ck - f->A) <= 0.0f) /* faces away from this cube's center */
                continue;
            float sv, se;
#if EPR_TECHNIQUE_EPR
            if (later) { /* below the group's sphere no spacing of it can be */
                map_spacing(p, epr_fmax(0.0f, len3(sphere.xyz - ck) - sphere.w), ck, rk, m.x, &sv, &se);
                if (sv >= s_vir && se >= s_epr) {
                    reach[k >> 5] &= ~(1u << (k & 31u));
                    continue;
                }
            }
            /* a sphere wider than REACH_BIG_TEXELS of the map's largest texels (2/res at a face
             * center) at its distance: the points do it */
            float big = (float)m.x * (1.0f / REACH_BIG_TEXELS);
            int wide = r2 * big * big > dot3(mid - ck, mid - ck);
            /* without the reach cull and direct texels, every pair is the points' (as a wide one) */
#if !EPR_REACH_CULL && EPR_DIRECT_CENTERS <= 0
            wide = 1; /* (in the preprocessor: a constant `||` in C draws a compiler warning) */
#endif
            int left = !wide || sat ? pair_for_points(a - ck, b - ck, c - ck, f->n, dot3(f->n, a - ck), (int)m.x, m.y,
                                                      ca, cb, cc, atlas, p->n_texels, &written, sat, wide)
                                    : PAIR_POINTS;
            if (left != PAIR_POINTS)
                reach[k >> 5] &= ~(1u << (k & 31u));
            if (left == PAIR_DONE)
                continue; /* nothing of it left for points in this map: no spacing for it either */
            splats |= left == PAIR_POINTS;
#endif
            map_spacing(p, len3(closest_on_triangle(ck, a, b, c) - ck), ck, rk, m.x, &sv, &se);
            s_vir = epr_fmin(s_vir, sv);
            s_epr = epr_fmin(s_epr, se);
        }
    }
#if EPR_TECHNIQUE_EPR
    if (written)
        atomic_add(direct, written);
#endif
    if (s_vir == INFINITY)
        return 0.0f;
#if EPR_TECHNIQUE_EPR
    if (!splats) /* every map it reaches is one whose texels the eye does not read */
        return 0.0f;
#endif
#if EPR_TECHNIQUE_EPR
    return epr_fmax(s_epr, s_vir); /* never finer than VIR: EPR never makes more points */
#else
    return s_vir;
#endif
}

/* Whether a lattice of spacing s over the triangle's frame (L x h) could need more than max_points
 * cells (its bounding rectangle's, an upper bound of the count); the first test keeps h / s finite. */
EPR_INLINE int over_cap(float L, float h, uint max_points, float s)
{
    float lim = (float)max_points;
    if (!(s >= epr_fmax(L, h) / lim))
        return 1;
    return (epr_ceil(h / s) + 1.0f) * (epr_ceil(L / s) + 1.0f) > lim;
}

/* Cells of row j: [i0, i0 + n) */
EPR_INLINE uint row_cells(const lattice_t *f, float s, uint j, int *i0)
{
    /* the triangle's u-extent over the strip v in [j s, (j+1) s] is widest at its bottom */
    float v0 = (float)j * s;
    float t = epr_fmin(v0 / f->h, 1.0f);
    float ul = f->cu * t, ur = f->L + (f->cu - f->L) * t;
    int a = (int)epr_floor(ul / s), b = (int)epr_ceil(ur / s);
    *i0 = a;
    return (uint)max_i(b - a, 1);
}

EPR_INLINE uint lattice_rows(const lattice_t *f, float s)
{
    return (uint)max_i((int)epr_ceil(f->h / s), 1);
}

/* A triangle's lattice frame and spacing (0: no points). A triangle whose lattice would need more
 * than the cap's points gets none: its list entry goes to capped_list (its count in *capped), and the
 * host rasterizes it into the maps left in its reach mask (points.py), never sampling it coarser. */
EPR_INLINE float lattice_spacing(const points_params *p, global const float4 *pos, global const float4 *color, uint4 tri,
                                 global const uint *mask, global const float4 *refl, global const uint4 *meta,
                                 global uint *capped, global uint *direct, lattice_t *f, global uint *reach,
                                 TEXEL_BUF atlas, global const uint *read_sat, global const uint *group_read,
                                 float4 sphere, global uint *capped_list, uint entry)
{
    if (!lattice_frame(pos, tri, f))
        return 0.0f;
    float s = triangle_spacing(p, f, tri, pos, color, mask, refl, meta, reach, atlas, direct, read_sat, group_read,
                               sphere);
    if (s > 0.0f && over_cap(f->L, f->h, p->max_points, s)) {
        capped_list[atomic_inc(capped)] = entry; /* at most one slot per entry: the list never overflows */
        return 0.0f;
    }
    return s;
}

/* Both run over this frame's list of triangles to sample (tri_list: triangle, sampling group);
 * counts, spacing, offsets and reach masks are per list entry. */
kernel void count_points(points_params p, global const uint2 *tri_list, global const float4 *pos,
                         global const float4 *color, global const uint4 *tris, global const float4 *refl,
                         global const uint4 *meta,
                         global const uint *group_masks, /* mask_words per group */
                         global uint *counts,   /* per listed triangle */
                         global float *spacing, /* per listed triangle: s (0: no points) */
                         global uint *reach,    /* per listed triangle: mask_words, the slots its points splat into */
                         TEXEL_BUF atlas,       /* EPR: the texels of the pairs it writes itself */
                         global uint *counters, /* [0]: triangles over the cap (capped_list); [1]: texels written */
                         global const uint *read_sat,      /* EPR with p.read_mask: the read mask's face tables */
                         global const uint *group_reads,   /* with it: per group, group_reads' slots */
                         global const float4 *group_spheres, /* with it: per group, its bounding sphere */
                         global uint *capped_list)           /* the entries over the cap (counters[0] of them) */
{
    uint t = get_global_id(0);
    if (t >= p.n_triangles)
        return;
    uint2 entry = tri_list[t];
    uint4 tri = tris[entry.x];
    lattice_t f;
    float s = lattice_spacing(&p, pos, color, tri, group_masks + entry.y * p.mask_words, refl, meta, counters,
                              counters + 1, &f, reach + t * p.mask_words, atlas, read_sat,
                              group_reads + entry.y * p.mask_words, group_spheres[p.read_mask ? entry.y : 0],
                              capped_list, t);
    uint n = 0;
    if (s > 0.0f) {
        uint rows = lattice_rows(&f, s);
        for (uint j = 0; j < rows; ++j) {
            int i0;
            n += row_cells(&f, s, j, &i0);
        }
    }
    counts[t] = n;
    spacing[t] = s;
}

/* Closest point of (x, y) in the 2-D triangle (0,0), (L,0), (cu,h). */
EPR_INLINE float2 clamp_to_triangle(float2 q, float L, float h, float cu)
{
    float2 A = (float2)(0.0f, 0.0f), B = (float2)(L, 0.0f), C = (float2)(cu, h);
    float eb = (B.x - A.x) * (q.y - A.y) - (B.y - A.y) * (q.x - A.x);
    float ec = (C.x - B.x) * (q.y - B.y) - (C.y - B.y) * (q.x - B.x);
    float ea = (A.x - C.x) * (q.y - C.y) - (A.y - C.y) * (q.x - C.x);
    if (eb >= 0.0f && ec >= 0.0f && ea >= 0.0f)
        return q;
    float2 best = A;
    float bd = INFINITY;
    float2 P[3] = {A, B, C};
    for (int e = 0; e < 3; ++e) {
        float2 p0 = P[e], d = P[(e + 1) % 3] - p0;
        float tt = clampf(dot2(q - p0, d) / epr_fmax(dot2(d, d), 1e-30f), 0.0f, 1.0f);
        float2 c = p0 + tt * d;
        float dd = dot2(q - c, q - c);
        if (dd < bd) { bd = dd; best = c; }
    }
    return best;
}

/* The vertex colors as a linear function of lattice coordinates (x, y): ca + x gx + y gy (so a
 * point costs no division). */
typedef struct {
    float3 ca, gx, gy;
} color_ramp_t;

EPR_INLINE color_ramp_t color_ramp(const lattice_t *f, global const float4 *color)
{
    float3 ca = color[f->ia].xyz, cb = color[f->ib].xyz, cc = color[f->ic].xyz;
    color_ramp_t r;
    r.ca = ca;
    r.gx = (cb - ca) / f->L;
    r.gy = (cc - ca - f->cu * r.gx) / f->h;
    return r;
}

/* The point of cell (i, j) of triangle t's lattice (list entry `entry`). */
EPR_INLINE point_t lattice_point(const lattice_t *f, float s, int i, uint j, const color_ramp_t *ramp, uint object,
                                 uint t, uint entry)
{
    float2 q = (float2)(((float)i + 0.5f) * s, ((float)j + 0.5f) * s);
    /* the color (and, for VIR, the position) of the cell's nearest point of the triangle */
    float2 qc = clamp_to_triangle(q, f->L, f->h, f->cu);
    float3 c = ramp->ca + qc.x * ramp->gx + qc.y * ramp->gy;
#if EPR_TECHNIQUE_EPR
    float2 at = q;  /* footprint cell center; the footprint is clipped to the triangle */
#else
    float2 at = qc; /* VIR writes the texel under a point of the triangle itself */
#endif
    point_t pt;
    pt.pos = (float4)(f->A + at.x * f->u + at.y * f->v, s);
    pt.axis_u = (float4)(f->u, 0.0f);
    pt.normal = (float4)(f->n, 0.0f);
    pt.color = pack_rgba8(c);
    pt.object = object;
    pt.triangle = t;
    pt.entry = entry;
    return pt;
}

#if EPR_VECTOR_EXACT

EPR_INLINE uint8 pack_rgba8_8(float8 r, float8 g, float8 b)
{
    f8_t ur = {clamp01_8(r) * 255.0f}, ug = {clamp01_8(g) * 255.0f}, ub = {clamp01_8(b) * 255.0f};
    u8_t out;
    for (int l = 0; l < 8; ++l)
        out.a[l] = (uint)epr_rint(ur.a[l]) | ((uint)epr_rint(ug.a[l]) << 8) | ((uint)epr_rint(ub.a[l]) << 16)
                   | (255u << 24);
    return out.v;
}

/* clamp_to_triangle for eight points (x, y) of one row, lane by lane its expressions: inside, the
 * point; else the nearest of the three edges' closest points, the first on ties. */
EPR_INLINE void clamp_to_triangle8(float8 qx, float y, float L, float h, float cu, float8 *ox, float8 *oy)
{
    float2 A = (float2)(0.0f, 0.0f), B = (float2)(L, 0.0f), C = (float2)(cu, h);
    float8 qy = (float8)(y);
    float8 eb = (B.x - A.x) * (qy - A.y) - (B.y - A.y) * (qx - A.x);
    float8 ec = (C.x - B.x) * (qy - B.y) - (C.y - B.y) * (qx - B.x);
    float8 ea = (A.x - C.x) * (qy - C.y) - (A.y - C.y) * (qx - C.x);
    int8 inside = (eb >= 0.0f) & (ec >= 0.0f) & (ea >= 0.0f);
    int4 in4 = inside.lo & inside.hi;
    if (in4.x & in4.y & in4.z & in4.w) { /* a row's interior: no edge to clamp to */
        *ox = qx; *oy = qy;
        return;
    }
    float2 P[3] = {A, B, C};
    float8 bx = (float8)(A.x), by = (float8)(A.y), bd = (float8)(INFINITY);
    for (int e = 0; e < 3; ++e) {
        float2 p0 = P[e], d = P[(e + 1) % 3] - p0;
        float dd0 = epr_fmax(dot2(d, d), 1e-30f);
        float8 tt = clamp01_8(((qx - p0.x) * d.x + (qy - p0.y) * d.y) / dd0);
        float8 cx = p0.x + tt * d.x, cy = p0.y + tt * d.y;
        float8 dx = qx - cx, dy = qy - cy;
        float8 dd = dx * dx + dy * dy;
        int8 better = dd < bd;
        bd = better ? dd : bd; bx = better ? cx : bx; by = better ? cy : by;
    }
    *ox = inside ? qx : bx;
    *oy = inside ? qy : by;
}

/* The points of cells i0 .. i0+n-1 of row j, eight at a time: lattice_point lane by lane (the same
 * bits). */
EPR_INLINE void emit_row8(const lattice_t *f, float s, int i0, uint n, uint j, const color_ramp_t *ramp, uint object,
                          uint t, uint entry, global point_t *out)
{
    const float8 lane = (float8)(0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f, 7.0f);
    float y = ((float)j + 0.5f) * s;
    for (uint i = 0; i < n; i += 8) {
        /* (float)(i0 + i + l) is exact: lattice indices stay far below 2^24 (the point cap) */
        float8 x = (((float8)((float)(i0 + (int)i)) + lane) + 0.5f) * s;
        float8 cx, cy;
        clamp_to_triangle8(x, y, f->L, f->h, f->cu, &cx, &cy);
        float8 r = ramp->ca.x + cx * ramp->gx.x + cy * ramp->gy.x;
        float8 g = ramp->ca.y + cx * ramp->gx.y + cy * ramp->gy.y;
        float8 b = ramp->ca.z + cx * ramp->gx.z + cy * ramp->gy.z;
        u8_t col = {pack_rgba8_8(r, g, b)};
#if EPR_TECHNIQUE_EPR
        float8 atx = x, aty = (float8)(y);
#else
        float8 atx = cx, aty = cy;
#endif
        f8_t px = {f->A.x + atx * f->u.x + aty * f->v.x}, py = {f->A.y + atx * f->u.y + aty * f->v.y},
              pz = {f->A.z + atx * f->u.z + aty * f->v.z};
        uint m = n - i < 8u ? n - i : 8u;
        for (uint l = 0; l < m; ++l) {
            point_t pt;
            pt.pos = (float4)(px.a[l], py.a[l], pz.a[l], s);
            pt.axis_u = (float4)(f->u, 0.0f);
            pt.normal = (float4)(f->n, 0.0f);
            pt.color = col.a[l];
            pt.object = object;
            pt.triangle = t;
            pt.entry = entry;
            out[i + l] = pt;
        }
    }
}
#endif

kernel void emit_points(points_params p, global const uint2 *tri_list, global const float4 *pos,
                        global const float4 *color, global const uint4 *tris, global const uint *offsets,
                        global const float *spacing, global point_t *points)
{
    /* one chunk of listed triangles whose points fit the budget: [first_triangle, n_triangles) */
    uint e = p.first_triangle + get_global_id(0);
    if (e >= p.n_triangles)
        return;
    float s = spacing[e];
    if (!(s > 0.0f))
        return;
    uint t = tri_list[e].x;
    uint4 tri = tris[t];
    lattice_t f;
    lattice_frame(pos, tri, &f);
    color_ramp_t ramp = color_ramp(&f, color);
    uint out = offsets[e] - p.first_point;
    uint rows = lattice_rows(&f, s);
    for (uint j = 0; j < rows; ++j) {
        int i0;
        uint n = row_cells(&f, s, j, &i0);
#if EPR_VECTOR_EXACT
        emit_row8(&f, s, i0, n, j, &ramp, tri.w, t, e, points + out);
        out += n;
#else
        for (uint i = 0; i < n; ++i)
            points[out++] = lattice_point(&f, s, i0 + (int)i, j, &ramp, tri.w, t, e);
#endif
    }
}


/* face_coords / face_direction of face 2 axis + neg, written per axis (the same expressions, so
 * the same bits) for callers where the axis is a constant. */
EPR_INLINE float3 axis_face_coords(int axis, int neg, float3 d)
{
    if (axis == 0) return neg ? (float3)(d.z, -d.y, -d.x) : (float3)(-d.z, -d.y, d.x);
    if (axis == 1) return neg ? (float3)(d.x, -d.z, -d.y) : (float3)(d.x, d.z, d.y);
    return neg ? (float3)(-d.x, -d.y, -d.z) : (float3)(d.x, -d.y, d.z);
}

EPR_INLINE float3 axis_face_direction(int axis, int neg, float sc, float tc)
{
    if (axis == 0) return neg ? (float3)(-1.0f, -tc, sc) : (float3)(1.0f, -tc, -sc);
    if (axis == 1) return neg ? (float3)(sc, -1.0f, -tc) : (float3)(sc, 1.0f, tc);
    return neg ? (float3)(-sc, -tc, -1.0f) : (float3)(sc, -tc, 1.0f);
}

/* EPR: the texel centers of face (axis, neg) that the cell (center q, half axes hs u and hs v,
 * fu_w = hs u, fv_w = hs v) clipped to the triangle (vertices a, b, c relative to the cube
 * center) covers, each written at its center ray's distance to the plane; the cell lies wholly
 * in front of the face's plane. Returns the texels written. */
EPR_INLINE uint splat_face_box(int axis, int neg, float3 q, float3 fu_w, float3 fv_w, float3 n, float3 u, float3 v,
                           float hs, float nq, int res, uint map_offset, float3 a, float3 b, float3 c, uint color,
                           TEXEL_BUF atlas, uint n_texels, global const uint *sat)
{
    int f = 2 * axis + neg;
    float inv = 2.0f / (float)res;
    float3 fq = axis_face_coords(axis, neg, q); /* (sc, tc, ma) in face f's frame; fq.z >= ma - 1.5 rho */
    /* a cell point q + a hu + b hv (|a|, |b| <= 1) has face coordinate
     * x = x0 + (a du + b dv) / (ma + a hu_m + b hv_m) with du = hu_s - x0 hu_m (and so on), so
     * |x - x0| <= (|du| + |dv|) / (ma - |hu_m| - |hv_m|): test the texel centers in that box
     * (x0 may lie beyond the face for a neighbor: clamped) */
    float x0 = fq.x / fq.z, y0 = fq.y / fq.z;
    float3 fu = axis_face_coords(axis, neg, fu_w), fv = axis_face_coords(axis, neg, fv_w);
    float den = 0.5f * (float)res / (fq.z - epr_fabs(fu.z) - epr_fabs(fv.z));
    float fx = 0.5f * (x0 + 1.0f) * (float)res, fy = 0.5f * (y0 + 1.0f) * (float)res;
    float wx = (epr_fabs(fu.x - x0 * fu.z) + epr_fabs(fv.x - x0 * fv.z)) * den;
    float wy = (epr_fabs(fu.y - y0 * fu.z) + epr_fabs(fv.y - y0 * fv.z)) * den;
    int i0 = max_i((int)epr_ceil(fx - wx - 0.5f), 0), i1 = min_i((int)epr_floor(fx + wx - 0.5f), res - 1);
    int j0 = max_i((int)epr_ceil(fy - wy - 0.5f), 0), j1 = min_i((int)epr_floor(fy + wy - 0.5f), res - 1);
    uint base = map_offset + (uint)f * (uint)(res * res), written = 0;
    if (i0 > i1 || j0 > j1 || (sat && !read_in_box(sat, base, res, (int2)(i0, i1), (int2)(j0, j1))))
        return 0; /* no center, or none the eye reads */
    float3 e3[3];
    triangle_planes(a, b, c, e3);
    for (int y = j0; y <= j1; ++y) {
        float ty = ((float)y + 0.5f) * inv - 1.0f;
        for (int x = i0; x <= i1; ++x) {
            float tx = ((float)x + 0.5f) * inv - 1.0f;
            float3 d = axis_face_direction(axis, neg, tx, ty);
            float nd = dot3(n, d);
            float tt = nq / nd;
            float3 rel = tt * d - q;
            int in = (nd < 0.0f) & (epr_fabs(dot3(rel, u)) <= hs) & (epr_fabs(dot3(rel, v)) <= hs)
                     & (dot3(d, e3[0]) <= 0.0f) & (dot3(d, e3[1]) <= 0.0f) & (dot3(d, e3[2]) <= 0.0f);
            if (in) {
                splat_texel(atlas, n_texels, base + (uint)(y * res + x), tt * len3(d), color);
                ++written;
            }
        }
    }
    return written;
}

/* What a point's splat needs besides the cube maps, read and derived once per point. */
typedef struct {
    float3 P, n;         /* position, unit normal */
    float3 ta, tb, tc;   /* its triangle's vertices (EPR, and VIR's edge test) */
    float3 u, v;         /* EPR: the lattice axes */
    float s, half_s;     /* EPR: spacing; half a cell side, inflated by a relative hair so
                          * neighbors overlap instead of cracking */
    uint color;
    global const uint *sat; /* EPR: the read mask's face tables (readmask.py), or 0: every texel */
} splat_ctx_t;

EPR_INLINE splat_ctx_t splat_context(point_t pt, global const float4 *pos, global const uint4 *tris,
                                     global const uint *sat)
{
    splat_ctx_t c;
    c.P = pt.pos.xyz; c.n = pt.normal.xyz; c.color = pt.color; c.sat = sat;
#if EPR_TECHNIQUE_EPR || EPR_VIR_EDGE_TEST
    uint4 tri = tris[pt.triangle];
    c.ta = pos[tri.x].xyz; c.tb = pos[tri.y].xyz; c.tc = pos[tri.z].xyz;
#endif
#if EPR_TECHNIQUE_EPR
    c.s = pt.pos.w;
    c.u = pt.axis_u.xyz; c.v = cross3(c.n, c.u);
    c.half_s = 0.5f * c.s * (1.0f + EPR_FOOTPRINT_SLACK);
#endif
    return c;
}

/* Splat one point into cube map k (a slot its triangle's reach mask holds); returns the texels
 * it wrote. */
EPR_INLINE uint splat_map(const points_params *pp, const splat_ctx_t *pc, uint k, global const float4 *refl,
                          global const uint4 *meta, TEXEL_BUF atlas)
{
    const points_params p = *pp;
    const splat_ctx_t c = *pc;
    float3 P = c.P, n = c.n;
    uint written = 0;
#if EPR_TECHNIQUE_EPR || EPR_VIR_EDGE_TEST
    float3 ta = c.ta, tb = c.tb, tc = c.tc;
#endif
#if EPR_TECHNIQUE_EPR
    float s = c.s, half_s = c.half_s;
    float3 u = c.u, v = c.v;
#endif
    uint4 m = meta[k];
    float3 ck = refl[k].xyz;
    float3 q = P - ck;
#if EPR_TECHNIQUE_EPR || EPR_VIR_EDGE_TEST
    /* the plane's offset from a vertex, not from the point: points are frame-relative (to
     * the eye) in float32, so a lattice point carries ~ulp(|P|) of rounding, which for
     * geometry near a center far from the eye is a large fraction of the distance */
    float nq = dot3(n, ta - ck);
#else
    float nq = dot3(n, q);
#endif
    if (nq >= 0.0f) /* faces away from this cube's center */
        return written;
    int res = (int)m.x;
    float inv = 2.0f / (float)res;
#if EPR_TECHNIQUE_EPR
    /* The footprint is the cell square clipped to the triangle: a texel is covered when its
     * center ray passes inside both, and its distance is where that ray meets the plane,
     * t = nq / dot3(n, d). */
    float ma = epr_fmax(epr_fabs(q.x), epr_fmax(epr_fabs(q.y), epr_fabs(q.z))); /* the major axis' coordinate */
    float lq = len3(q);
    /* cells overlap by a hair of their size and of the rounding of their distance */
    float hs = half_s + 1e-6f * lq;
    float rho = 1.41421356f * hs;
    /* The faces it can reach: face b (axis b, the sign of q_b) only if some point of the
     * cell's bounding sphere has |p_b| >= |p_a| for the major axis a, i.e. |q_a| - |q_b| <=
     * sqrt(2) rho (1.5 rho here, a margin for rounding): the major face, and near a seam
     * or corner its one or two neighbors. Each is done with a box of its texel centers
     * (below), which needs the whole cell in front of that face's plane: cells too large
     * for their distance (ma <= 4 rho) take the general path after this. */
    if (ma > 4.0f * rho) {
        float3 fu_w = hs * u, fv_w = hs * v;
        float reach = ma - 1.5f * rho;
        /* one call per axis, so the axis is a constant in each (the face switches fold) */
        if (epr_fabs(q.x) >= reach)
            written += splat_face_box(0, q.x < 0.0f, q, fu_w, fv_w, n, u, v, hs, nq, res, m.y, ta - ck, tb - ck,
                                      tc - ck, c.color, atlas, p.n_texels, c.sat);
        if (epr_fabs(q.y) >= reach)
            written += splat_face_box(1, q.y < 0.0f, q, fu_w, fv_w, n, u, v, hs, nq, res, m.y, ta - ck, tb - ck,
                                      tc - ck, c.color, atlas, p.n_texels, c.sat);
        if (epr_fabs(q.z) >= reach)
            written += splat_face_box(2, q.z < 0.0f, q, fu_w, fv_w, n, u, v, hs, nq, res, m.y, ta - ck, tb - ck,
                                      tc - ck, c.color, atlas, p.n_texels, c.sat);
        return written;
    }
    /* across face seams: clip the cell's corners to each face, and test each texel center
     * against the 4 square planes and 3 triangle planes through the cube center */
    float3 hu = hs * u, hv = hs * v;
    float3 corner[4] = {q - hu - hv, q + hu - hv, q + hu + hv, q - hu + hv};
    int have_planes = 0;
    float3 e[7];
    for (int f = 0; f < 6; ++f) {
        float3 fc[4];
        for (int j = 0; j < 4; ++j)
            fc[j] = face_coords(f, corner[j]);
        int4 r;
        if (!face_rect(fc, 4, res, 1e-6f * s, &r))
            continue;
        if (!have_planes) {
            e[0] = cross3(corner[0], corner[1]); e[1] = cross3(corner[1], corner[2]);
            e[2] = cross3(corner[2], corner[3]); e[3] = cross3(corner[3], corner[0]);
            triangle_planes(ta - ck, tb - ck, tc - ck, e + 4);
            have_planes = 1;
        }
        /* the planes and the normal in face f's frame (an orthonormal map keeps dot products) */
        float3 ef[7];
        for (int j = 0; j < 7; ++j)
            ef[j] = face_coords(f, e[j]);
        float3 nf = face_coords(f, n);
        uint base = m.y + (uint)f * (uint)(res * res);
        for (int y = r.z; y <= r.w; ++y) {
            float ty = ((float)y + 0.5f) * inv - 1.0f;
            for (int x = r.x; x <= r.y; ++x) {
                float tx = ((float)x + 0.5f) * inv - 1.0f;
                float3 d = (float3)(tx, ty, 1.0f); /* the texel's center ray, face coords */
                int inside = 1;
                for (int j = 0; j < 7; ++j)
                    inside &= dot3(d, ef[j]) <= 0.0f;
                float nd = dot3(nf, d);
                if (!inside || nd >= 0.0f)
                    continue;
                float dl = epr_sqrt(tx * tx + ty * ty + 1.0f);
                splat_texel(atlas, p.n_texels, base + (uint)(y * res + x), nq / nd * dl, c.color);
                ++written;
            }
        }
    }
#else
    /* VIR: the one texel under the point */
    float sc, tcc, ma;
    int f = cube_face(q, &sc, &tcc, &ma);
    int x = clamp_i((int)epr_floor(0.5f * (sc / ma + 1.0f) * (float)res), 0, res - 1);
    int y = clamp_i((int)epr_floor(0.5f * (tcc / ma + 1.0f) * (float)res), 0, res - 1);
    float3 d = face_direction(f, ((float)x + 0.5f) * inv - 1.0f, ((float)y + 0.5f) * inv - 1.0f);
#if EPR_VIR_EDGE_TEST
    /* write only if the texel's center ray sees this point's triangle: a point from a
     * silhouette triangle then cannot overwrite the farther surface the texel shows; the
     * surface it shows has its own point in the texel (VIR's spacing guarantees one) */
    float3 e[3];
    triangle_planes(ta - ck, tb - ck, tc - ck, e);
    if (dot3(d, e[0]) > 0.0f || dot3(d, e[1]) > 0.0f || dot3(d, e[2]) > 0.0f)
        return written;
#endif
    /* the distance where the texel's center ray meets the point's plane (what a ray cast
     * of the surface gives); the point's own distance if that ray misses the plane */
    float nd = dot3(n, d);
    float dist = nd < 0.0f ? nq / nd * len3(d) : len3(q);
    splat_texel(atlas, p.n_texels, m.y + (uint)f * (uint)(res * res) + (uint)(y * res + x), dist, c.color);
    ++written;
#endif
    return written;
}

#if EPR_TECHNIQUE_EPR && EPR_VECTOR_EXACT

/* axis_face_coords lane by lane: the axis as two masks (axis 0, axis 1; else 2), neg a mask */
EPR_INLINE void face_coords8(int8 is0, int8 is1, int8 neg, float8 x, float8 y, float8 z, float8 *fs, float8 *ft,
                             float8 *fm)
{
    *fs = is0 ? (neg ? z : -z) : (is1 ? x : (neg ? -x : x));
    *ft = is1 ? (neg ? -z : z) : -y;
    float8 m = is0 ? x : (is1 ? y : z);
    *fm = neg ? -m : m;
}

/* splat_map's sizing of a cell (center q relative to the cube's center, half side half_s) lane by
 * lane: its inflated half side hs, the reach threshold of its faces rch, and whether it takes the box
 * path (nonzero) rather than the general one. */
EPR_INLINE int8 cell_box8(float8 qx, float8 qy, float8 qz, float half_s, float8 *hs, float8 *rch)
{
    float8 ma = max8(fabs8(qx), max8(fabs8(qy), fabs8(qz)));
    float8 lq = sqrt8(qx * qx + qy * qy + qz * qz);
    *hs = half_s + 1e-6f * lq;
    float8 rho = 1.41421356f * *hs;
    *rch = ma - 1.5f * rho;
    return ma > 4.0f * rho;
}

/* The smallest (largest) lane, in halving steps. */
EPR_INLINE int hmin8i(int8 v)
{
    int4 a = v.lo < v.hi ? v.lo : v.hi;
    int2 b = a.lo < a.hi ? a.lo : a.hi;
    return min_i(b.x, b.y);
}
EPR_INLINE int hmax8i(int8 v)
{
    int4 a = v.lo > v.hi ? v.lo : v.hi;
    int2 b = a.lo > a.hi ? a.lo : a.hi;
    return max_i(b.x, b.y);
}

/* Which lanes of `act` have a window [i0, i1] x [j0, j1] of face `base` holding a texel the eye
 * reads: one query over the windows' union first when all lanes share the face (a run's points,
 * one map; most runs end there), then one per lane; an empty window reads nothing. */
EPR_INLINE int8 windows_read8(global const uint *sat, int8 act, i8_t base, int8 rs, int8 i0, int8 i1, int8 j0, int8 j1)
{
    int8 live = act & (i0 <= i1) & (j0 <= j1);
    if (!any8(live))
        return live;
    int b0 = hmin8i(live ? base.v : (int8)(INT_MAX));
    if (b0 == hmax8i(live ? base.v : (int8)(INT_MIN))) { /* one face of one map: the union first */
        int r = hmax8i(live ? rs : (int8)(0));
        int2 bx = (int2)(hmin8i(live ? i0 : (int8)(INT_MAX)), hmax8i(live ? i1 : (int8)(INT_MIN)));
        int2 by = (int2)(hmin8i(live ? j0 : (int8)(INT_MAX)), hmax8i(live ? j1 : (int8)(INT_MIN)));
        if (!read_in_box(sat, (uint)b0, r, bx, by))
            return (int8)(0);
    }
    i8_t on = {live}, r8 = {rs}, x0 = {i0}, x1 = {i1}, y0 = {j0}, y1 = {j1};
    for (int l = 0; l < 8; ++l)
        if (on.a[l])
            on.a[l] = read_in_box(sat, (uint)base.a[l], r8.a[l], (int2)(x0.a[l], x1.a[l]), (int2)(y0.a[l], y1.a[l]))
                          ? -1 : 0;
    return on.v;
}

/* The EPR box path of eight (point, cube map) pairs in lanes (`boxed`), the faces each cell reaches
 * (as the scalar code's per-axis calls) one a pass, the first reachable axis left in x, y, z order:
 * a 2x2 window of texel centers in vectors, a larger box to splat_face_box for that lane and face.
 * Per lane: the cell's center q and half side hs, the map's resolution rs (as float, resf, and its
 * texel step inv) and atlas offset, the triangle's plane offset nq, vertices (a, b, g) and edge
 * planes (e0, e1, e2) relative to the map's center, the color; n, u, v are the triangle's. Lanes
 * with one map and a triangle's points, or one point and eight maps, take the same expressions. */
EPR_INLINE uint splat_boxes8(int8 boxed, float8 qx, float8 qy, float8 qz, float8 hs, float8 rch, float8 nq, int8 rs,
                             float8 resf, float8 inv, int8 off, float8 ax, float8 ay, float8 az, float8 bx,
                             float8 by, float8 bz, float8 gx, float8 gy, float8 gz, float8 e0x, float8 e0y,
                             float8 e0z, float8 e1x, float8 e1y, float8 e1z, float8 e2x, float8 e2y, float8 e2z,
                             u8_t col, float3 n, float3 u, float3 v, TEXEL_BUF atlas, uint n_texels,
                             global const uint *sat)
{
    uint written = 0;
    int8 remx = boxed & (fabs8(qx) >= rch), remy = boxed & (fabs8(qy) >= rch), remz = boxed & (fabs8(qz) >= rch);
    for (int pass = 0; pass < 3; ++pass) {
        int8 is0 = remx, is1 = ~remx & remy, is2 = ~remx & ~remy & remz;
        int8 act = is0 | is1 | is2;
        if (!any8(act))
            break;
        remx &= ~is0; remy &= ~is1; remz &= ~is2;
        float8 qa = is0 ? qx : (is1 ? qy : qz);
        int8 neg = qa < 0.0f;
        float8 fs, ft, fm, us, ut, um, vs, vt, vm;
        face_coords8(is0, is1, neg, qx, qy, qz, &fs, &ft, &fm);
        face_coords8(is0, is1, neg, hs * u.x, hs * u.y, hs * u.z, &us, &ut, &um);
        face_coords8(is0, is1, neg, hs * v.x, hs * v.y, hs * v.z, &vs, &vt, &vm);
        float8 x0 = fs / fm, y0 = ft / fm;
        float8 den = 0.5f * resf / (fm - fabs8(um) - fabs8(vm));
        float8 fx = 0.5f * (x0 + 1.0f) * resf, fy = 0.5f * (y0 + 1.0f) * resf;
        float8 wx = (fabs8(us - x0 * um) + fabs8(vs - x0 * vm)) * den;
        float8 wy = (fabs8(ut - y0 * um) + fabs8(vt - y0 * vm)) * den;
        int8 i0 = max8i(__builtin_convertvector(ceil8(fx - wx - 0.5f), int8), (int8)(0));
        int8 i1 = min8i(__builtin_convertvector(floor8(fx + wx - 0.5f), int8), rs - 1);
        int8 j0 = max8i(__builtin_convertvector(ceil8(fy - wy - 0.5f), int8), (int8)(0));
        int8 j1 = min8i(__builtin_convertvector(floor8(fy + wy - 0.5f), int8), rs - 1);
        i8_t base = {off + ((is0 ? (int8)(0) : (is1 ? (int8)(2) : (int8)(4))) - neg) * rs * rs};
        if (sat) /* the lanes whose windows hold no texel the eye reads are done */
            act &= windows_read8(sat, act, base, rs, i0, i1, j0, j1);
        int8 vec = act & (i1 - i0 <= 1) & (j1 - j0 <= 1);
        /* a box of more than 2x2 centers: splat_face_box for that lane and face */
        int8 big = act & ~vec;
        if (any8(big)) {
            i8_t bg = {big}, ax8 = {is0 ? (int8)(0) : (is1 ? (int8)(1) : (int8)(2))}, ng = {neg};
            f8_t qx8 = {qx}, qy8 = {qy}, qz8 = {qz}, hs8 = {hs}, nq8 = {nq};
            f8_t a0 = {ax}, a1 = {ay}, a2 = {az}, b0 = {bx}, b1 = {by}, b2 = {bz}, c0 = {gx}, c1 = {gy}, c2 = {gz};
            i8_t rs8 = {rs}, off8 = {off};
            for (int l = 0; l < 8; ++l) {
                if (!bg.a[l])
                    continue;
                float h = hs8.a[l];
                written += splat_face_box(ax8.a[l], ng.a[l] != 0, (float3)(qx8.a[l], qy8.a[l], qz8.a[l]), h * u,
                                          h * v, n, u, v, h, nq8.a[l], rs8.a[l], (uint)off8.a[l],
                                          (float3)(a0.a[l], a1.a[l], a2.a[l]), (float3)(b0.a[l], b1.a[l], b2.a[l]),
                                          (float3)(c0.a[l], c1.a[l], c2.a[l]), col.a[l], atlas, n_texels, 0);
            }
        }
        if (!any8(vec))
            continue;
        float8 one = neg ? (float8)(-1.0f) : (float8)(1.0f);
        for (int oy = 0; oy < 2; ++oy)
            for (int ox = 0; ox < 2; ++ox) {
                int8 xi = i0 + ox, yi = j0 + oy;
                int8 valid = vec & (xi <= i1) & (yi <= j1);
                if (!any8(valid))
                    continue;
                float8 tx = (__builtin_convertvector(xi, float8) + 0.5f) * inv - 1.0f;
                float8 ty = (__builtin_convertvector(yi, float8) + 0.5f) * inv - 1.0f;
                float8 dx = is0 ? one : (is1 ? tx : (neg ? -tx : tx));
                float8 dy = is0 ? -ty : (is1 ? one : -ty);
                float8 dz = is0 ? (neg ? tx : -tx) : (is1 ? (neg ? -ty : ty) : one);
                float8 nd = n.x * dx + n.y * dy + n.z * dz;
                float8 tt = nq / nd;
                float8 rlx = tt * dx - qx, rly = tt * dy - qy, rlz = tt * dz - qz;
                float8 cu = rlx * u.x + rly * u.y + rlz * u.z, cv = rlx * v.x + rly * v.y + rlz * v.z;
                i8_t in = {valid & (nd < 0.0f) & (fabs8(cu) <= hs) & (fabs8(cv) <= hs)
                           & (dx * e0x + dy * e0y + dz * e0z <= 0.0f) & (dx * e1x + dy * e1y + dz * e1z <= 0.0f)
                           & (dx * e2x + dy * e2y + dz * e2z <= 0.0f)};
                if (!any8(in.v))
                    continue;
                f8_t dist = {tt * sqrt8(dx * dx + dy * dy + dz * dz)};
                i8_t idx = {base.v + yi * rs + xi};
                for (int l = 0; l < 8; ++l)
                    if (in.a[l]) {
                        splat_texel(atlas, n_texels, (uint)idx.a[l], dist.a[l], col.a[l]);
                        ++written;
                    }
            }
    }
    return written;
}

/* EPR: splat one point into every cube map its triangle's reach mask holds, eight maps at a time:
 * the cell's box path lane by lane in vectors with the scalar code's own expressions (the same
 * bits), one reachable face a pass (a cell near a seam takes two or three), a 2x2 window of
 * texel centers; a larger box goes to splat_face_box for that lane and face, a cell too large
 * for its distance to splat_map. Returns the texels written. */
EPR_INLINE uint splat_point_lanes(const points_params *pp, const splat_ctx_t *pc, global const uint *mask,
                                  global const float4 *refl, global const uint4 *meta, TEXEL_BUF atlas)
{
    const points_params p = *pp;
    const splat_ctx_t c = *pc;
    float3 P = c.P, n = c.n, ta = c.ta, tb = c.tb, tc = c.tc, u = c.u, v = c.v;
    float half_s = c.half_s;
    const int8 lane = (int8)(0, 1, 2, 3, 4, 5, 6, 7);
    uint written = 0;
    for (uint k0 = 0; k0 < p.n_reflectors; k0 += 8) {
        uint bits = (mask[k0 >> 5] >> (k0 & 31u)) & 0xFFu;
        if (p.n_reflectors - k0 < 8)
            bits &= (1u << (p.n_reflectors - k0)) - 1u;
        if (!bits)
            continue;
        f8_t cx, cy, cz;
        i8_t rs, off;
        for (int l = 0; l < 8; ++l) {
            uint k = k0 + (uint)l < p.n_reflectors ? k0 + (uint)l : p.n_reflectors - 1u;
            float4 r = refl[k];
            uint4 m = meta[k];
            cx.a[l] = r.x; cy.a[l] = r.y; cz.a[l] = r.z; rs.a[l] = (int)m.x; off.a[l] = (int)m.y;
        }
        int8 on = -(((int8)((int)bits) >> lane) & 1);
        float8 qx = P.x - cx.v, qy = P.y - cy.v, qz = P.z - cz.v;
        float8 ax = ta.x - cx.v, ay = ta.y - cy.v, az = ta.z - cz.v;
        float8 nq = n.x * ax + n.y * ay + n.z * az;
        int8 front = on & (nq < 0.0f);
        if (!any8(front))
            continue;
        float8 hs, rch;
        int8 box = cell_box8(qx, qy, qz, half_s, &hs, &rch);
        /* cells too large for their distance: the scalar code's general path */
        if (any8(front & ~box)) {
            i8_t general = {front & ~box};
            for (int l = 0; l < 8; ++l)
                if (general.a[l])
                    written += splat_map(&p, &c, k0 + (uint)l, refl, meta, atlas);
        }
        int8 boxed = front & box;
        if (!any8(boxed))
            continue;
        float8 resf = __builtin_convertvector(rs.v, float8);
        float8 inv = 2.0f / resf;
        /* the triangle's edge planes through each cube's center */
        float8 bx = tb.x - cx.v, by = tb.y - cy.v, bz = tb.z - cz.v;
        float8 gx = tc.x - cx.v, gy = tc.y - cy.v, gz = tc.z - cz.v;
        float8 e0x = ay * bz - az * by, e0y = az * bx - ax * bz, e0z = ax * by - ay * bx;
        float8 e1x = by * gz - bz * gy, e1y = bz * gx - bx * gz, e1z = bx * gy - by * gx;
        float8 e2x = gy * az - gz * ay, e2y = gz * ax - gx * az, e2z = gx * ay - gy * ax;
        u8_t col = {(uint8)(c.color)};
        written += splat_boxes8(boxed, qx, qy, qz, hs, rch, nq, rs.v, resf, inv, off.v, ax, ay, az, bx, by, bz, gx, gy,
                                gz, e0x, e0y, e0z, e1x, e1y, e1z, e2x, e2y, e2z, col, n, u, v, atlas, p.n_texels,
                                c.sat);
    }
    return written;
}
#endif

#if EPR_VECTOR_EXACT
/* Points of one triangle a run needs for its points to take the lanes (measured: 2 to 4 alike on
 * Table 1's frame and the kernel bench's, 8 and 1 slower on the first). */
#define SPLAT_RUN_MIN 4

/* Splat the points of one triangle (and list entry) in lanes `group` of a run (context c from any
 * of them), its cube maps one after another, the map's and the triangle's values computed once for
 * all of them. Lane by lane the scalar code's own expressions (the same bits): EPR, the cell's box
 * path, one reachable face a pass, a 2x2 window of texel centers, a larger box to splat_face_box for
 * that lane and face, a cell too large for its distance to splat_map; VIR, the texel under each
 * point. Returns the texels written. */
EPR_INLINE uint splat_group8(const points_params *pp, const splat_ctx_t *pc, global const uint *mask, f8_t px,
                             f8_t py, f8_t pz, u8_t col, uint group, global const float4 *refl,
                             global const uint4 *meta, TEXEL_BUF atlas)
{
    const points_params p = *pp;
    const splat_ctx_t c = *pc;
    uint written = 0;
    if (popcount(group) < SPLAT_RUN_MIN) { /* too few points to fill the lanes: one at a time */
        for (int l = 0; l < 8; ++l)
            if ((group >> l) & 1u) {
                splat_ctx_t cl = c;
                cl.P = (float3)(px.a[l], py.a[l], pz.a[l]); cl.color = col.a[l];
#if EPR_TECHNIQUE_EPR
                written += splat_point_lanes(&p, &cl, mask, refl, meta, atlas); /* the maps in lanes */
#else
                for (uint k = 0; k < p.n_reflectors; ++k)
                    if (serves(mask, k))
                        written += splat_map(&p, &cl, k, refl, meta, atlas);
#endif
            }
        return written;
    }
    const int8 lane = (int8)(0, 1, 2, 3, 4, 5, 6, 7);
    int8 in_group = -(((int8)((int)group) >> lane) & 1);
#if EPR_TECHNIQUE_EPR
    float3 n3 = c.n, ta = c.ta, tb = c.tb, tc = c.tc, u = c.u, v = c.v;
    float half_s = c.half_s;
    for (uint k = 0; k < p.n_reflectors; ++k) {
        if (!serves(mask, k))
            continue;
        uint4 m = meta[k];
        float3 ck = refl[k].xyz;
        float3 a = ta - ck, b = tb - ck, g = tc - ck;
        float nq = dot3(n3, a);
        if (nq >= 0.0f) /* faces away from this cube's center */
            continue;
        int res = (int)m.x;
        float resf = (float)res, inv = 2.0f / resf;
        float8 qx = px.v - ck.x, qy = py.v - ck.y, qz = pz.v - ck.z;
        float8 hs, rch;
        int8 box = cell_box8(qx, qy, qz, half_s, &hs, &rch);
        if (any8(in_group & ~box)) { /* cells too large for their distance: the scalar code's general path */
            i8_t general = {in_group & ~box};
            for (int l = 0; l < 8; ++l)
                if (general.a[l]) {
                    splat_ctx_t cl = c;
                    cl.P = (float3)(px.a[l], py.a[l], pz.a[l]); cl.color = col.a[l];
                    written += splat_map(&p, &cl, k, refl, meta, atlas);
                }
        }
        int8 boxed = in_group & box;
        if (!any8(boxed))
            continue;
        float3 e[3];
        triangle_planes(a, b, g, e);
        written += splat_boxes8(boxed, qx, qy, qz, hs, rch, (float8)(nq), (int8)(res), (float8)(resf), (float8)(inv),
                                (int8)((int)m.y), (float8)(a.x), (float8)(a.y), (float8)(a.z), (float8)(b.x),
                                (float8)(b.y), (float8)(b.z), (float8)(g.x), (float8)(g.y), (float8)(g.z),
                                (float8)(e[0].x), (float8)(e[0].y), (float8)(e[0].z), (float8)(e[1].x),
                                (float8)(e[1].y), (float8)(e[1].z), (float8)(e[2].x), (float8)(e[2].y),
                                (float8)(e[2].z), col, n3, u, v, atlas, p.n_texels, c.sat);
    }
#else
    /* VIR: the one texel under each point (splat_map's VIR path lane by lane) */
    float3 n3 = c.n;
#if EPR_VIR_EDGE_TEST
    float3 ta = c.ta, tb = c.tb, tc = c.tc;
#endif
    for (uint k = 0; k < p.n_reflectors; ++k) {
        if (!serves(mask, k))
            continue;
        uint4 m = meta[k];
        float3 ck = refl[k].xyz;
        float8 qx = px.v - ck.x, qy = py.v - ck.y, qz = pz.v - ck.z;
#if EPR_VIR_EDGE_TEST
        float3 a = ta - ck, b = tb - ck, g = tc - ck;
        float nq1 = dot3(n3, a);
        if (nq1 >= 0.0f) /* faces away from this cube's center */
            continue;
        float8 nq = (float8)(nq1);
        int8 live = in_group;
        float3 e[3];
        triangle_planes(a, b, g, e);
#else
        float8 nq = n3.x * qx + n3.y * qy + n3.z * qz;
        int8 live = in_group & ~(nq >= 0.0f);
        if (!any8(live))
            continue;
#endif
        int res = (int)m.x;
        float resf = (float)res, inv = 2.0f / resf;
        /* cube_face */
        float8 aqx = fabs8(qx), aqy = fabs8(qy), aqz = fabs8(qz);
        int8 onx = (aqx >= aqy) & (aqx >= aqz), ony = ~onx & (aqy >= aqz);
        int8 posx = qx >= 0.0f, posy = qy >= 0.0f, posz = qz >= 0.0f;
        float8 sc = onx ? (posx ? -qz : qz) : (ony ? qx : (posz ? qx : -qx));
        float8 tcc = onx ? -qy : (ony ? (posy ? qz : -qz) : -qy);
        float8 ma = onx ? aqx : (ony ? aqy : aqz);
        int8 f = onx ? (posx ? (int8)(0) : (int8)(1)) : (ony ? (posy ? (int8)(2) : (int8)(3))
                                                            : (posz ? (int8)(4) : (int8)(5)));
        int8 xi = min8i(max8i(__builtin_convertvector(floor8(0.5f * (sc / ma + 1.0f) * resf), int8), (int8)(0)),
                        (int8)(res - 1));
        int8 yi = min8i(max8i(__builtin_convertvector(floor8(0.5f * (tcc / ma + 1.0f) * resf), int8), (int8)(0)),
                        (int8)(res - 1));
        float8 tx = (__builtin_convertvector(xi, float8) + 0.5f) * inv - 1.0f;
        float8 ty = (__builtin_convertvector(yi, float8) + 0.5f) * inv - 1.0f;
        /* face_direction(f, tx, ty) */
        float8 dx = f == 0 ? (float8)(1.0f) : (f == 1 ? (float8)(-1.0f) : (f == 5 ? -tx : tx));
        float8 dy = f == 2 ? (float8)(1.0f) : (f == 3 ? (float8)(-1.0f) : -ty);
        float8 dz = f == 0 ? -tx : (f == 1 ? tx : (f == 2 ? ty : (f == 3 ? -ty : (f == 4 ? (float8)(1.0f)
                                                                                              : (float8)(-1.0f)))));
#if EPR_VIR_EDGE_TEST
        live &= ~(dx * e[0].x + dy * e[0].y + dz * e[0].z > 0.0f) & ~(dx * e[1].x + dy * e[1].y + dz * e[1].z > 0.0f)
                & ~(dx * e[2].x + dy * e[2].y + dz * e[2].z > 0.0f);
        if (!any8(live))
            continue;
#endif
        float8 nd = n3.x * dx + n3.y * dy + n3.z * dz;
        f8_t dist = {nd < 0.0f ? nq / nd * sqrt8(dx * dx + dy * dy + dz * dz) : sqrt8(qx * qx + qy * qy + qz * qz)};
        i8_t idx = {(int)m.y + f * (res * res) + yi * res + xi}, on = {live};
        for (int l = 0; l < 8; ++l)
            if (on.a[l]) {
                splat_texel(atlas, p.n_texels, (uint)idx.a[l], dist.a[l], col.a[l]);
                ++written;
            }
    }
#endif
    return written;
}

/* A run of n <= 8 consecutive points of the cloud: its points of one triangle (and list entry) at a
 * time, the triangle's values read from the first of them (the same bits in every point of it). */
EPR_INLINE uint splat_run8(const points_params *pp, global const point_t *pts, uint n, global const float4 *pos,
                           global const uint4 *tris, global const float4 *refl, global const uint4 *meta,
                           global const uint *reach, TEXEL_BUF atlas, global const uint *sat)
{
    f8_t px, py, pz;
    u8_t col;
    uint tri_of[8], entry_of[8];
    for (int l = 0; l < 8; ++l) {
        global const point_t *pt = pts + ((uint)l < n ? (uint)l : n - 1u);
        float4 at = pt->pos;
        px.a[l] = at.x; py.a[l] = at.y; pz.a[l] = at.z; col.a[l] = pt->color;
        tri_of[l] = pt->triangle; entry_of[l] = pt->entry;
    }
    uint todo = (1u << n) - 1u, written = 0;
    while (todo) {
        int l0 = (int)epr_ctz(todo);
        uint group = 0;
        for (int l = l0; l < (int)n; ++l)
            if (tri_of[l] == tri_of[l0] && entry_of[l] == entry_of[l0])
                group |= 1u << l;
        todo &= ~group;
        splat_ctx_t c = splat_context(pts[l0], pos, tris, sat);
        written += splat_group8(pp, &c, reach + entry_of[l0] * pp->mask_words, px, py, pz, col, group, refl, meta,
                                atlas);
    }
    return written;
}
#endif

/* Splat one point into every cube map its triangle's reach mask holds; returns the texels it wrote. */
EPR_INLINE uint splat_point(const points_params *pp, point_t pt, global const float4 *pos, global const uint4 *tris,
                            global const float4 *refl, global const uint4 *meta, global const uint *reach,
                            TEXEL_BUF atlas, global const uint *sat)
{
    splat_ctx_t c = splat_context(pt, pos, tris, sat);
    global const uint *mask = reach + pt.entry * pp->mask_words;
#if EPR_TECHNIQUE_EPR && EPR_SPLAT_LANES == 8 && EPR_VECTOR_EXACT
    return splat_point_lanes(pp, &c, mask, refl, meta, atlas);
#else
    uint written = 0;
    for (uint k = 0; k < pp->n_reflectors; ++k)
        if (serves(mask, k))
            written += splat_map(pp, &c, k, refl, meta, atlas);
    return written;
#endif
}

kernel void splat_points(points_params p, global const point_t *points, global const float4 *pos,
                         global const uint4 *tris, global const float4 *refl, global const uint4 *meta,
                         global const uint *reach, TEXEL_BUF atlas, global uint *texels_written,
                         global const uint *read_sat) /* EPR with p.read_mask: the read mask's face tables */
{
    global const uint *sat = EPR_TECHNIQUE_EPR && p.read_mask ? read_sat : 0;
#if EPR_SPLAT_LANES == 8
    uint i = get_global_id(0) * 8u;
    if (i >= p.n_points)
        return;
    uint run = min(8u, p.n_points - i);
#if EPR_VECTOR_EXACT
    uint written = splat_run8(&p, points + i, run, pos, tris, refl, meta, reach, atlas, sat);
#else
    uint written = 0;
    for (uint j = 0; j < run; ++j)
        written += splat_point(&p, points[i + j], pos, tris, refl, meta, reach, atlas, sat);
#endif
#else
    uint i = get_global_id(0);
    if (i >= p.n_points)
        return;
    uint written = splat_point(&p, points[i], pos, tris, refl, meta, reach, atlas, sat);
#endif
    if (written)
        atomic_add(texels_written, written);
}

/* fused: count, emit and splat in one kernel, one work item per listed triangle; the cloud never
 * goes through memory (the same points as the three-kernel path, so the same cube maps).
 * counters: [0] triangles over the cap (capped_list), [1] points, [2] texels written by points, [3] by the pairs it wrote
 * itself (pair_for_points). */
kernel void generate_splat(points_params p, global const uint2 *tri_list, global const float4 *pos,
                           global const float4 *color, global const uint4 *tris, global const float4 *refl,
                           global const uint4 *meta, global const uint *group_masks, global uint *reach,
                           TEXEL_BUF atlas, global uint *counters, global const uint *read_sat,
                           global const uint *group_reads, global const float4 *group_spheres,
                           global uint *capped_list) /* the entries over the cap (counters[0] of them) */
{
    uint j0 = get_global_id(0);
    if (j0 >= p.n_triangles)
        return;
    uint2 entry = tri_list[j0];
    uint t = entry.x;
    uint4 tri = tris[t];
    lattice_t f;
    float s = lattice_spacing(&p, pos, color, tri, group_masks + entry.y * p.mask_words, refl, meta, counters,
                              counters + 3, &f, reach + j0 * p.mask_words, atlas, read_sat,
                              group_reads + entry.y * p.mask_words, group_spheres[p.read_mask ? entry.y : 0],
                              capped_list, j0);
    if (!(s > 0.0f))
        return;
    color_ramp_t ramp = color_ramp(&f, color);
    uint rows = lattice_rows(&f, s), made = 0, written = 0;
    global const uint *sat = EPR_TECHNIQUE_EPR && p.read_mask ? read_sat : 0;
#if EPR_SPLAT_LANES == 8 && EPR_VECTOR_EXACT
    /* the points in runs of eight, as splat_points takes them (all of one triangle here) */
    f8_t px, py, pz;
    u8_t col;
    splat_ctx_t c = splat_context(lattice_point(&f, s, 0, 0, &ramp, tri.w, t, j0), pos, tris, sat);
    uint held = 0;
    global const uint *mask = reach + j0 * p.mask_words;
    for (uint j = 0; j < rows; ++j) {
        int i0;
        uint n = row_cells(&f, s, j, &i0);
        for (uint i = 0; i < n; ++i) {
            point_t pt = lattice_point(&f, s, i0 + (int)i, j, &ramp, tri.w, t, j0);
            px.a[held] = pt.pos.x; py.a[held] = pt.pos.y; pz.a[held] = pt.pos.z; col.a[held] = pt.color;
            if (++held == 8) {
                written += splat_group8(&p, &c, mask, px, py, pz, col, 0xFFu, refl, meta, atlas);
                held = 0;
            }
        }
        made += n;
    }
    if (held) {
        for (uint l = held; l < 8; ++l) { /* idle lanes: copies of a live one */
            px.a[l] = px.a[0]; py.a[l] = py.a[0]; pz.a[l] = pz.a[0]; col.a[l] = col.a[0];
        }
        written += splat_group8(&p, &c, mask, px, py, pz, col, (1u << held) - 1u, refl, meta, atlas);
    }
#else
    for (uint j = 0; j < rows; ++j) {
        int i0;
        uint n = row_cells(&f, s, j, &i0);
        for (uint i = 0; i < n; ++i)
            written += splat_point(&p, lattice_point(&f, s, i0 + (int)i, j, &ramp, tri.w, t, j0), pos,
                                   tris, refl, meta, reach, atlas, sat);
        made += n;
    }
#endif
    atomic_add(counters + 1, made);
    if (written)
        atomic_add(counters + 2, written);
}
