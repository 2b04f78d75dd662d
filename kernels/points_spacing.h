/* points_spacing.h -- a triangle's sampling spacing over the cube maps its group serves (VIR: from
 * the maps' texels; EPR: from the eye, never finer than VIR nor, with the texel clamp, than the
 * map's texels), with EPR's pair tests narrowing its reach mask on the way. */
#ifndef EPR_POINTS_SPACING_H
#define EPR_POINTS_SPACING_H
#include "points_direct.h"
#include "points_lattice.h"

/* Angular radius, in face units per texel, of the disk inscribed in the smallest texel of a
 * face: the gnomonic projection shrinks most (by 1/3) at the face corners. */
#define VIR_TEXEL_FACTOR (0.47140452f) /* sqrt(2)/3: s <= d * sqrt(2) * (1/(3 res)) */
/* VIR's spacing safety factor below the exact bound (the bound linearizes the cube projection). */
#define VIR_SAFETY 0.9f

/* Cube map k's VIR and EPR spacings for a triangle at distance d from its center (rk: its
 * reflector's bounding radius); both non-decreasing in d, also as rounded. */
EPR_INLINE void map_spacing(const points_params *p, float d, float3 ck, float rk, uint res, float *sv, float *se)
{
    *sv = d * (VIR_TEXEL_FACTOR * VIR_SAFETY) / (float)res;
    /* shortest light path triangle -> bounding sphere -> eye, a lower bound */
    float path = epr_fmax(0.0f, d - rk) + epr_fmax(0.0f, len3(p->eye.xyz - ck) - rk);
    float s_eye = path * p->eye_angle / p->density_scale;
#if EPR_TEXEL_CLAMP
    /* a texel shows one color: cells smaller than cube k's largest texel (2/res at a face
     * center, at distance d) add points but nothing the cube map can hold */
    s_eye = epr_fmax(s_eye, d * 2.0f / (float)res / p->density_scale);
#endif
    *se = s_eye;
}

/* The sampling spacing of a triangle over every cube map its group serves, or 0 if it reaches
 * none (it faces away from all their centers). Writes the triangle's reach mask: the group's
 * slots, less (EPR) those whose texel centers provably cannot see it and those whose texels it
 * wrote itself (pair_for_points; their count added to *direct). With a read mask, the maps whose
 * read masks the group's bounding sphere does not touch (not in group_read) come last: each of
 * their pairs is PAIR_DONE or PAIR_UNREAD, so they matter only for a triangle some other map leaves
 * to its points, and only where they could lower its spacing, which the sphere bounds from below
 * (the same spacing as testing them all). */
