/* points_lattice.h -- a triangle's sampling lattice: its frame (longest edge first), its rows
 * and cells, and the cap on its size. Cells of side s tile the triangle: the cloud is watertight
 * for its spacing, and a sliver costs about area/s^2 + length/s + rows points rather than
 * (length/s)^2. */
#ifndef EPR_POINTS_LATTICE_H
#define EPR_POINTS_LATTICE_H
#include "epr.h"

/* A triangle's lattice frame: A->B is the longest edge (so C projects inside it), u along it,
 * v in the plane toward C; C = A + cu u + h v. */
typedef struct {
    float3 A, u, v, n;
    float L, h, cu;
    uint ia, ib, ic; /* vertex indices in A, B, C order */
} lattice_t;

/* Returns 0 for a degenerate triangle (zero area or length, or not finite). */
EPR_INLINE int lattice_frame(global const float4 *pos, uint4 tri, lattice_t *f)
{
    float3 a = pos[tri.x].xyz, b = pos[tri.y].xyz, c = pos[tri.z].xyz;
    float l0 = len3(b - a), l1 = len3(c - b), l2 = len3(a - c);
    /* rotate the vertices (keeping the winding) so the longest edge comes first */
    if (l1 > l0 && l1 >= l2) { f->A = b; f->ia = tri.y; f->ib = tri.z; f->ic = tri.x; f->L = l1; b = c; c = a; }
    else if (l2 > l0 && l2 > l1) { f->A = c; f->ia = tri.z; f->ib = tri.x; f->ic = tri.y; f->L = l2; float3 t = a; b = t; c = pos[tri.y].xyz; }
    else { f->A = a; f->ia = tri.x; f->ib = tri.y; f->ic = tri.z; f->L = l0; }
    float3 B = b, C = c;
    float3 cr = cross3(B - f->A, C - f->A);
    float area2 = len3(cr);
    if (!(f->L > 0.0f) || !(area2 > 1e-12f * f->L * f->L) || !isfinite(area2))
        return 0;
    f->n = cr / area2;
    f->u = (B - f->A) / f->L;
    f->v = cross3(f->n, f->u);
    f->h = dot3(C - f->A, f->v);
    f->cu = clampf(dot3(C - f->A, f->u), 0.0f, f->L);
    return f->h > 0.0f;
}

/* Whether a lattice of spacing s over the triangle's frame (L x h) could need more than max_points
 * cells (its bounding rectangle's, an upper bound of the count); the first test keeps h / s finite. */
EPR_INLINE int over_cap(float L, float h, uint max_points, float s)
{
    float lim = (float)max_points;
    if (!(s >= epr_fmax(L, h) / lim))
        return 1;
    return (epr_ceil(h / s) + 1.0f) * (epr_ceil(L / s) + 1.0f) > lim;
}

/* Cells of row j: [i0, i0 + n) */
EPR_INLINE uint row_cells(const lattice_t *f, float s, uint j, int *i0)
{
    /* the triangle's u-extent over the strip v in [j s, (j+1) s] is widest at its bottom */
    float v0 = (float)j * s;
    float t = epr_fmin(v0 / f->h, 1.0f);
    float ul = f->cu * t, ur = f->L + (f->cu - f->L) * t;
    int a = (int)epr_floor(ul / s), b = (int)epr_ceil(ur / s);
    *i0 = a;
    return (uint)max_i(b - a, 1);
}

EPR_INLINE uint lattice_rows(const lattice_t *f, float s)
{
    return (uint)max_i((int)epr_ceil(f->h / s), 1);
}

#endif
