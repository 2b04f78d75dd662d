/* composite.cl -- deferred shading of the eye's view: each pixel's triangle id from the eye
 * pass becomes a diffuse color, or a mirror lookup in its reflector's cube map (chosen before
 * the cube maps are drawn, so they can skip the texels nobody reads). */
#include "epr.h"

#define NO_LOOKUP 0xffffffffu

/* Atlas index of the nearest texel in direction d of the cube map at `offset` with `res` texels
 * a side. */
EPR_INLINE uint cube_texel(uint offset, uint res, float3 d)
{
    float sc, tc, ma;
    int f = cube_face(d, &sc, &tc, &ma);
    float s = 0.5f * (sc / ma + 1.0f), t = 0.5f * (tc / ma + 1.0f);
    int col = clamp_i((int)epr_floor(s * (float)res), 0, (int)res - 1);
    int row = clamp_i((int)epr_floor(t * (float)res), 0, (int)res - 1);
    return offset + ((uint)f * res + (uint)row) * res + (uint)col;
}

/* The unit primary ray through pixel (x, y) (the eye is the frame origin) and the barycentrics
 * of its hit on triangle tri's plane (Moller-Trumbore), clamped so a pixel center a snapping
 * step outside the edge does not extrapolate. */
EPR_INLINE float3 pixel_hit(const composite_params *p, int x, int y, global const float4 *pos, uint4 tri,
                            float3 *bary)
{
    float fx = 2.0f * ((float)x + 0.5f) / (float)p->width - 1.0f;
    float fy = 2.0f * ((float)y + 0.5f) / (float)p->height - 1.0f;
    float3 d = p->forward.xyz + fx * p->right.xyz - fy * p->up.xyz;
    d /= len3(d);
    float3 p0 = pos[tri.x].xyz, e1 = pos[tri.y].xyz - p0, e2 = pos[tri.z].xyz - p0;
    float3 pv = cross3(d, e2);
    float det = dot3(e1, pv);
    float b1 = 0.0f, b2 = 0.0f;
    if (epr_fabs(det) > 0.0f) {
        float inv = 1.0f / det;
        float3 tv = -p0;
        b1 = dot3(tv, pv) * inv;
        b2 = dot3(d, cross3(tv, e1)) * inv;
    }
    b1 = clampf(b1, 0.0f, 1.0f); b2 = clampf(b2, 0.0f, 1.0f - b1);
    *bary = (float3)(1.0f - b1 - b2, b1, b2);
    return d;
}

/* The texel each mirror pixel of the eye pass reads: the reflection of its view ray about the
 * interpolated normal, looked up nearest in its reflector's cube map (NO_LOOKUP for every other
 * pixel). It needs only the frame's cube-map layout, so it runs before the cube maps are drawn;
 * with `mark`, it also sets read[texel] = 1 (the read mask; every writer stores the same 1). */
kernel void cube_lookups(composite_params p,
                         global const ulong *eye,            /* W*H words: depth | triangle id */
                         global const float4 *pos,           /* per vertex, relative to the eye */
                         global const float4 *nrm,           /* per vertex unit normal */
                         global const uint4 *tris,           /* vertex indices, object id */
                         global const int *object_reflector, /* reflector slot per object, -1 if none */
                         global const uint2 *cube,           /* per reflector slot: atlas offset, res (0: no map) */
                         global uint *lookup,                /* W*H: atlas texel index, or NO_LOOKUP */
                         global uint *read,                  /* per atlas texel: 1 where read (with mark) */
                         uint mark)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= p.width || y >= p.height)
        return;
    uint pix = (uint)y * (uint)p.width + (uint)x;
    ulong w = eye[pix];
    uint out = NO_LOOKUP;
    if (w != EPR_EMPTY_WORD) {
        uint4 tri = tris[(uint)(w & 0xffffffffUL)];
        int slot = object_reflector[tri.w];
        if (slot >= 0 && cube[slot].y > 0) {
            float3 b;
            float3 d = pixel_hit(&p, x, y, pos, tri, &b);
            float3 n = b.x * nrm[tri.x].xyz + b.y * nrm[tri.y].xyz + b.z * nrm[tri.z].xyz;
            float nl = len3(n);
            n = nl > 0.0f ? n / nl : -d;
            if (dot3(n, d) > 0.0f) /* seen from behind: mirror about the visible side */
                n = -n;
            out = cube_texel(cube[slot].x, cube[slot].y, d - 2.0f * dot3(d, n) * n);
            if (mark)
                read[out] = 1u;
        }
    }
    lookup[pix] = out;
}

/* Shade every pixel of the eye pass: background, the cube-map texel cube_lookups chose (tinted),
 * or the vertex colors at the hit. */
kernel void composite(composite_params p,
                      global const ulong *eye,            /* W*H words: depth | triangle id */
                      global const float4 *pos,           /* per vertex, relative to the eye */
                      global const float4 *color,         /* per vertex shaded color */
                      global const uint4 *tris,           /* vertex indices, object id */
                      global const int *object_reflector, /* reflector slot per object, -1 if none */
                      global const float4 *tint,          /* per reflector slot: mirror tint rgb */
                      global const uint *lookup,          /* W*H: cube_lookups' texel, or NO_LOOKUP */
                      global const ulong *atlas,          /* every cube map's texels */
                      global float4 *image,               /* W*H linear rgb */
                      global uint *counters)              /* [0] reflective pixels, [1] of them reading an empty texel */
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= p.width || y >= p.height)
        return;
    uint pix = (uint)y * (uint)p.width + (uint)x;
    ulong w = eye[pix];
    if (w == EPR_EMPTY_WORD) {
        image[pix] = (float4)(p.background.xyz, 1.0f);
        return;
    }
    uint4 tri = tris[(uint)(w & 0xffffffffUL)];
    uint l = lookup[pix];
    float3 out;
    if (l != NO_LOOKUP) {
        ulong c = atlas[l];
        atomic_inc(counters);
        if (c == EPR_EMPTY_WORD) {
            atomic_inc(counters + 1);
            out = p.background.xyz;
        } else {
            out = unpack_rgba8((uint)(c & 0xffffffffUL)) * tint[object_reflector[tri.w]].xyz;
        }
    } else {
        float3 b;
        pixel_hit(&p, x, y, pos, tri, &b);
        out = b.x * color[tri.x].xyz + b.y * color[tri.y].xyz + b.z * color[tri.z].xyz;
    }
    image[pix] = (float4)(out, 1.0f);
}

/* Which objects the eye pass shows (so which reflectors the eye actually sees this frame):
 * seen[object] becomes nonzero. Only the first pixel of an object pays an atomic; a per-pixel
 * count would make every pixel contend for its object's word. */
kernel void objects_seen(global const ulong *eye, global const uint4 *tris, global uint *seen, uint n_pixels)
{
    uint i = get_global_id(0);
    if (i >= n_pixels)
        return;
    ulong w = eye[i];
    if (w == EPR_EMPTY_WORD)
        return;
    uint o = tris[(uint)(w & 0xffffffffUL)].w;
    if (seen[o] == 0u)
        atomic_or(seen + o, 1u);
}
