/* bench.cl -- microbenchmark-only kernels: the device's own ceilings, measured in the same run
 * as the kernels they are read against (epr bench kernels). Not used by the renderer. */
#pragma OPENCL EXTENSION cl_khr_int64_base_atomics : enable
#pragma OPENCL EXTENSION cl_khr_int64_extended_atomics : enable

/* Streaming copy: each work item moves one float4 (16 bytes read + 16 written). */
kernel void stream_copy(global const float4 *src, global float4 *dst, uint n)
{
    uint i = get_global_id(0);
    if (i < n)
        dst[i] = src[i];
}

/* Random-address 64-bit atom_min: each work item hashes its id to a texel of `buf` (n_texels
 * words) and atom_mins a word there, as the splat kernel does with packed distance|color words.
 * The hash (a 32-bit integer mix) spreads addresses uniformly, so few collide and caches help
 * little: the atomic ceiling of a scatter over a cube-map-sized buffer. */
kernel void random_atom_min(global ulong *buf, uint n_texels, uint n_items, uint seed)
{
    uint i = get_global_id(0);
    if (i >= n_items)
        return;
    uint h = i * 0x9E3779B9u + seed;
    h ^= h >> 16; h *= 0x7feb352du; h ^= h >> 15; h *= 0x846ca68bu; h ^= h >> 16;
    uint idx = h % n_texels;
    /* the value: a distance-like high word from the hash, the item id low */
    atom_min(buf + idx, ((ulong)(h | 1u) << 32) | (ulong)i);
}
