/* raster.cl -- the triangle rasterizer for MVR cube faces and the eye's view.
 *
 * One work item per triangle: cull (object, back face, frustum), clip the triangle against the
 * near plane and a guard band in homogeneous space, snap to fixed point, and walk the bounding
 * box with exact integer edge functions under a top-left fill rule, so a pixel on an edge shared
 * by two triangles is drawn by exactly one. Attributes are interpolated perspective-correctly;
 * the stored distance is the Euclidean distance from the view center. */
#include "epr.h"

#ifndef EPR_VIEW_CULL
#error "EPR_VIEW_CULL is not defined: the host passes each tuning macro its program reads (-DEPR_VIEW_CULL=0 or 1)"
#endif
#ifndef EPR_CULL_BACKFACES
#error "EPR_CULL_BACKFACES is not defined: the host passes each tuning macro its program reads (-DEPR_CULL_BACKFACES=0 or 1)"
#endif
#ifndef EPR_RASTER_LANES
#error "EPR_RASTER_LANES is not defined: the host passes each tuning macro its program reads (-DEPR_RASTER_LANES=1 or 8)"
#endif
#ifndef EPR_GROUP_BACKFACE
#error "EPR_GROUP_BACKFACE is not defined: the host passes each tuning macro its program reads (-DEPR_GROUP_BACKFACE=0 or 1)"
#endif

#define MAX_CLIP 9
/* Sub-pixel bits of the fixed-point vertex snapping. */
#define SUBPIXEL_BITS 8
#define SUB ((long)1 << SUBPIXEL_BITS)
/* Guard band, in pixels beyond each side of the viewport, that clipped vertices must lie within
 * (keeps the fixed-point edge functions inside 64-bit integers). */
#define GUARD_PX 16384.0f

/* EPR_RASTER_LANES, triangles per work item: 8 (each kernel first decides in float8 lanes which of
 * its eight triangles can draw a pixel at all, with raster_triangle's own expressions, and
 * rasterizes only those: what CPUs want, where most triangles are back-facing or cover no pixel
 * center; without EPR_VECTOR_EXACT it rasterizes all eight) or 1. The host launches n/8 work items
 * for 8. */

/* EPR_VIEW_CULL 1: before its triangles, each work item tests the bounding sphere of its group of
 * eight (item_spheres, shade.cl) against the view's frustum planes and skips them all when the
 * sphere lies wholly outside one plane by a margin far above float32 rounding: then every vertex
 * lies outside it, so the per-triangle test would drop every one of them.
 * EPR_CULL_BACKFACES 1: triangles facing away from the view center are not drawn (scenes are
 * consistently wound).
 * EPR_GROUP_BACKFACE 1 (with EPR_CULL_BACKFACES): each work item also tests its group's normal cone
 * (item_cones, shade.cl) and skips all eight triangles, before gathering a vertex, when the cone
 * proves the per-triangle back-face test would drop every one of them (group_back_facing). */

