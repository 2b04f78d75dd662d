/* epr.h -- what every epr kernel shares: the packed texel word, the cube-face convention,
 * and the params structs (mirrored field for field by numpy dtypes in host/epr/structs.py and
 * checked against this device's layout at start-up).
 *
 * Compile-time choices arrive as -D options from the host's frozen RenderConfig; the defaults
 * below apply when a kernel is built by hand. */
#ifndef EPR_H
#define EPR_H

/* Contraction off in every kernel: no fused multiply-adds, so cross3(b, a) == -cross3(a, b) bit
 * for bit (what makes the point footprints' edge tests watertight) and the same source gives the
 * same bits whatever the compiler would have fused. */
#pragma OPENCL FP_CONTRACT OFF

/* Inline arithmetic (EPR_INLINE_MATH, the inline_math option). PoCL's CPU driver (3.0 as pip
 * ships it) calls its builtin library's dot, cross, length, fabs, ceil, min, ... out of line and
 * leaves `inline` functions out of line too: perf put a third of a frame's kernel time in those
 * calls and their argument traffic. Clang's __builtin_ forms are LLVM intrinsics (one
 * instruction, the same IEEE results), always_inline is honored, and dot3/cross3/len3 are
 * written out. 0 uses the OpenCL builtins throughout. */
#ifndef EPR_INLINE_MATH
#define EPR_INLINE_MATH 1
#endif
/* What the device's compiler accepts, probed by the host at device set-up (host/epr/device.py,
 * Features): a tiny program per feature is built, loaded and run, and its -D option says whether
 * it worked. The defaults apply when a kernel is built by hand.
 * EPR_CLANG_MATH: clang's __builtin_sqrtf/fabsf/fminf/fmaxf/floorf/ceilf/rintf (Oclgrind builds
 *   them but cannot load a kernel calling their LLVM intrinsics). 0: the OpenCL builtins of the
 *   same names, which give the same bits (fabs, fmin, fmax, floor, ceil, rint are exact in
 *   OpenCL C; sqrt is exact where the device rounds it correctly, see -cl-fp32-correctly-rounded-
 *   divide-sqrt, and the lanes call the same epr_sqrt as the scalar code either way).
 * EPR_CLANG_VECTORS: clang's __builtin_convertvector (the float8 lanes).
 * EPR_ALWAYS_INLINE: always_inline on the helpers (inlining one that returns a struct makes
 *   llvm.experimental.noalias.scope.decl, which Oclgrind cannot load unoptimized); 0: `inline`.
 * EPR_CLANG_CAS: clang's __sync_val_compare_and_swap on a global ulong (Oclgrind runs it as a
 *   no-op); 0: the extension's atom_cmpxchg.
 * EPR_HAVE_CTZ: OpenCL C 2.0's ctz without asking for 2.0 (PoCL has it, Intel's runtime at its
 *   default OpenCL C version does not); 0: epr_ctz counts with popcount.
 * EPR_VEC_LEN_HINT: cl_intel_vec_len_hint (Intel's CPU runtime); EPR_SCALAR_ITEMS then asks its
 *   compiler not to vectorize a kernel across work items. That compiler runs eight or sixteen work
 *   items in the lanes of one vector, masked through every branch: in a kernel whose items diverge
 *   (a triangle's pixel loop, a pixel's cube-map search) each vector runs its slowest lane's whole
 *   path. Measured there (bench/RESULTS.md, Portability): raster_color 8-10x slower vectorized
 *   than not. A kernel that takes it has items that diverge; 0 (every other compiler): nothing. */
