/* cubemap.cl -- texel-buffer housekeeping shared by every technique, and the read mask. */
#include "epr.h"

/* Two-pass fallback: join the distance plane and the payload plane into packed words. Both
 * planes start all ones, so an untouched texel resolves to the empty word. */
kernel void resolve_planes(global const uint *planes, global ulong *words, uint n_texels)
{
    uint i = get_global_id(0);
    if (i < n_texels)
        words[i] = ((ulong)planes[i] << 32) | (ulong)planes[n_texels + i];
}

/* The read mask as a summed-area table, face by face: cube_lookups leaves read[t] = 1 on every
 * texel the eye reads (0 elsewhere); read_sat_rows then read_sat_cols turn each face in place
 * into S[y][x] = the read texels in rows <= y, columns <= x, so any box of a face is counted
 * with four reads (read_in_box in points.cl). gid(1) is a reflector slot (offset, res; res 0: no
 * map, nothing to do), gid(0) a face row of it (6 res of them) for the rows, a face's group of
 * SAT_COLS columns for the columns. */
kernel void read_sat_rows(global uint *read, global const uint2 *cube)
{
    uint r = get_global_id(0);
    uint2 m = cube[get_global_id(1)];
    if (r >= 6u * m.y)
        return;
    global uint *row = read + m.x + r * m.y;
    uint sum = 0;
    for (uint x = 0; x < m.y; ++x) {
        sum += row[x];
        row[x] = sum;
    }
}

/* Columns sixteen at a time, row after row: each step reads one contiguous run of a row (a
 * column at a time would stride a whole row between reads). */
#define SAT_COLS 16

kernel void read_sat_cols(global uint *read, global const uint2 *cube)
{
    uint g = get_global_id(0);
    uint2 m = cube[get_global_id(1)];
    uint groups = (m.y + SAT_COLS - 1u) / SAT_COLS;
    if (g >= 6u * groups)
        return;
    uint face = g / groups, x0 = (g - face * groups) * SAT_COLS, n = min((uint)SAT_COLS, m.y - x0);
    global uint *col = read + m.x + face * m.y * m.y + x0;
    uint sum[SAT_COLS];
    for (uint x = 0; x < SAT_COLS; ++x)
        sum[x] = 0u;
    for (uint y = 0; y < m.y; ++y, col += m.y)
        for (uint x = 0; x < n; ++x) {
            sum[x] += col[x];
            col[x] = sum[x];
        }
}