EPR_INLINE float triangle_spacing(const points_params *p, const lattice_t *f, uint4 tri,
                                  global const float4 *pos, global const float4 *color, global const uint *mask,
                                  global const float4 *refl, global const uint4 *meta, global uint *reach,
                                  TEXEL_BUF atlas, global uint *direct, global const uint *read_sat,
                                  global const uint *group_read, float4 sphere)
{
    float3 a = pos[tri.x].xyz, b = pos[tri.y].xyz, c = pos[tri.z].xyz;
    float s_vir = INFINITY, s_epr = INFINITY;
    for (uint w = 0; w < p->mask_words; ++w)
        reach[w] = mask[w];
    /* EPR tests its (triangle, map) pairs: reach cull, direct texels, the read mask. The triangle's
     * bounding sphere (about its centroid), for skipping the pair test where it spans many texels
     * (keeping a map is always safe) */
    float3 mid = (a + b + c) * (1.0f / 3.0f);
    float r2 = epr_fmax(dot3(a - mid, a - mid), epr_fmax(dot3(b - mid, b - mid), dot3(c - mid, c - mid)));
    float3 ca = color[tri.x].xyz, cb = color[tri.y].xyz, cc = color[tri.z].xyz;
    uint written = 0;
    global const uint *sat = POINTS_EPR && p->read_mask ? read_sat : 0;
    int splats = 0; /* whether any map is left to its points */
    for (int later = 0; later < (POINTS_EPR ? 2 : 1); ++later) {
        if (later && !(sat && splats))
            break; /* no mask: every map was in the first pass; no map left to points: none matters */
        for (uint k = 0; k < p->n_reflectors; ++k) {
            if (!serves(mask, k))
                continue;
            if (POINTS_EPR && (sat && !serves(group_read, k)) != later)
                continue;
            uint4 m = meta[k]; /* res, atlas offset, object, 0 */
            float3 ck = refl[k].xyz;
            float rk = refl[k].w;
            /* the splat decides facing from its own plane offset (not this one): slots this test
             * calls back-facing stay in the reach mask */
            if (dot3(f->n, ck - f->A) <= 0.0f) /* faces away from this cube's center */
                continue;
            float sv, se;
            if (POINTS_EPR) {
                if (later) { /* below the group's sphere no spacing of it can be */
                    map_spacing(p, epr_fmax(0.0f, len3(sphere.xyz - ck) - sphere.w), ck, rk, m.x, &sv, &se);
                    if (sv >= s_vir && se >= s_epr) {
                        reach[k >> 5] &= ~(1u << (k & 31u));
                        continue;
                    }
                }
                /* a sphere wider than REACH_BIG_TEXELS of the map's largest texels (2/res at a face
                 * center) at its distance: the points do it */
                float big = (float)m.x * (1.0f / REACH_BIG_TEXELS);
                int wide = r2 * big * big > dot3(mid - ck, mid - ck);
                /* without the reach cull and direct texels, every pair is the points' (as a wide one) */
#if !EPR_REACH_CULL && EPR_DIRECT_CENTERS <= 0
                wide = 1; /* (in the preprocessor: a constant `||` in C draws a compiler warning) */
#endif
                int left = !wide || sat ? pair_for_points(a - ck, b - ck, c - ck, f->n, dot3(f->n, a - ck), (int)m.x,
                                                          m.y, ca, cb, cc, atlas, p->n_texels, &written, sat, wide)
                                        : PAIR_POINTS;
                if (left != PAIR_POINTS)
                    reach[k >> 5] &= ~(1u << (k & 31u));
                if (left == PAIR_DONE)
                    continue; /* nothing of it left for points in this map: no spacing for it either */
                splats |= left == PAIR_POINTS;
            }
            map_spacing(p, len3(closest_on_triangle(ck, a, b, c) - ck), ck, rk, m.x, &sv, &se);
            s_vir = epr_fmin(s_vir, sv);
            s_epr = epr_fmin(s_epr, se);
        }
    }
    if (POINTS_EPR && written)
        atomic_add(direct, written);
    if (s_vir == INFINITY)
        return 0.0f;
    if (!POINTS_EPR)
        return s_vir;
    if (!splats) /* every map it reaches is one whose texels the eye does not read */
        return 0.0f;
    return epr_fmax(s_epr, s_vir); /* never finer than VIR: EPR never makes more points */
}

/* A triangle's lattice frame and spacing (0: no points). A triangle whose lattice would need more
 * than the cap's points gets none: its list entry goes to capped_list (its count in *capped), and the
 * host rasterizes it into the maps left in its reach mask (points.py), never sampling it coarser. */
EPR_INLINE float lattice_spacing(const points_params *p, global const float4 *pos,
                                 global const float4 *color, uint4 tri, global const uint *mask, global const float4 *refl, global const uint4 *meta,
                                 global uint *capped, global uint *direct, lattice_t *f, global uint *reach,
                                 TEXEL_BUF atlas, global const uint *read_sat, global const uint *group_read,
                                 float4 sphere, global uint *capped_list, uint entry)
{
    if (!lattice_frame(pos, tri, f))
        return 0.0f;
    float s = triangle_spacing(p, f, tri, pos, color, mask, refl, meta, reach, atlas, direct, read_sat, group_read,
                               sphere);
    if (s > 0.0f && over_cap(f->L, f->h, p->max_points, s)) {
        capped_list[atomic_inc(capped)] = entry; /* at most one slot per entry: the list never overflows */
        return 0.0f;
    }
    return s;
}

#endif