#ifndef EPR_CLANG_MATH
#ifdef __clang__
#define EPR_CLANG_MATH 1
#else
#define EPR_CLANG_MATH 0
#endif
#endif
#ifndef EPR_CLANG_VECTORS
#ifdef __clang__
#define EPR_CLANG_VECTORS 1
#else
#define EPR_CLANG_VECTORS 0
#endif
#endif
#ifndef EPR_CLANG_CAS
#ifdef __clang__
#define EPR_CLANG_CAS 1
#else
#define EPR_CLANG_CAS 0
#endif
#endif
#ifndef EPR_ALWAYS_INLINE
#ifdef __clang__
#define EPR_ALWAYS_INLINE 1
#else
#define EPR_ALWAYS_INLINE 0
#endif
#endif
#ifndef EPR_HAVE_CTZ
#if __OPENCL_C_VERSION__ >= 200
#define EPR_HAVE_CTZ 1
#else
#define EPR_HAVE_CTZ 0
#endif
#endif
#ifndef EPR_VEC_LEN_HINT
#define EPR_VEC_LEN_HINT 0
#endif
#if EPR_VEC_LEN_HINT
#define EPR_SCALAR_ITEMS __attribute__((intel_vec_len_hint(1)))
#else
#define EPR_SCALAR_ITEMS
#endif
#if EPR_HAVE_CTZ
#define epr_ctz(x) ctz(x)
#else
/* trailing zeros of a nonzero x: the ones below its lowest set bit (ctz(0) is 32 in OpenCL;
 * (0 & -0) - 1 is all ones, popcount 32: the same) */
#define epr_ctz(x) popcount(((x) & (0u - (x))) - 1u)
#endif
/* Scalar math: clang's builtins (inlined) where the inline helpers are on and the compiler has
 * them, else the OpenCL builtins */
