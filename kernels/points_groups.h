/* points_groups.h -- the read mask per sampling group (EPR): whether a group's bounding sphere
 * can cover a texel the eye reads in a cube map, so count_points takes the maps it cannot last. */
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

#endif
