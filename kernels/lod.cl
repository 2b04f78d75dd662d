/* lod.cl -- the geometric error of a level of detail, measured on the surface: for each sample
 * point of one mesh, the distance to the nearest of a few candidate faces of the other mesh
 * that face the same way as the sample's own face (within 90 degrees). That is a distance to
 * part of the surface, so never below the true distance to the surface that faces that way. */
#include "epr.h"

kernel void surface_distance(uint n_points, uint n_candidates,
                             global const float4 *points,     /* the samples: xyz */
                             global const float4 *normals,    /* their faces' unit normals (0: any facing) */
                             global const uint *candidates,   /* n_candidates faces of the other mesh per sample */
                             global const uint4 *faces,       /* the other mesh's faces */
                             global const float4 *face_normals, /* ... and their unit normals */
                             global const float4 *verts,
                             global float *distances)         /* per sample; INFINITY if no candidate faces its way */
{
    uint i = get_global_id(0);
    if (i >= n_points)
        return;
    float3 p = points[i].xyz, n = normals[i].xyz;
    int any = n.x == 0.0f && n.y == 0.0f && n.z == 0.0f; /* a degenerate sample face takes any facing */
    float best = INFINITY;
    for (uint k = 0; k < n_candidates; ++k) {
        uint j = candidates[i * n_candidates + k];
        if (!any && !(dot3(face_normals[j].xyz, n) > 0.0f))
            continue; /* faces the other way: not the surface this sample shows */
        uint4 f = faces[j];
        float3 a = verts[f.x].xyz, b = verts[f.y].xyz, c = verts[f.z].xyz;
        best = epr_fmin(best, len3(closest_on_triangle(p, a, b, c) - p));
    }
    distances[i] = best;
}
