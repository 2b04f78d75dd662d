/* shade.cl -- once per frame: object-local vertices to frame-relative world space, and
 * per-vertex diffuse + ambient shading from the scene's one point light: every full mesh, then
 * the levels of detail the frame samples. */
#include "epr.h"

/* xform holds 3 float4 rows per object: the model matrix (already relative to the frame
 * origin, composed in float64 on the host); nxform the rows of its inverse transpose. */
EPR_INLINE void shade_vertex(const shade_params *pp, uint i, global const float4 *local_pos,
                             global const float4 *local_nrm, global const uint *vertex_object,
                             global const float4 *xform, global const float4 *nxform, global const float4 *albedo,
                             global float4 *out_pos, global float4 *out_nrm, global float4 *out_color)
{
    const shade_params p = *pp;
    uint o = vertex_object[i];
    float4 v = (float4)(local_pos[i].xyz, 1.0f);
    float4 n = (float4)(local_nrm[i].xyz, 0.0f);
    float3 wp = (float3)(dot4(xform[3 * o], v), dot4(xform[3 * o + 1], v), dot4(xform[3 * o + 2], v));
    float3 wn = (float3)(dot4(nxform[3 * o], n), dot4(nxform[3 * o + 1], n), dot4(nxform[3 * o + 2], n));
    float len = len3(wn);
    /* a zero normal (degenerate mesh spot) shades as ambient only instead of NaN */
    wn = len > 0.0f ? wn / len : (float3)(0.0f);
    float3 l = p.light_pos.xyz - wp;
    float ll = len3(l);
    float lambert = ll > 0.0f ? epr_fmax(dot3(wn, l / ll), 0.0f) : 0.0f;
    float3 c = albedo[o].xyz * p.light_color.xyz * (p.ambient + (1.0f - p.ambient) * lambert);
    out_pos[i] = (float4)(wp, 1.0f);
    out_nrm[i] = (float4)(wn, 0.0f);
    out_color[i] = (float4)(c, 1.0f);
}

#if EPR_VECTOR_EXACT
/* Eight float4s (xyzw each) as four float8s of their x, y, z and w. */
EPR_INLINE void load_soa8(global const float4 *p, float8 *x, float8 *y, float8 *z)
{
    float16 a = *(global const float16 *)p, b = *(global const float16 *)(p + 4);
    *x = (float8)(a.s048c, b.s048c);
    *y = (float8)(a.s159d, b.s159d);
    *z = (float8)(a.s26ae, b.s26ae);
}

EPR_INLINE void store_aos8(global float4 *p, float8 x, float8 y, float8 z, float w)
{
    *(global float16 *)p = (float16)(x.s0, y.s0, z.s0, w, x.s1, y.s1, z.s1, w, x.s2, y.s2, z.s2, w,
                                     x.s3, y.s3, z.s3, w);
    *(global float16 *)(p + 4) = (float16)(x.s4, y.s4, z.s4, w, x.s5, y.s5, z.s5, w, x.s6, y.s6, z.s6, w,
                                           x.s7, y.s7, z.s7, w);
}

/* shade_vertex for vertices i0 .. i0+7 of one object o, in float8 lanes with its expressions
 * lane by lane (the same bits): its divisions and square roots are most of its time. */
