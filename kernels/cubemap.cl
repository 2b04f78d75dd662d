/* cubemap.cl -- texel-buffer housekeeping shared by every technique. */
#include "epr.h"

/* Two-pass fallback: join the distance plane and the payload plane into packed words. Both
 * planes start all ones, so an untouched texel resolves to the empty word. */
kernel void resolve_planes(global const uint *planes, global ulong *words, uint n_texels)
{
    uint i = get_global_id(0);
    if (i < n_texels)
        words[i] = ((ulong)planes[i] << 32) | (ulong)planes[n_texels + i];
}
