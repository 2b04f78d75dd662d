/* points_direct.h -- EPR's (triangle, cube map) pair test in count_points: what a pair leaves to
 * its points (PAIR_*). A pair whose texel centers fit a small box is written here directly
 * (direct texels: each center ray inside the triangle's edge planes, at the splat's distance,
 * colored at the hit), one no center can see is dropped (the reach cull), one whose box the eye
 * does not read is left unread (the read mask). */
#ifndef EPR_POINTS_DIRECT_H
#define EPR_POINTS_DIRECT_H
#include "points_common.h"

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
EPR_OUTLINE uint direct_box(int f, int2 rx, int2 ry, int res, uint map_offset, float3 n, float nq, const float3 *e,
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
            float8 dx, dy, dz;
            face_direction8(f, tx, (float8)(ty), &dx, &dy, &dz);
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

/* A pair whose vertices span faces (or one touches the center): per face, the box of texel
 * centers of the triangle's part in front of the plane ma = eps (face_rect, widened a texel for
 * the projection's rounding), eps half its distance from the center: a center ray that sees it
 * hits it at some p with ma(p) >= |p| / sqrt(3) >= dist / sqrt(3) > eps, so inside that part.
 * Boxes of at most EPR_DIRECT_CENTERS centers in all are written here, each face's centers with
 * their own directions (direct_box: the same test and distance as a same-face pair's); more are
 * the points', unless (read mask) the eye reads none of the boxes. A triangle through the cube
 * center is the points'. */
EPR_OUTLINE int pair_across_faces(float3 a, float3 b, float3 c, float3 n, float nq, int res, uint map_offset,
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
