/* lod.cl -- the geometric error of a level of detail: for each point (a vertex of one mesh),
 * the distance to the nearest of the faces around a few given vertices of the other mesh (the
 * vertex it collapsed into, the nearest ones). That is a distance to part of the surface, so
 * never below the true point-to-surface distance: an upper bound at the point. */
#include "epr.h"

kernel void vertex_surface_distance(uint n_points, uint n_keys,
                                    global const float4 *points,  /* the query vertices */
                                    global const uint *keys,      /* n_keys vertices of the other mesh per point */
                                    global const uint *ring_start, /* CSR: faces around vertex v are */
                                    global const uint *ring_face,  /* ring_face[ring_start[v] .. ring_start[v+1]) */
                                    global const uint4 *faces, global const float4 *verts,
                                    global float *distance)
{
    uint i = get_global_id(0);
    if (i >= n_points)
        return;
    float3 p = points[i].xyz;
    float best = INFINITY;
    for (uint k = 0; k < n_keys; ++k) {
        uint v = keys[i * n_keys + k];
        for (uint r = ring_start[v]; r < ring_start[v + 1]; ++r) {
            uint4 f = faces[ring_face[r]];
            float3 a = verts[f.x].xyz, b = verts[f.y].xyz, c = verts[f.z].xyz;
            best = epr_fmin(best, len3(closest_on_triangle(p, a, b, c) - p));
        }
    }
    distance[i] = best;
}
