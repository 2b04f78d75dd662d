/* points_fused.h -- generate_splat (the `fused` option): count, emit and splat in one kernel, one
 * work item per listed triangle; the cloud never goes through memory (the same points as the
 * three-kernel path, so the same cube maps). */
#ifndef EPR_POINTS_FUSED_H
#define EPR_POINTS_FUSED_H
#include "points_count.h"
#include "points_emit.h"
#include "points_splat8.h"

/* counters: [0] triangles over the cap (capped_list), [1] points, [2] texels written by points,
 * [3] by the pairs it wrote itself (pair_for_points). */
#define GENERATE_SPLAT_PARAMS                                                                               \
    points_params p, global const uint2 *tri_list, global const float4 *pos, global const float4 *color,  \
        global const uint4 *tris, global const float4 *refl, global const uint4 *meta,                    \
        global const uint *group_masks, global uint *reach, TEXEL_BUF atlas, global uint *counters,       \
        global const uint *read_sat, global const uint *group_reads, global const float4 *group_spheres,  \
        global uint *capped_list /* the entries over the cap (counters[0] of them) */
#define GENERATE_SPLAT_ARGS                                                                                 \
    p, tri_list, pos, color, tris, refl, meta, group_masks, reach, atlas, counters, read_sat, group_reads, \
        group_spheres, capped_list

/* The points of list entry e's lattice (triangle t, frame f, spacing s), made and splatted one at a
 * time; their count added to *made. Returns the texels written. */
EPR_INLINE uint splat_lattice(const points_params *p, const lattice_t *f, float s,
                              const color_ramp_t *ramp, uint object, uint t, uint e, global const float4 *pos,
                              global const uint4 *tris, global const float4 *refl, global const uint4 *meta,
                              global const uint *reach, TEXEL_BUF atlas, global const uint *sat, uint *made)
{
    uint rows = lattice_rows(f, s), written = 0;
    for (uint j = 0; j < rows; ++j) {
        int i0;
        uint n = row_cells(f, s, j, &i0);
        for (uint i = 0; i < n; ++i)
            written += splat_point(p, lattice_point(f, s, i0 + (int)i, j, ramp, object, t, e), pos, tris,
                                   refl, meta, reach, atlas, sat);
        *made += n;
    }
    return written;
}

#if EPR_VECTOR_EXACT
/* splat_lattice in runs of eight, as splat_points8 takes them (all of one triangle here). */
EPR_INLINE uint splat_lattice8(const points_params *p, const lattice_t *f, float s,
                               const color_ramp_t *ramp, uint object, uint t, uint e, global const float4 *pos,
                               global const uint4 *tris, global const float4 *refl, global const uint4 *meta,
                               global const uint *reach, TEXEL_BUF atlas, global const uint *sat, uint *made)
{
    f8_t px, py, pz;
    u8_t col;
    splat_ctx_t c = splat_context(lattice_point(f, s, 0, 0, ramp, object, t, e), pos, tris, sat);
    uint rows = lattice_rows(f, s), written = 0, held = 0;
    global const uint *mask = reach + e * p->mask_words;
    for (uint j = 0; j < rows; ++j) {
        int i0;
        uint n = row_cells(f, s, j, &i0);
        for (uint i = 0; i < n; ++i) {
            point_t pt = lattice_point(f, s, i0 + (int)i, j, ramp, object, t, e);
            px.a[held] = pt.pos.x; py.a[held] = pt.pos.y; pz.a[held] = pt.pos.z; col.a[held] = pt.color;
            if (++held == 8) {
                written += splat_group8(p, &c, mask, px, py, pz, col, 0xFFu, refl, meta, atlas);
                held = 0;
            }
        }
        *made += n;
    }
    if (held) {
        for (uint l = held; l < 8; ++l) { /* idle lanes: copies of a live one */
            px.a[l] = px.a[0]; py.a[l] = py.a[0]; pz.a[l] = pz.a[0]; col.a[l] = col.a[0];
        }
        written += splat_group8(p, &c, mask, px, py, pz, col, (1u << held) - 1u, refl, meta, atlas);
    }
    return written;
}
#endif

/* POINTS_LANES 8: the points in float8 runs where the device has the lanes (else one at a time);
 * 1: one at a time. */
EPR_INLINE void generate_splat(GENERATE_SPLAT_PARAMS)
{
    uint j0 = get_global_id(0);
    if (j0 >= p.n_triangles)
        return;
    uint2 entry = tri_list[j0];
    uint t = entry.x;
    uint4 tri = tris[t];
    lattice_t f;
    float s = lattice_spacing(&p, pos, color, tri, group_masks + entry.y * p.mask_words, refl, meta, counters,
                              counters + 3, &f, reach + j0 * p.mask_words, atlas, read_sat,
                              group_reads + entry.y * p.mask_words, group_spheres[p.read_mask ? entry.y : 0],
                              capped_list, j0);
    if (!(s > 0.0f))
        return;
    color_ramp_t ramp = color_ramp(&f, color);
    uint made = 0, written;
    global const uint *sat = POINTS_EPR && p.read_mask ? read_sat : 0;
#if EPR_VECTOR_EXACT
    if (POINTS_LANES == 8)
        written = splat_lattice8(&p, &f, s, &ramp, tri.w, t, j0, pos, tris, refl, meta, reach, atlas, sat, &made);
    else
#endif
        written = splat_lattice(&p, &f, s, &ramp, tri.w, t, j0, pos, tris, refl, meta, reach, atlas, sat, &made);
    atomic_add(counters + 1, made);
    if (written)
        atomic_add(counters + 2, written);
}

#endif