EPR_INLINE void shade_vertices8(const shade_params *pp, uint i0, uint o, global const float4 *local_pos,
                                global const float4 *local_nrm, global const float4 *xform,
                                global const float4 *nxform, global const float4 *albedo, global float4 *out_pos,
                                global float4 *out_nrm, global float4 *out_color)
{
    const shade_params p = *pp;
    float8 vx, vy, vz, nx, ny, nz;
    load_soa8(local_pos + i0, &vx, &vy, &vz);
    load_soa8(local_nrm + i0, &nx, &ny, &nz);
    /* dot4(row, (v, 1)) and dot4(row, (n, 0)), summed in dot4's order */
    float8 wp[3], wn[3];
    for (int r = 0; r < 3; ++r) {
        float4 m = xform[3 * o + r], w = nxform[3 * o + r];
        wp[r] = m.x * vx + m.y * vy + m.z * vz + m.w * 1.0f;
        wn[r] = w.x * nx + w.y * ny + w.z * nz + w.w * 0.0f;
    }
    float8 len = sqrt8(wn[0] * wn[0] + wn[1] * wn[1] + wn[2] * wn[2]);
    int8 pos_len = len > 0.0f;
    float8 n0 = pos_len ? wn[0] / len : (float8)(0.0f), n1 = pos_len ? wn[1] / len : (float8)(0.0f),
           n2 = pos_len ? wn[2] / len : (float8)(0.0f);
    float8 l0 = p.light_pos.x - wp[0], l1 = p.light_pos.y - wp[1], l2 = p.light_pos.z - wp[2];
    float8 ll = sqrt8(l0 * l0 + l1 * l1 + l2 * l2);
    float8 dl = n0 * (l0 / ll) + n1 * (l1 / ll) + n2 * (l2 / ll);
    float8 lambert = ll > 0.0f ? (dl > 0.0f ? dl : (float8)(0.0f)) : (float8)(0.0f);
    float8 shade = p.ambient + (1.0f - p.ambient) * lambert;
    float4 al = albedo[o];
    store_aos8(out_pos + i0, wp[0], wp[1], wp[2], 1.0f);
    store_aos8(out_nrm + i0, n0, n1, n2, 0.0f);
    store_aos8(out_color + i0, al.x * p.light_color.x * shade, al.y * p.light_color.y * shade,
               al.z * p.light_color.z * shade, 1.0f);
}
#endif

/* Vertices 0 .. n_vertices - 1 (every full mesh), eight a work item. */
kernel void transform_shade(shade_params p,
                            global const float4 *local_pos,   /* xyz object-local position */
                            global const float4 *local_nrm,   /* xyz object-local unit normal */
                            global const uint *vertex_object, /* object index per vertex */
                            global const float4 *xform,       /* 3 rows per object */
                            global const float4 *nxform,      /* 3 rows per object */
                            global const float4 *albedo,      /* rgb per object */
                            global float4 *out_pos,           /* xyz world, relative to frame origin */
                            global float4 *out_nrm,           /* xyz unit world normal */
                            global float4 *out_color)         /* rgb shaded linear color */
{
    uint i0 = 8u * get_global_id(0);
    if (i0 >= p.n_vertices)
        return;
#if EPR_VECTOR_EXACT
    /* vertices are stored object by object: eight of one object share its matrices */
    uint8 objs = p.n_vertices - i0 >= 8u ? *(global const uint8 *)(vertex_object + i0) : (uint8)(0u);
    int8 same = objs == (uint8)(objs.s0);
    int4 s4 = same.lo & same.hi;
    if (p.n_vertices - i0 >= 8u && (s4.x & s4.y & s4.z & s4.w)) {
        shade_vertices8(&p, i0, vertex_object[i0], local_pos, local_nrm, xform, nxform, albedo, out_pos, out_nrm,
                        out_color);
        return;
    }
#endif
    for (uint i = i0; i < i0 + 8u && i < p.n_vertices; ++i)
        shade_vertex(&p, i, local_pos, local_nrm, vertex_object, xform, nxform, albedo, out_pos, out_nrm, out_color);
}

/* The n_vertices vertices listed (the levels of detail a point technique samples this frame),
 * with the matrices transform_shade used this frame. */
kernel void transform_shade_list(shade_params p, global const uint *list, global const float4 *local_pos,
                                 global const float4 *local_nrm, global const uint *vertex_object,
                                 global const float4 *xform, global const float4 *nxform,
                                 global const float4 *albedo, global float4 *out_pos, global float4 *out_nrm,
                                 global float4 *out_color)
{
    uint j = get_global_id(0);
    if (j < p.n_vertices)
        shade_vertex(&p, list[j], local_pos, local_nrm, vertex_object, xform, nxform, albedo, out_pos, out_nrm,
                     out_color);
}

/* Per group of eight consecutive full-mesh triangles (the rasterizer's work items): the bounding
 * sphere of its vertices in frame-relative world space, for the views' frustum cull (raster.cl's
 * sphere_outside). in_object: the group's sphere in its object's frame (radius infinite: the group
 * spans objects, never culled); scale: per object its matrix's largest singular value. The
 * radius is widened by 1e-5 of the sphere's reach from the origin, far above the float32 rounding
 * of transform_shade's vertices and of this center. */
