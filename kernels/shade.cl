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

/* Vertices 0 .. n_vertices - 1 (every full mesh). */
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
    uint i = get_global_id(0);
    if (i < p.n_vertices)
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
