/* points_common.h -- what several point stages share: a group's slot mask, a triangle's edge
 * planes through a cube's center, texel-center ranges of a face, the early-z texel write, and the
 * read mask's box query. */
/* The variant a point program file builds: each points_<technique>[_lanes8].cl defines, before it
 * includes the stages,
 *   enum { POINTS_EPR = 1 or 0 (EPR or VIR), POINTS_LANES = 8 or 1 (the splats' points a work item) };
 * The stages test them with C's `if` and `?:`, never the preprocessor: every variant's code is
 * type-checked in every build, and as integer constant expressions the compiler emits only the
 * live arm (so a VIR build carries none of EPR's pair tests and footprints). */
#ifndef EPR_POINTS_COMMON_H
#define EPR_POINTS_COMMON_H
#include "epr.h"
#include "knobs.h"

/* A helper kept out of line: the rare, long paths of count_points' pair test (direct_box,
 * pair_across_faces). Inlined (EPR_INLINE forces it) they bloat the loop over a triangle's maps that
 * every pair runs, though about 5% of the pairs take them at the close-up view: out of line,
 * count_points took 0.88-0.92x as long with PoCL and 0.91-0.97x with Intel's runtime (bench/notes/s12_a.md).
 * The same arithmetic, so the same bits with PoCL; on Intel's runtime (EPR_VEC_LEN_HINT) out of line
 * the fused kernel's texels differed from the three-kernel path's (tests/test_determinism.py,
 * test_points.py, test_readmask.py there; the fused kernel is the one its compiler vectorizes
 * across work items, a likely cause, not shown), inlined they agree: there they stay inline. */
#if EPR_VEC_LEN_HINT
#define EPR_OUTLINE EPR_INLINE
#else
#define EPR_OUTLINE __attribute__((noinline))
#endif

/* Whether a group's mask holds reflector slot k. */
EPR_INLINE int serves(global const uint *mask, uint k)
{
    return (mask[k >> 5] >> (k & 31u)) & 1u;
}

/* The triangle edge planes through the cube center, for the coverage test of a texel's
 * center ray d: for a front-facing triangle the ray passes inside iff dot3(d, cross3(p_i, p_i+1))
 * <= 0 for its three edges. The test is inclusive and contraction is off (epr.h), so the
 * neighbor across a shared edge, which computes cross3(b, a) = -cross3(a, b) bit for bit, covers
 * every ray this triangle misses there: no cracks without any slack. */
EPR_INLINE void triangle_planes(float3 a, float3 b, float3 c, float3 *e)
{
    e[0] = cross3(a, b); e[1] = cross3(b, c); e[2] = cross3(c, a);
}

/* Texel-center index range [lo, hi] of a res-texel face over face coordinates [x0, x1], widened
 * by eps texels. */
EPR_INLINE int2 center_range(float x0, float x1, float h, float eps, int res)
{
    return (int2)(max_i((int)epr_ceil((x0 + 1.0f) * h - 0.5f - eps), 0),
                  min_i((int)epr_floor((x1 + 1.0f) * h - 0.5f + eps), res - 1));
}

/* Keep the nearer word; with early-z, read the texel first and skip the atomic when it already
 * holds a word at least as near (the same result), else compare-and-swap from what was read. */
EPR_INLINE void splat_texel(TEXEL_BUF atlas, uint n_texels, uint idx, float dist, uint color)
{
#if EPR_EARLY_Z && EPR_ATOMICS64
    texel_min_seen(atlas, idx, pack_texel(dist, color), atlas[idx]);
#else
    texel_min(atlas, n_texels, idx, dist, color);
#endif
}

/* Whether the eye reads any texel of face box [rx] x [ry] (center indices, non-empty): four
 * reads of the face's summed-area table (cubemap.cl's read_sat_*), whose base is `face`. */
EPR_INLINE int read_in_box(global const uint *sat, uint face, int res, int2 rx, int2 ry)
{
    global const uint *hi = sat + face + (uint)(ry.y * res);
    uint n = hi[rx.y];
    if (rx.x > 0)
        n -= hi[rx.x - 1];
    if (ry.x > 0) {
        global const uint *lo = sat + face + (uint)((ry.x - 1) * res);
        n -= lo[rx.y];
        if (rx.x > 0)
            n += lo[rx.x - 1];
    }
    return n != 0u;
}

/* Texel-center index range of face f that a convex polygon fc[0..n-1] (relative to the cube
 * center, in face f's coordinates (sc, tc, ma)) can cover; 0 if none. Corners behind the plane
 * ma = eps are clipped away first. */
EPR_INLINE int face_rect(const float3 *fc, int n, int res, float eps, int4 *rect)
{
    float xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
    int any = 0;
    for (int i = 0; i < n; ++i) {
        float3 a = fc[i], b = fc[i + 1 == n ? 0 : i + 1];
        if (a.z > eps) {
            float x = a.x / a.z, y = a.y / a.z;
            xmin = epr_fmin(xmin, x); xmax = epr_fmax(xmax, x); ymin = epr_fmin(ymin, y); ymax = epr_fmax(ymax, y);
            any = 1;
        }
        if ((a.z > eps) != (b.z > eps)) { /* the edge crosses the clip plane ma = eps */
            float3 in_p = a.z > eps ? a : b, out_p = a.z > eps ? b : a;
            float3 c = in_p + (out_p - in_p) * ((in_p.z - eps) / (in_p.z - out_p.z));
            float x = c.x / eps, y = c.y / eps;
            xmin = epr_fmin(xmin, x); xmax = epr_fmax(xmax, x); ymin = epr_fmin(ymin, y); ymax = epr_fmax(ymax, y);
        }
    }
    if (!any)
        return 0;
    /* face units [-1, 1] -> texel-center indices (clamped first so huge values stay finite ints) */
    float h = 0.5f * (float)res;
    float x0 = epr_fmax((xmin + 1.0f) * h, -1.0f), x1 = epr_fmin((xmax + 1.0f) * h, (float)res + 1.0f);
    float y0 = epr_fmax((ymin + 1.0f) * h, -1.0f), y1 = epr_fmin((ymax + 1.0f) * h, (float)res + 1.0f);
    int i0 = max_i((int)epr_ceil(x0 - 0.5f), 0), i1 = min_i((int)epr_floor(x1 - 0.5f), res - 1);
    int j0 = max_i((int)epr_ceil(y0 - 0.5f), 0), j1 = min_i((int)epr_floor(y1 - 0.5f), res - 1);
    if (i0 > i1 || j0 > j1)
        return 0;
    *rect = (int4)(i0, i1, j0, j1);
    return 1;
}

#endif