EPR_INLINE long floor_div(long a, long b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

/* Whether sphere (c relative to the frame origin, radius r; r infinite: never) lies wholly
 * outside one of raster_triangle's frustum planes: X < 0, X > width W, Y < 0, Y > height W,
 * W < near, each by 1e-5 of the plane's row times the sphere's reach (the vertices' float32
 * positions lie in the sphere (item_spheres inflates it), and a row's float32 dot product with
 * one of them errs by a few ulps of that). */
EPR_INLINE int sphere_outside(const view_params *v, float4 sphere)
{
    float3 q = sphere.xyz - v->origin.xyz, rx = v->row_x.xyz, ry = v->row_y.xyz, rw = v->row_w.xyz;
    float r = sphere.w, reach = len3(q) + r;
    if (!(reach < INFINITY))
        return 0;
    float fw = (float)v->width, fh = (float)v->height;
    float lx = len3(rx), ly = len3(ry), lw = len3(rw);
    float x = dot3(rx, q), y = dot3(ry, q), w = dot3(rw, q);
    return x + lx * r < -1e-5f * lx * reach
           || x - fw * w - (lx + fw * lw) * r > 1e-5f * (lx + fw * lw) * reach
           || y + ly * r < -1e-5f * ly * reach
           || y - fh * w - (ly + fh * lw) * r > 1e-5f * (ly + fh * lw) * reach
           || w + lw * r < v->near - 1e-5f * lw * reach;
}

#if EPR_GROUP_BACKFACE && EPR_CULL_BACKFACES
/* Whether every triangle of a group is certainly back-facing from the view center o: the float32
 * test f = dot3(cross3(q1 - q0, q2 - q0), q0) >= 0 (q = vertex - o) would drop each one.
 * sphere (c, r): item_spheres' bound of the group (r infinite: never); cone[0] = (a, sin(A/2)),
 * cone[1] = (k1, k2, sE, T) from item_cones: the exact face normal n_i of each triangle (the float32
 * matrix applied to its float32 local vertices) lies within angle A of the unit axis a,
 * L_i / |n_i| <= k1 and L_i^2 / |n_i| <= k2 (L_i its longest edge; k1 0: never), sE bounds the
 * object's scale times its vertices' distance from its origin, and T their distance from the plane
 * through c normal to a.
 * Exact values: with D = |c - o| and beta the angle between a and c - o, and every vertex within r'
 * of c, unit n_i . (v0 - o) = n_i . (c - o) + a . (v0 - c) + (n_i - a) . (v0 - c)
 * >= D cos(beta + A) - T - 2 sin(A/2) r' = h (1e-4 r' more for the axis' turn under a matrix only
 * near a similarity). The float32 vertices differ from the exact ones by delta: transform_shade's
 * 4-term dot products err by <= 4 ulps of |row| |l| + |t| <= |c| + 2 sE per coordinate
 * (sqrt(3) 4 2^-24 < 5e-7), subtracting o by one ulp of the reach R (1.2e-7). That moves f by at
 * most 4 delta L_i R + delta L_i^2 (|q| <= R = D + r'), and its float32 evaluation (no contraction)
 * errs by ~12 ulps of |e1| |e2| |q0| <= L_i^2 R (4e-6 used). So
 * h > 2 (4 delta R k1 + delta k2 + 4e-6 R k2) makes every computed f positive; h itself is
 * evaluated to a few ulps of R (1e-5 R subtracted). */
EPR_INLINE int group_back_facing(const view_params *v, float4 sphere, global const float4 *cone)
{
    float r = sphere.w;
    if (!(r < INFINITY))
        return 0;
    float4 c0 = cone[0], c1 = cone[1];
    if (!(c1.x > 0.0f))
        return 0;
    float3 q = sphere.xyz - v->origin.xyz, a = c0.xyz;
    float sh = c0.w, cos_a = 1.0f - 2.0f * sh * sh, sin_a = 2.0f * sh * epr_sqrt(1.0f - sh * sh);
    float D = len3(q);
    float delta = 5e-7f * (len3(sphere.xyz) + 2.0f * c1.z) + 1.2e-7f * (D + r);
    float rr = r + 2.0f * delta, R = D + rr;
    float h = dot3(a, q) * cos_a - len3(cross3(a, q)) * sin_a - c1.w - (2.0f * sh + 1e-4f) * rr - delta - 1e-5f * R;
    return h > 2.0f * (4.0f * delta * R * c1.x + delta * c1.y + 4e-6f * R * c1.y);
}
#endif

/* Signed distance of q to clip plane k (>= 0 is inside). Linear in q, so clipping q linearly
 * clips the homogeneous coordinates consistently. */
EPR_INLINE float3 clip_coords(const view_params *v, float3 q)
{
    return (float3)(dot3(v->row_x.xyz, q), dot3(v->row_y.xyz, q), dot3(v->row_w.xyz, q));
}

/* The same from clip coordinates h = (X, Y, W). */
EPR_INLINE float clip_dist(const view_params *v, int k, float3 h)
{
    float X = h.x, Y = h.y, W = h.z;
    switch (k) {
    case 0: return W - v->near;
    case 1: return X + GUARD_PX * W;
    case 2: return ((float)v->width + GUARD_PX) * W - X;
    case 3: return Y + GUARD_PX * W;
    default: return ((float)v->height + GUARD_PX) * W - Y;
    }
}

EPR_INLINE float plane_dist(const view_params *v, int k, float3 q)
{
    return clip_dist(v, k, clip_coords(v, q));
}

/* Sutherland-Hodgman against one plane. The intersection of an edge is always computed from its
 * inside end, so two triangles sharing the edge produce bit-identical clipped vertices. */
EPR_INLINE int clip_polygon(const view_params *v, int k, int n, float3 *q, float3 *c, float3 *tq, float3 *tc)
{
    int m = 0;
    for (int i = 0; i < n; ++i) {
        int j = (i + 1 == n) ? 0 : i + 1;
        float di = plane_dist(v, k, q[i]), dj = plane_dist(v, k, q[j]);
        if (di >= 0.0f) {
            tq[m] = q[i]; tc[m] = c[i]; ++m;
        }
        if ((di >= 0.0f) != (dj >= 0.0f)) {
            /* from the inside end a toward the outside end b */
            float3 qa = di >= 0.0f ? q[i] : q[j], qb = di >= 0.0f ? q[j] : q[i];
            float3 ca = di >= 0.0f ? c[i] : c[j], cb = di >= 0.0f ? c[j] : c[i];
            float da = di >= 0.0f ? di : dj, db = di >= 0.0f ? dj : di;
            float t = da / (da - db);
            tq[m] = qa + t * (qb - qa); tc[m] = ca + t * (cb - ca); ++m;
        }
    }
    for (int i = 0; i < m; ++i) { q[i] = tq[i]; c[i] = tc[i]; }
    return m;
}

/* An edge a->b of a positively oriented triangle owns the pixels exactly on it iff it is a
 * "top" or "left" edge in this orientation. Of the two directions of a shared edge exactly one
 * qualifies, so the neighbors never both draw (or both skip) a pixel on it. */
EPR_INLINE int owns_edge(long ax, long ay, long bx, long by)
{
    long dx = bx - ax, dy = by - ay;
    return dy < 0 || (dy == 0 && dx > 0);
}

EPR_INLINE void raster_subtriangle(const view_params *v, TEXEL_BUF out, uint payload_id, int use_id,
                               long2 s0, long2 s1, long2 s2, float3 q0, float3 q1, float3 q2,
                               float3 c0, float3 c1, float3 c2)
{
    long area = (s1.x - s0.x) * (s2.y - s0.y) - (s1.y - s0.y) * (s2.x - s0.x);
    if (area == 0)
        return;
    if (area < 0) { /* orient positively so one fill rule serves every view's handedness */
        long2 ts = s1; s1 = s2; s2 = ts;
        float3 t = q1; q1 = q2; q2 = t;
        t = c1; c1 = c2; c2 = t;
        area = -area;
    }
    long minx = min_l(s0.x, min_l(s1.x, s2.x)), maxx = max_l(s0.x, max_l(s1.x, s2.x));
    long miny = min_l(s0.y, min_l(s1.y, s2.y)), maxy = max_l(s0.y, max_l(s1.y, s2.y));
    /* pixel x covers the sample point x*SUB + SUB/2 */
    long x0 = -floor_div(-(minx - SUB / 2), SUB), x1 = floor_div(maxx - SUB / 2, SUB);
    long y0 = -floor_div(-(miny - SUB / 2), SUB), y1 = floor_div(maxy - SUB / 2, SUB);
    x0 = max_l(x0, 0L); y0 = max_l(y0, 0L);
    x1 = min_l(x1, (long)v->width - 1); y1 = min_l(y1, (long)v->height - 1);
    if (x0 > x1 || y0 > y1)
        return;
    /* edge i is opposite vertex i: E_i(p) = cross(b - a, p - a) for edge a->b (edges s1->s2,
     * s2->s0, s0->s1); scalars, not arrays, so the pixel loop keeps them in registers */
    long bias0 = owns_edge(s1.x, s1.y, s2.x, s2.y) ? 0 : -1, bias1 = owns_edge(s2.x, s2.y, s0.x, s0.y) ? 0 : -1,
         bias2 = owns_edge(s0.x, s0.y, s1.x, s1.y) ? 0 : -1;
    /* perspective-correct weights need each vertex's depth along the view axis */
    float w0 = dot3(v->row_w.xyz, q0), w1 = dot3(v->row_w.xyz, q1), w2 = dot3(v->row_w.xyz, q2);
    float inv_area = 1.0f / (float)area;
    /* per vertex, not per pixel: one multiply a pixel for each weight instead of a division */
    float k0 = inv_area / w0, k1 = inv_area / w1, k2 = inv_area / w2;
    long step0 = -(s2.y - s1.y) * SUB, step1 = -(s0.y - s2.y) * SUB, step2 = -(s1.y - s0.y) * SUB;
    for (long y = y0; y <= y1; ++y) {
        long py = y * SUB + SUB / 2;
        long px = x0 * SUB + SUB / 2;
        long e0 = (s2.x - s1.x) * (py - s1.y) - (s2.y - s1.y) * (px - s1.x);
        long e1 = (s0.x - s2.x) * (py - s2.y) - (s0.y - s2.y) * (px - s2.x);
        long e2 = (s1.x - s0.x) * (py - s0.y) - (s1.y - s0.y) * (px - s0.x);
        for (long x = x0; x <= x1; ++x) {
            if (e0 + bias0 >= 0 && e1 + bias1 >= 0 && e2 + bias2 >= 0) {
                /* screen barycentrics -> perspective-correct ones; their sum before normalizing
                 * is 1 / the depth along the view axis at the pixel */
                float l0 = (float)e0 * k0, l1 = (float)e1 * k1, l2 = (float)e2 * k2;
                float s = 1.0f / (l0 + l1 + l2);
                uint idx = v->out_offset + (uint)y * (uint)v->width + (uint)x;
                if (use_id) {
                    /* the eye: that depth orders the surfaces along a pixel's ray as their distances do,
                     * and the composite recomputes the hit from the triangle id */
                    texel_min(out, v->n_texels, idx, s, payload_id);
                } else {
                    /* a cube face: the distance from the cube's center, which all six faces and
                     * the point techniques share */
                    l0 *= s; l1 *= s; l2 *= s;
                    float3 q = l0 * q0 + l1 * q1 + l2 * q2;
                    texel_min(out, v->n_texels, idx, len3(q), pack_rgba8(l0 * c0 + l1 * c1 + l2 * c2));
                }
            }
            e0 += step0; e1 += step1; e2 += step2;
        }
    }
}

EPR_INLINE void raster_triangle(const view_params *v, uint t, global const float4 *pos,
                            global const float4 *color, global const uint4 *tris,
                            TEXEL_BUF out, int use_id)
{
    uint4 tri = tris[t];
    if (tri.w == v->skip_object)
        return;
    float3 o = v->origin.xyz;
    float3 q[MAX_CLIP], c[MAX_CLIP], tq[MAX_CLIP], tc[MAX_CLIP];
    q[0] = pos[tri.x].xyz - o; q[1] = pos[tri.y].xyz - o; q[2] = pos[tri.z].xyz - o;
#if EPR_CULL_BACKFACES
    /* front faces wind counter-clockwise seen from the view center */
    if (dot3(cross3(q[1] - q[0], q[2] - q[0]), q[0]) >= 0.0f)
        return;
#endif
    /* frustum culling: drop the triangle if all three vertices are outside one viewport plane;
     * note which clip planes (near, guard band) some vertex is outside of */
    int out_mask = 0x1f, clip_mask = 0;
    float3 h[MAX_CLIP];
    for (int i = 0; i < 3; ++i) {
        h[i] = clip_coords(v, q[i]);
        float X = h[i].x, Y = h[i].y, W = h[i].z;
        int m = (W < v->near) | ((X < 0.0f) << 1) | ((X > (float)v->width * W) << 2) |
                ((Y < 0.0f) << 3) | ((Y > (float)v->height * W) << 4);
        out_mask &= m;
    }
    if (out_mask)
        return;
    for (int i = 0; i < 3; ++i)
        for (int k = 0; k < 5; ++k)
            clip_mask |= (clip_dist(v, k, h[i]) < 0.0f) << k;
    if (use_id) {
        c[0] = c[1] = c[2] = (float3)(0.0f);
    } else {
        c[0] = color[tri.x].xyz; c[1] = color[tri.y].xyz; c[2] = color[tri.z].xyz;
    }
    int n = 3;
    if (clip_mask) { /* the common case, all inside, skips this */
        for (int k = 0; k < 5 && n >= 3; ++k) {
            /* only clip against planes some vertex is outside of */
            int any_out = 0;
            for (int i = 0; i < n; ++i)
                any_out |= plane_dist(v, k, q[i]) < 0.0f;
            if (any_out)
                n = clip_polygon(v, k, n, q, c, tq, tc);
        }
        if (n < 3)
            return;
        for (int i = 0; i < n; ++i)
            h[i] = clip_coords(v, q[i]);
    }
    long2 s[MAX_CLIP];
    for (int i = 0; i < n; ++i) {
        float X = h[i].x / h[i].z, Y = h[i].y / h[i].z;
        s[i] = (long2)((long)epr_rint(X * (float)SUB), (long)epr_rint(Y * (float)SUB));
    }
    for (int i = 1; i + 1 < n; ++i)
        raster_subtriangle(v, out, t, use_id, s[0], s[i], s[i + 1], q[0], q[i], q[i + 1], c[0], c[i], c[i + 1]);
}

#if EPR_RASTER_LANES == 8 && EPR_VECTOR_EXACT
/* Which of triangles t0 .. t0+7 raster_triangle would draw anything for (nonzero lanes): not the
 * skipped object, front-facing, not outside one viewport plane, and either clipped (those are
 * left to it) or with a pixel center inside their snapped bounding box. Lane by lane the same
 * expressions, so a triangle dropped here is one it would draw nothing for. The snapped
 * coordinates of an unclipped triangle lie within the guard band, |x| < 2^23, so the box is
 * exact in 32-bit integers (raster_triangle uses 64). */
EPR_INLINE int8 raster_live8(const view_params *v, uint t0, global const float4 *pos, global const uint4 *tris,
                             i8_t *clipped_out, i8_t *ix, i8_t *iy)
{
    f8_t ax, ay, az, bx, by, bz, cx, cy, cz;
    i8_t obj;
    for (int l = 0; l < 8; ++l) {
        uint t = t0 + (uint)l < v->n_triangles ? t0 + (uint)l : v->n_triangles - 1u;
        uint4 tri = tris[t];
        float4 a = pos[tri.x], b = pos[tri.y], c = pos[tri.z];
        ax.a[l] = a.x; ay.a[l] = a.y; az.a[l] = a.z;
        bx.a[l] = b.x; by.a[l] = b.y; bz.a[l] = b.z;
        cx.a[l] = c.x; cy.a[l] = c.y; cz.a[l] = c.z;
        obj.a[l] = (int)tri.w;
    }
    int8 live = ((int8)(0, 1, 2, 3, 4, 5, 6, 7) < (int8)((int)(v->n_triangles - t0))) & (obj.v != (int8)((int)v->skip_object));
    float3 o = v->origin.xyz;
    float8 q0x = ax.v - o.x, q0y = ay.v - o.y, q0z = az.v - o.z;
    float8 q1x = bx.v - o.x, q1y = by.v - o.y, q1z = bz.v - o.z;
    float8 q2x = cx.v - o.x, q2y = cy.v - o.y, q2z = cz.v - o.z;
#if EPR_CULL_BACKFACES
    float8 e1x = q1x - q0x, e1y = q1y - q0y, e1z = q1z - q0z, e2x = q2x - q0x, e2y = q2y - q0y, e2z = q2z - q0z;
    float8 crx = e1y * e2z - e1z * e2y, cry = e1z * e2x - e1x * e2z, crz = e1x * e2y - e1y * e2x;
    live &= ~(crx * q0x + cry * q0y + crz * q0z >= 0.0f);
#endif
    float3 rx = v->row_x.xyz, ry = v->row_y.xyz, rw = v->row_w.xyz;
    float8 X0 = rx.x * q0x + rx.y * q0y + rx.z * q0z, Y0 = ry.x * q0x + ry.y * q0y + ry.z * q0z,
           W0 = rw.x * q0x + rw.y * q0y + rw.z * q0z;
    float8 X1 = rx.x * q1x + rx.y * q1y + rx.z * q1z, Y1 = ry.x * q1x + ry.y * q1y + ry.z * q1z,
           W1 = rw.x * q1x + rw.y * q1y + rw.z * q1z;
    float8 X2 = rx.x * q2x + rx.y * q2y + rx.z * q2z, Y2 = ry.x * q2x + ry.y * q2y + ry.z * q2z,
           W2 = rw.x * q2x + rw.y * q2y + rw.z * q2z;
    float fw = (float)v->width, fh = (float)v->height, near = v->near;
    int8 outside = ((W0 < near) & (W1 < near) & (W2 < near)) | ((X0 < 0.0f) & (X1 < 0.0f) & (X2 < 0.0f))
                   | ((X0 > fw * W0) & (X1 > fw * W1) & (X2 > fw * W2)) | ((Y0 < 0.0f) & (Y1 < 0.0f) & (Y2 < 0.0f))
                   | ((Y0 > fh * W0) & (Y1 > fh * W1) & (Y2 > fh * W2));
    live &= ~outside;
#define RCLIPPED(X, Y, W) ((W - near < 0.0f) | (X + GUARD_PX * W < 0.0f) | ((fw + GUARD_PX) * W - X < 0.0f) \
                           | (Y + GUARD_PX * W < 0.0f) | ((fh + GUARD_PX) * W - Y < 0.0f))
    int8 clipped = RCLIPPED(X0, Y0, W0) | RCLIPPED(X1, Y1, W1) | RCLIPPED(X2, Y2, W2);
#undef RCLIPPED
    /* snapped coordinates, as raster_triangle's; clipped lanes get 0 (their box is not used) */
    f8_t sx[3], sy[3];
    sx[0].v = X0 / W0; sy[0].v = Y0 / W0;
    sx[1].v = X1 / W1; sy[1].v = Y1 / W1;
    sx[2].v = X2 / W2; sy[2].v = Y2 / W2;
    i8_t cl = {clipped};
    *clipped_out = cl;
    for (int i = 0; i < 3; ++i)
        for (int l = 0; l < 8; ++l) {
            ix[i].a[l] = cl.a[l] ? 0 : (int)epr_rint(sx[i].a[l] * (float)SUB);
            iy[i].a[l] = cl.a[l] ? 0 : (int)epr_rint(sy[i].a[l] * (float)SUB);
        }
    const int sub = 1 << SUBPIXEL_BITS;
    int8 minx = min8i(ix[0].v, min8i(ix[1].v, ix[2].v)), maxx = max8i(ix[0].v, max8i(ix[1].v, ix[2].v));
    int8 miny = min8i(iy[0].v, min8i(iy[1].v, iy[2].v)), maxy = max8i(iy[0].v, max8i(iy[1].v, iy[2].v));
    /* floor_div by a power of two is an arithmetic shift */
    int8 x0 = max8i(-((-(minx - sub / 2)) >> SUBPIXEL_BITS), (int8)(0));
    int8 x1 = min8i((maxx - sub / 2) >> SUBPIXEL_BITS, (int8)(v->width - 1));
    int8 y0 = max8i(-((-(miny - sub / 2)) >> SUBPIXEL_BITS), (int8)(0));
    int8 y1 = min8i((maxy - sub / 2) >> SUBPIXEL_BITS, (int8)(v->height - 1));
    return live & (clipped | ((x0 <= x1) & (y0 <= y1)));
}
#endif

