/* points_splat.h -- the point splats, one point a work item and its cube maps one after another:
 * VIR writes the one texel under a point (with the edge test, only if that texel's center ray
 * passes inside the point's triangle); EPR writes every texel whose center ray passes inside the
 * point's footprint, its lattice cell clipped to its triangle, at the ray's distance to the plane. */
#ifndef EPR_POINTS_SPLAT_H
#define EPR_POINTS_SPLAT_H
#include "points_common.h"

/* Relative slack of the footprint tests, so footprints of neighboring cells and triangles overlap
 * by a hair instead of leaving a crack to rounding. */
#define FOOTPRINT_SLACK 1e-4f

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
    c.ta = c.tb = c.tc = c.u = c.v = (float3)(0.0f);
    c.s = c.half_s = 0.0f;
    if (POINTS_EPR || EPR_VIR_EDGE_TEST) {
        uint4 tri = tris[pt.triangle];
        c.ta = pos[tri.x].xyz; c.tb = pos[tri.y].xyz; c.tc = pos[tri.z].xyz;
    }
    if (POINTS_EPR) {
        c.s = pt.pos.w;
        c.u = pt.axis_u.xyz; c.v = cross3(c.n, c.u);
        c.half_s = 0.5f * c.s * (1.0f + FOOTPRINT_SLACK);
    }
    return c;
}

/* Splat one point into cube map k (a slot its triangle's reach mask holds); returns the texels
 * it wrote. */
EPR_INLINE uint splat_map(const points_params *pp, const splat_ctx_t *pc, uint k,
                          global const float4 *refl, global const uint4 *meta, TEXEL_BUF atlas)
{
    const points_params p = *pp;
    const splat_ctx_t c = *pc;
    float3 P = c.P, n = c.n;
    uint written = 0;
    float3 ta = c.ta, tb = c.tb, tc = c.tc;
    float s = c.s, half_s = c.half_s;
    float3 u = c.u, v = c.v;
    uint4 m = meta[k];
    float3 ck = refl[k].xyz;
    float3 q = P - ck;
    /* with the triangle at hand, the plane's offset from a vertex, not from the point: points are
     * frame-relative (to the eye) in float32, so a lattice point carries ~ulp(|P|) of rounding,
     * which for geometry near a center far from the eye is a large fraction of the distance */
    float nq = POINTS_EPR || EPR_VIR_EDGE_TEST ? dot3(n, ta - ck) : dot3(n, q);
    if (nq >= 0.0f) /* faces away from this cube's center */
        return written;
    int res = (int)m.x;
    float inv = 2.0f / (float)res;
    if (POINTS_EPR) {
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
        return written;
    }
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
    return written + 1;
}

/* Splat one point into every cube map its triangle's reach mask holds, one map after another;
 * returns the texels it wrote. */
EPR_INLINE uint splat_point(const points_params *pp, point_t pt, global const float4 *pos,
                            global const uint4 *tris, global const float4 *refl, global const uint4 *meta,
                            global const uint *reach, TEXEL_BUF atlas, global const uint *sat)
{
    splat_ctx_t c = splat_context(pt, pos, tris, sat);
    global const uint *mask = reach + pt.entry * pp->mask_words;
    uint written = 0;
    for (uint k = 0; k < pp->n_reflectors; ++k)
        if (serves(mask, k))
            written += splat_map(pp, &c, k, refl, meta, atlas);
    return written;
}

#define SPLAT_POINTS_PARAMS                                                                               \
    points_params p, global const point_t *points, global const float4 *pos, global const uint4 *tris,  \
        global const float4 *refl, global const uint4 *meta, global const uint *reach, TEXEL_BUF atlas, \
        global uint *texels_written,                                                                    \
        global const uint *read_sat /* EPR with p.read_mask: the read mask's face tables */
#define SPLAT_POINTS_ARGS p, points, pos, tris, refl, meta, reach, atlas, texels_written, read_sat

/* One point a work item. */
EPR_INLINE void splat_points(SPLAT_POINTS_PARAMS)
{
    global const uint *sat = POINTS_EPR && p.read_mask ? read_sat : 0;
    uint i = get_global_id(0);
    if (i >= p.n_points)
        return;
    uint written = splat_point(&p, points[i], pos, tris, refl, meta, reach, atlas, sat);
    if (written)
        atomic_add(texels_written, written);
}

#endif
