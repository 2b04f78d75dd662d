/* points_epr.cl -- EPR's point kernels; splats one point a work item (points_epr_lanes8.cl:
 * runs of eight).
 * EPR: spacing from the eye (never finer than VIR), each point's footprint (its lattice cell
 * clipped to its triangle) splats every texel it covers; the count writes small (triangle, map)
 * pairs itself and drops the maps the eye does not read.
 * One traversal of the geometry per frame makes a point cloud for every cube map at once:
 *   epr_count_points      per listed triangle, its lattice spacing and cells (points_count.h)
 *   (host scan)           the counts' exclusive prefix sum: each triangle's first point
 *   epr_emit_points       per listed triangle, the points of its lattice (points_emit.h)
 *   epr_splat_points      per point, atom_min into the texels of each map it reaches (points_splat.h)
 *   epr_generate_splat    the three in one (the fused option), no cloud stored (points_fused.h)
 *   epr_group_reads       per sampling group, the maps whose read masks it can touch (points_groups.h)
 * Each entry point is a shared body of the points_*.h stages; the technique and lanes are this
 * file's constants (points_common.h). The host picks the file and the entry points by name. */
enum { POINTS_EPR = 1, POINTS_LANES = 1 };

#include "points_fused.h"
#include "points_groups.h"

kernel EPR_SCALAR_ITEMS void epr_count_points(COUNT_POINTS_PARAMS)
{
    count_points(COUNT_POINTS_ARGS);
}

kernel void epr_emit_points(EMIT_POINTS_PARAMS)
{
    emit_points(EMIT_POINTS_ARGS);
}

kernel void epr_splat_points(SPLAT_POINTS_PARAMS)
{
    splat_points(SPLAT_POINTS_ARGS);
}

kernel void epr_generate_splat(GENERATE_SPLAT_PARAMS)
{
    generate_splat(GENERATE_SPLAT_ARGS);
}

kernel void epr_group_reads(GROUP_READS_PARAMS)
{
    group_reads(GROUP_READS_ARGS);
}