#if EPR_INLINE_MATH && EPR_CLANG_MATH
#define epr_fabs(x) __builtin_fabsf(x)
#define epr_fmin(a, b) __builtin_fminf(a, b)
#define epr_fmax(a, b) __builtin_fmaxf(a, b)
#define epr_floor(x) __builtin_floorf(x)
#define epr_ceil(x) __builtin_ceilf(x)
#define epr_rint(x) __builtin_rintf(x)
#define epr_sqrt(x) __builtin_sqrtf(x)
#else
#define epr_fabs(x) fabs(x)
#define epr_fmin(a, b) fmin(a, b)
#define epr_fmax(a, b) fmax(a, b)
#define epr_floor(x) floor(x)
#define epr_ceil(x) ceil(x)
#define epr_rint(x) rint(x)
#define epr_sqrt(x) sqrt(x)
#endif
#if EPR_INLINE_MATH
#if EPR_ALWAYS_INLINE
#define EPR_INLINE inline __attribute__((always_inline))
#else
#define EPR_INLINE inline
#endif
EPR_INLINE float dot2(float2 a, float2 b) { return a.x * b.x + a.y * b.y; }
EPR_INLINE float dot3(float3 a, float3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
EPR_INLINE float dot4(float4 a, float4 b) { return a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w; }
EPR_INLINE float3 cross3(float3 a, float3 b)
{
    return (float3)(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
EPR_INLINE float len3(float3 a) { return epr_sqrt(dot3(a, a)); }
#else
#define EPR_INLINE inline
#define dot2(a, b) dot(a, b)
#define dot3(a, b) dot(a, b)
#define dot4(a, b) dot(a, b)
#define cross3(a, b) cross(a, b)
#define len3(a) length(a)
#endif
/* Vector code (the float8 lanes of the splat and the rasterizer's cull) spells out the scalar
 * helpers' arithmetic lane by lane; that is the same bits only when the helpers are the inline
 * ones above (dot3, cross3, len3 written out), so the lanes are used only then, and only where
 * clang's vector conversions are there. */
#ifndef EPR_VECTOR_EXACT /* -DEPR_VECTOR_EXACT=0 forces the scalar code (tests compare the two) */
#if EPR_INLINE_MATH && EPR_CLANG_VECTORS
#define EPR_VECTOR_EXACT 1
#else
#define EPR_VECTOR_EXACT 0
#endif
#endif
#if EPR_VECTOR_EXACT
/* Eight lanes and their elements (vectors go to scalar code lane by lane through these). */
typedef union { float8 v; float a[8]; } f8_t;
typedef union { int8 v; int a[8]; } i8_t;
typedef union { uint8 v; uint a[8]; } u8_t;
/* Lane-wise helpers with the scalar ones' results (comparisons give -1 / 0 lanes; the
 * OpenCL builtins would be out-of-line calls in PoCL). */
EPR_INLINE float8 fabs8(float8 x) { return as_float8(as_uint8(x) & 0x7fffffffu); }
EPR_INLINE float8 max8(float8 a, float8 b) { return a > b ? a : b; } /* epr_fmax for non-NaN lanes */
EPR_INLINE int8 min8i(int8 a, int8 b) { return a < b ? a : b; }
EPR_INLINE int8 max8i(int8 a, int8 b) { return a > b ? a : b; }
EPR_INLINE int any8(int8 m)
{
    int4 a = m.lo | m.hi;
    int2 b = a.lo | a.hi;
    return (b.x | b.y) != 0;
}
EPR_INLINE float8 sqrt8(float8 x) { f8_t u = {x}; for (int l = 0; l < 8; ++l) u.a[l] = epr_sqrt(u.a[l]); return u.v; }
EPR_INLINE float8 ceil8(float8 x) { f8_t u = {x}; for (int l = 0; l < 8; ++l) u.a[l] = epr_ceil(u.a[l]); return u.v; }
EPR_INLINE float8 floor8(float8 x) { f8_t u = {x}; for (int l = 0; l < 8; ++l) u.a[l] = epr_floor(u.a[l]); return u.v; }
/* clampf(x, 0, 1) lane by lane: NaN to 0 (fmin/fmax order) */
EPR_INLINE float8 clamp01_8(float8 x) { float8 y = x > 0.0f ? x : (float8)(0.0f); return y < 1.0f ? y : (float8)(1.0f); }
#endif
/* fmin/fmax order: a NaN x clamps to lo */
EPR_INLINE float clampf(float x, float lo, float hi) { return epr_fmin(epr_fmax(x, lo), hi); }
EPR_INLINE int min_i(int a, int b) { return a < b ? a : b; }
EPR_INLINE int max_i(int a, int b) { return a > b ? a : b; }
EPR_INLINE int clamp_i(int x, int lo, int hi) { return min_i(max_i(x, lo), hi); }
EPR_INLINE long min_l(long a, long b) { return a < b ? a : b; }
EPR_INLINE long max_l(long a, long b) { return a > b ? a : b; }

/* 1: texels are written with 64-bit atom_min in one pass. 0: the two-pass fallback
 * (32-bit atomic_min on the distance, then atomic_min on the payload of the winning distance). */
#ifndef EPR_ATOMICS64
#define EPR_ATOMICS64 1
#endif
/* Which pass of the fallback this build is (1: distance, 2: payload). Ignored with 64-bit atomics. */
#ifndef EPR_PASS
#define EPR_PASS 1
#endif

#if EPR_ATOMICS64
#pragma OPENCL EXTENSION cl_khr_int64_base_atomics : enable
#pragma OPENCL EXTENSION cl_khr_int64_extended_atomics : enable
/* One 64-bit word per texel: distance bits high, payload low. */
#define TEXEL_BUF global ulong *
#else
/* Two 32-bit planes in one buffer: distance bits at [i], payload at [n_texels + i]. */
#define TEXEL_BUF global uint *
#endif

#define EPR_EMPTY_WORD 0xffffffffffffffffUL
#define EPR_NO_OBJECT 0xffffffffu

/* Packed texel: (float_as_uint(distance) << 32) | payload. Distances are >= 0, so the integer
 * order of the word is the distance order; atom_min keeps the nearest surface. Equal distances
 * resolve to the smaller payload (color word or triangle id), in both atomic paths, so the result
 * never depends on thread order. */
EPR_INLINE ulong pack_texel(float dist, uint payload)
{
    return ((ulong)as_uint(dist) << 32) | (ulong)payload;
}

#if EPR_ATOMICS64
/* 64-bit compare-and-swap of a texel word, returning the word it found: clang's builtin where the
 * inline arithmetic is (PoCL calls its atom_cmpxchg and atom_min out of line), else the extension's. */
#if EPR_INLINE_MATH && EPR_CLANG_CAS
#define epr_cas64(p, expected, v) __sync_val_compare_and_swap((volatile global ulong *)(p), expected, v)
#else
#define epr_cas64(p, expected, v) atom_cmpxchg(p, expected, v)
#endif

/* Keep the smaller of word v and the one at buf[idx], from `seen`, a word read there before: a
 * compare-and-swap loop, which leaves the word atom_min would (the smaller of all written), here
 * without PoCL's out-of-line atom_min call. */
EPR_INLINE void texel_min_seen(global ulong *buf, uint idx, ulong v, ulong seen)
{
    while (v < seen) {
        ulong found = epr_cas64(buf + idx, seen, v);
        if (found == seen)
            return;
        seen = found; /* another write came between: compare with it */
    }
}
#endif

/* Keep the nearer of what is stored at texel `idx` and (dist, payload). */
EPR_INLINE void texel_min(TEXEL_BUF buf, uint n_texels, uint idx, float dist, uint payload)
{
#if EPR_ATOMICS64
    atom_min(buf + idx, pack_texel(dist, payload));
#elif EPR_PASS == 1
    atomic_min(buf + idx, as_uint(dist));
#else
    /* pass 2: only fragments at the winning distance compete, on their payload */
    if (buf[idx] == as_uint(dist))
        atomic_min(buf + n_texels + idx, payload);
#endif
}

/* Linear float color in [0,1] to RGBA8 (R in the low byte). */
EPR_INLINE uint pack_rgba8(float3 c)
{
    /* round half to even, as convert_uint_sat_rte; NaN clamps to 0 */
    uint r = (uint)epr_rint(clampf(c.x, 0.0f, 1.0f) * 255.0f), g = (uint)epr_rint(clampf(c.y, 0.0f, 1.0f) * 255.0f),
         b = (uint)epr_rint(clampf(c.z, 0.0f, 1.0f) * 255.0f);
    return r | (g << 8) | (b << 16) | (255u << 24);
}

EPR_INLINE float3 unpack_rgba8(uint w)
{
    return (float3)((float)(w & 255u), (float)((w >> 8) & 255u), (float)((w >> 16) & 255u)) * (1.0f / 255.0f);
}

#include "cube.h"

/* ---- params structs (host mirror: host/epr/structs.py) ---- */

/* transform_shade: object-local vertices to frame-relative world space, per-vertex lighting. */
typedef struct {
    float4 light_pos;   /* xyz: point light, relative to the frame origin (scene units) */
    float4 light_color; /* rgb: linear light color */
    float ambient;      /* ambient fraction of the albedo, [0, 1] */
    uint n_vertices;    /* vertices to process */
    uint pad0, pad1;
} shade_params;

/* raster_*: one perspective view (a cube face or the eye). A point p relative to the frame
 * origin maps to homogeneous screen coordinates X = dot(row_x, q), Y = dot(row_y, q),
 * W = dot(row_w, q) with q = p - origin; the pixel is (X/W, Y/W), row 0 at the top. */
typedef struct {
    float4 row_x;       /* xyz: screen-x row of the view matrix (pixels) */
    float4 row_y;       /* xyz: screen-y row (pixels) */
    float4 row_w;       /* xyz: unit view axis; W is the depth along it (scene units) */
    float4 origin;      /* xyz: view center relative to the frame origin (scene units) */
    int width, height;  /* viewport in pixels */
    float near;         /* near plane: W >= near is drawn (scene units, > 0) */
    uint skip_object;   /* triangles of this object are left out (a reflector's own), or EPR_NO_OBJECT */
    uint n_triangles;   /* triangles to process */
    uint out_offset;    /* first texel of this view in the output buffer */
    uint n_texels;      /* texels in the whole output buffer (fallback payload plane offset) */
    uint pad0;
} view_params;

/* composite: shade the eye's pixels from the eye pass and the cube maps. */
typedef struct {
    float4 right;       /* xyz: camera right * tan(half horizontal fov) */
    float4 up;          /* xyz: camera up * tan(half vertical fov) */
    float4 forward;     /* xyz: unit view direction */
    float4 background;  /* rgb: color of rays that hit nothing (linear) */
    int width, height;  /* image size in pixels */
    uint n_reflectors;  /* entries in the reflector tables */
    uint pad0;
} composite_params;

/* points_*: the point techniques' per-frame sampling and splatting. */
typedef struct {
    float4 eye;            /* xyz: eye position relative to the frame origin */
    float eye_angle;       /* smallest angle one eye pixel subtends (radians) */
    float density_scale;   /* EPR: spacing = path length * eye_angle / density_scale */
    uint n_triangles;      /* triangles to sample */
    uint n_reflectors;     /* slots in the reflector tables (inactive ones have res 0) */
    uint max_points;       /* per-triangle point cap (documented bound; capped triangles are counted) */
    uint n_points;         /* points in the cloud (splat) */
    uint n_texels;         /* texels in the whole atlas (fallback payload plane offset) */
    uint first_triangle;   /* emit: the chunk's first triangle (n_triangles is one past its last) */
    uint first_point;      /* emit: the scan offset of the chunk's first point (its index 0) */
    uint mask_words;       /* words per reflector-slot mask (of a sampling group, of a listed triangle) */
    uint read_mask;        /* EPR: 1 when count_points' read_sat holds this frame's read mask */
    uint pad2;
} points_params;

/* One point of the cloud (64 bytes). */
typedef struct {
    float4 pos;            /* xyz: lattice position (relative to the frame origin); w: spacing s */
    float4 axis_u;         /* xyz: unit lattice axis along the triangle's longest edge */
    float4 normal;         /* xyz: unit normal of the source triangle */
    uint color;            /* RGBA8 shaded color at the point */
    uint object;           /* object the point belongs to (kept out of its own cube map) */
    uint triangle;         /* source triangle (its edges clip the footprint) */
    uint entry;            /* its triangle's list entry (whose reach mask says which cube maps it splats into) */
} point_t;

/* Closest point of triangle abc to p (Voronoi-region walk over vertices, edges, face). */
EPR_INLINE float3 closest_on_triangle(float3 p, float3 a, float3 b, float3 c)
{
    float3 ab = b - a, ac = c - a, ap = p - a;
    float d1 = dot3(ab, ap), d2 = dot3(ac, ap);
    if (d1 <= 0.0f && d2 <= 0.0f) return a;
    float3 bp = p - b;
    float d3 = dot3(ab, bp), d4 = dot3(ac, bp);
    if (d3 >= 0.0f && d4 <= d3) return b;
    float vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0f && d1 >= 0.0f && d3 <= 0.0f) return a + ab * (d1 / (d1 - d3));
    float3 cp = p - c;
    float d5 = dot3(ab, cp), d6 = dot3(ac, cp);
    if (d6 >= 0.0f && d5 <= d6) return c;
    float vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0f && d2 >= 0.0f && d6 <= 0.0f) return a + ac * (d2 / (d2 - d6));
    float va = d3 * d6 - d5 * d4;
    if (va <= 0.0f && (d4 - d3) >= 0.0f && (d5 - d6) >= 0.0f)
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    float den = 1.0f / (va + vb + vc);
    return a + ab * (vb * den) + ac * (vc * den);
}

#endif
