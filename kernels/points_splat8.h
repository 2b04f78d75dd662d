/* points_splat8.h -- the point splats in float8 lanes (what CPUs want): a run of eight points a
 * work item, a triangle's points with its cube maps one after another, or, where fewer than
 * SPLAT_RUN_MIN of the run's points share their triangle, one point at a time (EPR: eight maps a
 * pass). Lane by lane the scalar splat's expressions (points_splat.h), so the same bits. */
#ifndef EPR_POINTS_SPLAT8_H
#define EPR_POINTS_SPLAT8_H
#include "points_splat.h"

#if EPR_VECTOR_EXACT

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

/* EPR: the lanes `in_group` (points of one triangle) splatted into its cube maps one after another,
 * the map's and the triangle's values computed once for all of them: the cell's box path, one
 * reachable face a pass, a 2x2 window of texel centers, a larger box to splat_face_box for that
 * lane and face, a cell too large for its distance to splat_map. Returns the texels written. */
EPR_INLINE uint footprints_group8(const points_params *pp, const splat_ctx_t *pc, global const uint *mask, f8_t px,
                                  f8_t py, f8_t pz, u8_t col, int8 in_group, global const float4 *refl, global const uint4 *meta,
                                  TEXEL_BUF atlas)
{
    const points_params p = *pp;
    const splat_ctx_t c = *pc;
    uint written = 0;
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
    return written;
}

/* VIR: the one texel under each point of lanes `in_group` (splat_map's VIR path lane by lane), its
 * cube maps one after another. Returns the texels written. */
EPR_INLINE uint texels_group8(const points_params *pp, const splat_ctx_t *pc, global const uint *mask, f8_t px,
                              f8_t py, f8_t pz, u8_t col, int8 in_group, global const float4 *refl, global const uint4 *meta,
                              TEXEL_BUF atlas)
{
    const points_params p = *pp;
    const splat_ctx_t c = *pc;
    uint written = 0;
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
        float8 sc, tcc, ma;
        int8 f = cube_face8(qx, qy, qz, &sc, &tcc, &ma);
        int8 xi = min8i(max8i(__builtin_convertvector(floor8(0.5f * (sc / ma + 1.0f) * resf), int8), (int8)(0)),
                        (int8)(res - 1));
        int8 yi = min8i(max8i(__builtin_convertvector(floor8(0.5f * (tcc / ma + 1.0f) * resf), int8), (int8)(0)),
                        (int8)(res - 1));
        float8 tx = (__builtin_convertvector(xi, float8) + 0.5f) * inv - 1.0f;
        float8 ty = (__builtin_convertvector(yi, float8) + 0.5f) * inv - 1.0f;
        float8 dx, dy, dz;
        face_direction8_lanes(f, tx, ty, &dx, &dy, &dz);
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
    return written;
}

/* Points of one triangle a run needs for its points to take the lanes (measured: 2 to 4 alike on
 * Table 1's frame and the kernel bench's, 8 and 1 slower on the first). */
#define SPLAT_RUN_MIN 4

/* Splat the points of one triangle (and list entry) in lanes `group` of a run (context c from any
 * of them), lane by lane the scalar code's own expressions (the same bits): footprints_group8 or
 * texels_group8. Returns the texels written. */
EPR_INLINE uint splat_group8(const points_params *pp, const splat_ctx_t *pc, global const uint *mask,
                             f8_t px, f8_t py, f8_t pz, u8_t col, uint group, global const float4 *refl,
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
                if (POINTS_EPR) {
                    written += splat_point_lanes(&p, &cl, mask, refl, meta, atlas); /* the maps in lanes */
                    continue;
                }
                for (uint k = 0; k < p.n_reflectors; ++k)
                    if (serves(mask, k))
                        written += splat_map(&p, &cl, k, refl, meta, atlas);
            }
        return written;
    }
    const int8 lane = (int8)(0, 1, 2, 3, 4, 5, 6, 7);
    int8 in_group = -(((int8)((int)group) >> lane) & 1);
    return written + (POINTS_EPR ? footprints_group8(&p, &c, mask, px, py, pz, col, in_group, refl, meta, atlas)
                          : texels_group8(&p, &c, mask, px, py, pz, col, in_group, refl, meta, atlas));
}

/* A run of n <= 8 consecutive points of the cloud: its points of one triangle (and list entry) at a
 * time, the triangle's values read from the first of them (the same bits in every point of it). */
EPR_INLINE uint splat_run8(const points_params *pp, global const point_t *pts, uint n,
                           global const float4 *pos, global const uint4 *tris, global const float4 *refl, global const uint4 *meta,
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

/* Runs of eight points a work item: in lanes where the device has them (EPR_VECTOR_EXACT), else one
 * point after another. */
EPR_INLINE void splat_points8(SPLAT_POINTS_PARAMS)
{
    global const uint *sat = POINTS_EPR && p.read_mask ? read_sat : 0;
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
    if (written)
        atomic_add(texels_written, written);
}

#endif