kernel void item_spheres(uint n_items, global const float4 *in_object, global const uint *item_object,
                         global const float4 *xform, global const float *scale, global float4 *out)
{
    uint i = get_global_id(0);
    if (i >= n_items)
        return;
    float4 s = in_object[i];
    uint o = item_object[i];
    if (!(s.w < INFINITY)) {
        out[i] = (float4)(0.0f, 0.0f, 0.0f, INFINITY);
        return;
    }
    float4 c = (float4)(s.xyz, 1.0f);
    float3 w = (float3)(dot4(xform[3 * o], c), dot4(xform[3 * o + 1], c), dot4(xform[3 * o + 2], c));
    float r = s.w * scale[o];
    out[i] = (float4)(w, r * (1.0f + 1e-5f) + 1e-5f * (len3(w) + r));
}

/* Per group of eight full-mesh triangles: its normal cone this frame, for the rasterizer's group
 * back-face cull (raster.cl's group_back_facing). in_cone, two a group (geometry.py's _item_cones):
 * (a, sin(A/2)), (k1, k2, E, T) in its object's frame: a unit axis within A of every face normal
 * n = cross(l1 - l0, l2 - l0) (A already widened for what follows), k1 and k2 the largest L / |n|
 * and L^2 / |n| of its triangles (L: the longest edge; all zero: never culled), E its vertices'
 * largest distance from the object's origin, T from the plane through its sphere's center normal
 * to a. inv_sigma2: per object 1 / its float32 matrix's smallest singular value squared where that
 * matrix is a similarity to 1e-5 (then the normals turn with the axis to within the widening),
 * else 0; scale: its largest singular value s. World edges grow by at most s and normals' lengths
 * shrink by at most sigma^2 (|cof(M) n| >= sigma^2 |n|), so out: (M a normalized, sin(A/2)),
 * (k1 s / sigma^2, k2 s^2 / sigma^2, s E, s T), rounded up. Rotations only, so one set serves
 * every view center, and only the groups from `first` of objects whose matrix turned are redone. */
kernel void item_cones(uint first, uint n_items, global const float4 *in_cone, global const uint *item_object,
                       global const float4 *xform, global const float *scale, global const float *inv_sigma2,
                       global float4 *out)
{
    uint i = first + (uint)get_global_id(0);
    if (i >= n_items)
        return;
    float4 l0 = in_cone[2 * i], l1 = in_cone[2 * i + 1];
    uint o = item_object[i];
    float k = o == 0xFFFFFFFFu ? 0.0f : inv_sigma2[o];
    if (!(k > 0.0f && l1.x > 0.0f)) {
        out[2 * i] = (float4)(0.0f);
        out[2 * i + 1] = (float4)(0.0f);
        return;
    }
    float s = scale[o] * (1.0f + 1e-5f);
    float3 a = (float3)(dot3(xform[3 * o].xyz, l0.xyz), dot3(xform[3 * o + 1].xyz, l0.xyz),
                        dot3(xform[3 * o + 2].xyz, l0.xyz));
    a = a / len3(a);
    out[2 * i] = (float4)(a, l0.w);
    out[2 * i + 1] = (float4)(l1.x * s * k * (1.0f + 1e-5f), l1.y * s * s * k * (1.0f + 1e-5f), s * l1.z, s * l1.w);
}

/* Positions only, about another point than the frame's origin (xform composed for it in float64
 * on the host): a cube map's center, so its views place the geometry near it at float32 precision
 * about it, not about the eye. The same expressions as shade_vertex's positions. */
kernel void transform_positions(uint n_vertices, global const float4 *local_pos, global const uint *vertex_object,
                                global const float4 *xform, global float4 *out_pos)
{
    uint i = get_global_id(0);
    if (i >= n_vertices)
        return;
    uint o = vertex_object[i];
    float4 v = (float4)(local_pos[i].xyz, 1.0f);
    out_pos[i] = (float4)(dot4(xform[3 * o], v), dot4(xform[3 * o + 1], v), dot4(xform[3 * o + 2], v), 1.0f);
}
