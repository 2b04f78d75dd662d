/* points_count.h -- count_points: per listed triangle, its lattice spacing s, the number of its
 * lattice cells and its reach mask; EPR writes the texels of the pairs it keeps from the points
 * itself (points_direct.h). The host scans the counts into each triangle's first point. */
#ifndef EPR_POINTS_COUNT_H
#define EPR_POINTS_COUNT_H
#include "points_spacing.h"

/* count_points and emit_points run over this frame's list of triangles to sample (tri_list:
 * triangle, sampling group); counts, spacing, offsets and reach masks are per list entry. */
#define COUNT_POINTS_PARAMS                                                                                        \
    points_params p, global const uint2 *tri_list, global const float4 *pos, global const float4 *color,         \
        global const uint4 *tris, global const float4 *refl, global const uint4 *meta,                           \
        global const uint *group_masks,     /* mask_words per group */                                           \
        global uint *counts,                /* per listed triangle */                                            \
        global float *spacing,              /* per listed triangle: s (0: no points) */                          \
        global uint *reach,                 /* per listed triangle: mask_words, the slots its points splat into */ \
        TEXEL_BUF atlas,                    /* EPR: the texels of the pairs it writes itself */                  \
        global uint *counters,              /* [0]: triangles over the cap (capped_list); [1]: texels written */ \
        global const uint *read_sat,        /* EPR with p.read_mask: the read mask's face tables */              \
        global const uint *group_reads,     /* with it: per group, group_reads' slots */                         \
        global const float4 *group_spheres, /* with it: per group, its bounding sphere */                        \
        global uint *capped_list            /* the entries over the cap (counters[0] of them) */
#define COUNT_POINTS_ARGS                                                                                          \
    p, tri_list, pos, color, tris, refl, meta, group_masks, counts, spacing, reach, atlas, counters, read_sat,   \
        group_reads, group_spheres, capped_list

EPR_INLINE void count_points(COUNT_POINTS_PARAMS)
{
    uint t = get_global_id(0);
    if (t >= p.n_triangles)
        return;
    uint2 entry = tri_list[t];
    uint4 tri = tris[entry.x];
    lattice_t f;
    float s = lattice_spacing(&p, pos, color, tri, group_masks + entry.y * p.mask_words, refl, meta, counters,
                              counters + 1, &f, reach + t * p.mask_words, atlas, read_sat,
                              group_reads + entry.y * p.mask_words, group_spheres[p.read_mask ? entry.y : 0],
                              capped_list, t);
    uint n = 0;
    if (s > 0.0f) {
        uint rows = lattice_rows(&f, s);
        for (uint j = 0; j < rows; ++j) {
            int i0;
            n += row_cells(&f, s, j, &i0);
        }
    }
    counts[t] = n;
    spacing[t] = s;
}

#endif