/* One work item's triangles: EPR_RASTER_LANES of them (8: those raster_live8 keeps, the unclipped
 * ones straight from its snapped vertices, the clipped ones through raster_triangle). */
EPR_INLINE void raster_work_item(const view_params *v, global const float4 *pos, global const float4 *color,
                                 global const uint4 *tris, TEXEL_BUF out, int use_id, global const float4 *items,
                                 global const float4 *cones)
{
#if EPR_RASTER_LANES == 8
    uint t0 = 8u * get_global_id(0);
    if (t0 >= v->n_triangles)
        return;
#if EPR_VIEW_CULL
    if (sphere_outside(v, items[t0 >> 3]))
        return;
#endif
#if EPR_GROUP_BACKFACE && EPR_CULL_BACKFACES
    if (group_back_facing(v, items[t0 >> 3], cones + 2u * (t0 >> 3)))
        return;
#endif
#if EPR_VECTOR_EXACT
    i8_t clipped, ix[3], iy[3];
    i8_t live = {raster_live8(v, t0, pos, tris, &clipped, ix, iy)};
#endif
    for (int l = 0; l < 8 && t0 + (uint)l < v->n_triangles; ++l) {
#if EPR_VECTOR_EXACT
        if (!live.a[l])
            continue;
        if (!clipped.a[l]) {
            /* what raster_triangle would do with it: the cull's own snapped vertices (the same bits) */
            uint t = t0 + (uint)l;
            uint4 tri = tris[t];
            float3 o = v->origin.xyz;
            float3 q0 = pos[tri.x].xyz - o, q1 = pos[tri.y].xyz - o, q2 = pos[tri.z].xyz - o;
            float3 c0 = (float3)(0.0f), c1 = c0, c2 = c0;
            if (!use_id) {
                c0 = color[tri.x].xyz; c1 = color[tri.y].xyz; c2 = color[tri.z].xyz;
            }
            raster_subtriangle(v, out, t, use_id, (long2)((long)ix[0].a[l], (long)iy[0].a[l]),
                               (long2)((long)ix[1].a[l], (long)iy[1].a[l]), (long2)((long)ix[2].a[l], (long)iy[2].a[l]),
                               q0, q1, q2, c0, c1, c2);
            continue;
        }
#endif
        raster_triangle(v, t0 + (uint)l, pos, color, tris, out, use_id);
    }
#else
    uint t = get_global_id(0);
#if EPR_VIEW_CULL
    if (t < v->n_triangles && sphere_outside(v, items[t >> 3]))
        return;
#endif
#if EPR_GROUP_BACKFACE && EPR_CULL_BACKFACES
    if (t < v->n_triangles && group_back_facing(v, items[t >> 3], cones + 2u * (t >> 3)))
        return;
#endif
    if (t < v->n_triangles)
        raster_triangle(v, t, pos, color, tris, out, use_id);
#endif
}

/* Cube faces: the payload is the interpolated shaded color (RGBA8). Its work items diverge (most
 * leave at the cull; the others loop over boxes of any size): EPR_SCALAR_ITEMS (epr.h). */
kernel EPR_SCALAR_ITEMS void raster_color(view_params v, global const float4 *pos, global const float4 *color,
                         global const uint4 *tris, TEXEL_BUF out,
                         global const float4 *items, /* per eight triangles: item_spheres' bound */
                         global const float4 *cones) /* ... and item_cones' normal cone (two each) */
{
    raster_work_item(&v, pos, color, tris, out, 0, items, cones);
}

/* The eye's view: the payload is the triangle id (shading is deferred to the composite), the
 * distance the depth along the view axis (raster_subtriangle). */
kernel void raster_id(view_params v, global const float4 *pos, global const uint4 *tris, TEXEL_BUF out,
                      global const float4 *items, /* per eight triangles: item_spheres' bound */
                      global const float4 *cones) /* ... and item_cones' normal cone (two each) */
{
    raster_work_item(&v, pos, pos, tris, out, 1, items, cones);
}
