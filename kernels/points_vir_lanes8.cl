/* points_vir_lanes8.cl -- VIR's point kernels; splats in runs of eight points a work item (in float8
 * lanes where the device has them; points_vir.cl: one point a work item).
 * VIR: spacing from the cube maps' texels, each point writes the one texel under it.
 * One traversal of the geometry per frame makes a point cloud for every cube map at once:
 *   vir_count_points      per listed triangle, its lattice spacing and cells (points_count.h)
 *   (host scan)           the counts' exclusive prefix sum: each triangle's first point
 *   vir_emit_points       per listed triangle, the points of its lattice (points_emit.h)
 *   vir_splat_points8     per point, atom_min into the texels of each map it reaches (points_splat8.h)
 *   vir_generate_splat8   the three in one (the fused option), no cloud stored (points_fused.h)
 * Each entry point is a shared body of the points_*.h stages; the technique and lanes are this
 * file's constants (points_common.h). The host picks the file and the entry points by name. */
enum { POINTS_EPR = 0, POINTS_LANES = 8 };

#include "points_fused.h"

kernel EPR_SCALAR_ITEMS void vir_count_points(COUNT_POINTS_PARAMS)
{
    count_points(COUNT_POINTS_ARGS);
}

kernel void vir_emit_points(EMIT_POINTS_PARAMS)
{
    emit_points(EMIT_POINTS_ARGS);
}

kernel void vir_splat_points8(SPLAT_POINTS_PARAMS)
{
    splat_points8(SPLAT_POINTS_ARGS);
}

kernel void vir_generate_splat8(GENERATE_SPLAT_PARAMS)
{
    generate_splat(GENERATE_SPLAT_ARGS);
}
