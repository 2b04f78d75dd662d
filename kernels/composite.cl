/* composite.cl -- deferred shading of the eye's view: each pixel's triangle id from the eye
 * pass becomes a diffuse color, or a mirror lookup in its reflector's cube map. */
#include "epr.h"

/* Nearest-texel lookup of direction d in the cube map at `offset` with `res` texels a side.
 * Returns the packed word (EPR_EMPTY_WORD where nothing was drawn). */
EPR_INLINE ulong cube_lookup(global const ulong *atlas, uint offset, uint res, float3 d)
{
    float sc, tc, ma;
    int f = cube_face(d, &sc, &tc, &ma);
    float s = 0.5f * (sc / ma + 1.0f), t = 0.5f * (tc / ma + 1.0f);
    int col = clamp_i((int)epr_floor(s * (float)res), 0, (int)res - 1);
    int row = clamp_i((int)epr_floor(t * (float)res), 0, (int)res - 1);
    return atlas[offset + ((uint)f * res + (uint)row) * res + (uint)col];
}

kernel void composite(composite_params p,
                      global const ulong *eye,            /* W*H words: distance | triangle id */
                      global const float4 *pos,           /* per vertex, relative to the eye */
                      global const float4 *nrm,           /* per vertex unit normal */
                      global const float4 *color,         /* per vertex shaded color */
                      global const uint4 *tris,           /* vertex indices, object id */
                      global const int *object_reflector, /* reflector slot per object, -1 if none */
                      global const float4 *tint,          /* per reflector slot: mirror tint rgb */
                      global const uint2 *cube,           /* per reflector slot: atlas offset, res (0: no map) */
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
    uint t = (uint)(w & 0xffffffffUL);
    uint4 tri = tris[t];
    /* the primary ray through the pixel center (the eye is the frame origin) */
    float fx = 2.0f * ((float)x + 0.5f) / (float)p.width - 1.0f;
    float fy = 2.0f * ((float)y + 0.5f) / (float)p.height - 1.0f;
    float3 d = p.forward.xyz + fx * p.right.xyz - fy * p.up.xyz;
    d /= len3(d);
    /* barycentrics of the ray's hit on the triangle's plane (Moller-Trumbore), clamped so a
     * pixel center a snapping step outside the edge does not extrapolate */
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
    float b0 = 1.0f - b1 - b2;
    int slot = object_reflector[tri.w];
    float3 out;
    if (slot >= 0 && cube[slot].y > 0) {
        float3 n = b0 * nrm[tri.x].xyz + b1 * nrm[tri.y].xyz + b2 * nrm[tri.z].xyz;
        float nl = len3(n);
        n = nl > 0.0f ? n / nl : -d;
        if (dot3(n, d) > 0.0f) /* seen from behind: mirror about the visible side */
            n = -n;
        float3 r = d - 2.0f * dot3(d, n) * n;
        ulong c = cube_lookup(atlas, cube[slot].x, cube[slot].y, r);
        atomic_inc(counters);
        if (c == EPR_EMPTY_WORD) {
            atomic_inc(counters + 1);
            out = p.background.xyz;
        } else {
            out = unpack_rgba8((uint)(c & 0xffffffffUL)) * tint[slot].xyz;
        }
    } else {
        out = b0 * color[tri.x].xyz + b1 * color[tri.y].xyz + b2 * color[tri.z].xyz;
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
