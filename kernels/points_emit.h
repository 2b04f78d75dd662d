/* points_emit.h -- emit_points: per listed triangle, the points of its lattice (its cells' centers;
 * VIR's clamped to the triangle), a row at a time, in float8 lanes where the device has them;
 * lattice_point is also what the fused path makes each point with. */
#ifndef EPR_POINTS_EMIT_H
#define EPR_POINTS_EMIT_H
#include "points_lattice.h"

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
EPR_INLINE point_t lattice_point(const lattice_t *f, float s, int i, uint j, const color_ramp_t *ramp,
                                 uint object, uint t, uint entry)
{
    float2 q = (float2)(((float)i + 0.5f) * s, ((float)j + 0.5f) * s);
    /* the color (and, for VIR, the position) of the cell's nearest point of the triangle */
    float2 qc = clamp_to_triangle(q, f->L, f->h, f->cu);
    float3 c = ramp->ca + qc.x * ramp->gx + qc.y * ramp->gy;
    /* EPR: the footprint cell's center (the footprint is clipped to the triangle); VIR writes the
     * texel under a point of the triangle itself */
    float2 at = POINTS_EPR ? q : qc;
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
EPR_INLINE void emit_row8(const lattice_t *f, float s, int i0, uint n, uint j, const color_ramp_t *ramp,
                          uint object, uint t, uint entry, global point_t *out)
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
        float8 atx = POINTS_EPR ? x : cx, aty = POINTS_EPR ? (float8)(y) : cy;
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

#define EMIT_POINTS_PARAMS                                                                                 \
    points_params p, global const uint2 *tri_list, global const float4 *pos, global const float4 *color, \
        global const uint4 *tris, global const uint *offsets, global const float *spacing, global point_t *points
#define EMIT_POINTS_ARGS p, tri_list, pos, color, tris, offsets, spacing, points

EPR_INLINE void emit_points(EMIT_POINTS_PARAMS)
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

#endif
