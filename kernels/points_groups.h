/* points_groups.h -- the read mask per sampling group and per cluster of listed triangles (EPR):
 * whether a group's (a cluster's) bounding sphere can cover a texel the eye reads in a cube map, so
 * count_points takes the maps it cannot last. */
#ifndef EPR_POINTS_GROUPS_H
#define EPR_POINTS_GROUPS_H
#include "points_common.h"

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
 * a bit per slot in reads[g] (zeroed before). One work item per (group, slot). EPR only. */
#define GROUP_READS_PARAMS                                                                                  \
    points_params p, global const float4 *spheres, global const float4 *refl, global const uint4 *meta,   \
        global const uint *read_sat, global uint *reads, uint n_groups
#define GROUP_READS_ARGS p, spheres, refl, meta, read_sat, reads, n_groups
EPR_INLINE void group_reads(GROUP_READS_PARAMS)
{
    uint g = get_global_id(0), k = get_global_id(1);
    if (g >= n_groups || k >= p.n_reflectors)
        return;
    uint4 m = meta[k];
    float4 sp = spheres[g];
    if (m.x > 0u && sphere_read(sp.xyz - refl[k].xyz, sp.w, (int)m.x, m.y, read_sat))
        atomic_or(reads + g * p.mask_words + (k >> 5), 1u << (k & 31u));
}

/* Componentwise min and max (the clang builtins are scalar). */
EPR_INLINE float3 vmin3(float3 a, float3 b)
{
    return (float3)(epr_fmin(a.x, b.x), epr_fmin(a.y, b.y), epr_fmin(a.z, b.z));
}
EPR_INLINE float3 vmax3(float3 a, float3 b)
{
    return (float3)(epr_fmax(a.x, b.x), epr_fmax(a.y, b.y), epr_fmax(a.z, b.z));
}

/* Per cluster of listed triangles (tri_list entries [c << shift, (c + 1) << shift), which may span
 * groups: they are consecutive in the list): its bounding sphere, spheres[c] (about its vertices'
 * box center, widened for float32 rounding; float4(0, 0, 0, inf) for an empty cluster), and the
 * cube maps whose read masks that sphere touches, among those a group of it serves and reads
 * (group_reads), a bit per slot in reads[c] (every word written). A group's sphere holds a whole
 * object level; a cluster's holds some 64 neighboring triangles of it, so where the eye reads a
 * small part of a map (a close-up), most clusters touch few maps. One work item per cluster: the
 * sphere is computed once for all maps. EPR only. */
#define CLUSTER_READS_PARAMS                                                                                   \
    points_params p, global const uint2 *tri_list, global const float4 *pos, global const uint4 *tris,       \
        global const uint *group_masks, global const uint *group_reads, global const float4 *refl,           \
        global const uint4 *meta, global const uint *read_sat, global float4 *spheres, global uint *reads,   \
        uint cluster_shift, uint n_clusters
#define CLUSTER_READS_ARGS                                                                                     \
    p, tri_list, pos, tris, group_masks, group_reads, refl, meta, read_sat, spheres, reads, cluster_shift,    \
        n_clusters
EPR_INLINE void cluster_reads(CLUSTER_READS_PARAMS)
{
    uint c = get_global_id(0);
    if (c >= n_clusters)
        return;
    uint t0 = c << cluster_shift, t1 = min(t0 + (1u << cluster_shift), p.n_triangles);
    global uint *out = reads + c * p.mask_words;
    for (uint w = 0; w < p.mask_words; ++w)
        out[w] = 0u;
    if (t0 >= t1) {
        spheres[c] = (float4)(0.0f, 0.0f, 0.0f, INFINITY);
        return;
    }
    float3 lo = (float3)(INFINITY), hi = (float3)(-INFINITY);
    uint g0 = UINT_MAX, g1 = 0; /* its groups lie in [g0, g1] (consecutive in a frame's list; any order is safe) */
    for (uint t = t0; t < t1; ++t) {
        uint2 e = tri_list[t];
        g0 = min(g0, e.y);
        g1 = max(g1, e.y);
        uint4 tri = tris[e.x];
        float3 a = pos[tri.x].xyz, b = pos[tri.y].xyz, d = pos[tri.z].xyz;
        lo = vmin3(lo, vmin3(a, vmin3(b, d)));
        hi = vmax3(hi, vmax3(a, vmax3(b, d)));
    }
    float3 mid = 0.5f * (lo + hi);
    float r2 = 0.0f;
    for (uint t = t0; t < t1; ++t) {
        uint4 tri = tris[tri_list[t].x];
        float3 a = pos[tri.x].xyz - mid, b = pos[tri.y].xyz - mid, d = pos[tri.z].xyz - mid;
        r2 = epr_fmax(r2, epr_fmax(dot3(a, a), epr_fmax(dot3(b, b), dot3(d, d))));
    }
    /* The farthest vertex lies on the sphere: widened (1e-4 of the radius, 1e-5 of the distance from
     * the frame origin) far beyond the rounding of these sums, of sqrt, and of sphere_read's own
     * c - ck, so every vertex is inside as exact arithmetic would place it. (A non-finite vertex
     * makes the sphere non-finite: sphere_read then takes every map.) */
    float r = epr_sqrt(r2);
    r = r * (1.0f + 1e-4f) + 1e-5f * (len3(mid) + r);
    float4 sp = (float4)(mid, r);
    spheres[c] = sp;
    for (uint k = 0; k < p.n_reflectors; ++k) {
        int want = 0;
        for (uint g = g0; g <= g1 && !want; ++g)
            want = serves(group_masks + g * p.mask_words, k) && serves(group_reads + g * p.mask_words, k);
        uint4 m = meta[k];
        if (want && m.x > 0u && sphere_read(sp.xyz - refl[k].xyz, sp.w, (int)m.x, m.y, read_sat))
            out[k >> 5] |= 1u << (k & 31u);
    }
}

#endif
