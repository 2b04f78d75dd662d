/* composite.cl -- deferred shading of the eye's view: each pixel's triangle id from the eye
 * pass becomes a diffuse color, or a mirror lookup in its reflector's cube map (chosen before
 * the cube maps are drawn, so they can skip the texels nobody reads). */
#include "epr.h"

#define NO_LOOKUP 0xffffffffu

/* Atlas index of the nearest texel in direction d of the cube map at `offset` with `res` texels
 * a side. */
EPR_INLINE uint cube_texel(uint offset, uint res, float3 d)
{
    float sc, tc, ma;
    int f = cube_face(d, &sc, &tc, &ma);
    float s = 0.5f * (sc / ma + 1.0f), t = 0.5f * (tc / ma + 1.0f);
    int col = clamp_i((int)epr_floor(s * (float)res), 0, (int)res - 1);
    int row = clamp_i((int)epr_floor(t * (float)res), 0, (int)res - 1);
    return offset + ((uint)f * res + (uint)row) * res + (uint)col;
}

/* ---- seamless bilinear lookups (GL_TEXTURE_CUBE_MAP_SEAMLESS) ----
 * The 2x2 texels about a direction's point on its face, weighted bilinearly between their centers.
 * A texel of the footprint past one edge of the face is the neighbour face's texel across that edge
 * (the face folded over the edge: the same distance past the edge, the same place along it); past
 * two edges (at a cube corner) there is none, and its weight goes in equal parts to the other three
 * (GL's average of the three texels that meet at the corner). */
#define NO_TEXEL 0xffffffffu

/* Atlas index of texel (col, row) of face f, folded onto the neighbour face when it lies past one
 * edge; NO_TEXEL past two. */
EPR_INLINE uint seamless_texel(uint offset, int res, int f, int col, int row)
{
    int out_c = col < 0 || col >= res, out_r = row < 0 || row >= res;
    if (out_c && out_r)
        return NO_TEXEL;
    if (!out_c && !out_r)
        return offset + ((uint)f * (uint)res + (uint)row) * (uint)res + (uint)col;
    float sc = 2.0f * ((float)col + 0.5f) / (float)res - 1.0f, tc = 2.0f * ((float)row + 0.5f) / (float)res - 1.0f;
    float3 axis = face_direction(f, 0.0f, 0.0f); /* the face's own axis */
    float3 d = out_c ? face_direction(f, sc > 0.0f ? 1.0f : -1.0f, tc) - (epr_fabs(sc) - 1.0f) * axis
                     : face_direction(f, sc, tc > 0.0f ? 1.0f : -1.0f) - (epr_fabs(tc) - 1.0f) * axis;
    return cube_texel(offset, (uint)res, d); /* a texel center of the neighbour: far from its texel's edges */
}

/* The footprint of direction d: four atlas texels (NO_TEXEL: the missing corner) and weights. */
EPR_INLINE void cube_footprint(uint offset, uint res, float3 d, uint *texel, float *weight)
{
    float sc, tc, ma;
    int f = cube_face(d, &sc, &tc, &ma);
    float u = 0.5f * (sc / ma + 1.0f) * (float)res - 0.5f, v = 0.5f * (tc / ma + 1.0f) * (float)res - 0.5f;
    float u0 = epr_floor(u), v0 = epr_floor(v);
    float au = u - u0, av = v - v0;
    weight[0] = (1.0f - au) * (1.0f - av); weight[1] = au * (1.0f - av);
    weight[2] = (1.0f - au) * av;          weight[3] = au * av;
    float missing = 0.0f;
    for (int i = 0; i < 4; ++i) {
        texel[i] = seamless_texel(offset, (int)res, f, (int)u0 + (i & 1), (int)v0 + (i >> 1));
        if (texel[i] == NO_TEXEL) {
            missing = weight[i];
            weight[i] = 0.0f;
        }
    }
    for (int i = 0; i < 4; ++i)
        if (texel[i] != NO_TEXEL)
            weight[i] += missing / 3.0f; /* at most one is missing; otherwise missing is 0 */
}

/* Sets read[] for every texel of d's footprint. */
EPR_INLINE void mark_footprint(global uint *read, uint offset, uint res, float3 d)
{
    uint texel[4];
    float weight[4];
    cube_footprint(offset, res, d, texel, weight);
    for (int i = 0; i < 4; ++i)
        if (texel[i] != NO_TEXEL)
            read[texel[i]] = 1u;
}

/* The unit primary ray through pixel (x, y) (the eye is the frame origin) and the barycentrics
 * of its hit on triangle tri's plane (Moller-Trumbore), clamped so a pixel center a snapping
 * step outside the edge does not extrapolate. */
EPR_INLINE float3 pixel_hit(const composite_params *p, int x, int y, global const float4 *pos, uint4 tri,
                            float3 *bary)
{
    float fx = 2.0f * ((float)x + 0.5f) / (float)p->width - 1.0f;
    float fy = 2.0f * ((float)y + 0.5f) / (float)p->height - 1.0f;
    float3 d = p->forward.xyz + fx * p->right.xyz - fy * p->up.xyz;
    d /= len3(d);
    float3 p0 = pos[tri.x].xyz, e1 = pos[tri.y].xyz - p0, e2 = pos[tri.z].xyz - p0;
    float3 pv = cross3(d, e2);
    float det = dot3(e1, pv);
    float b1 = 0.0f, b2 = 0.0f;
    if (epr_fabs(det) > 0.0f) {
        float inv = 1.0f / det;
        float3 tv = -p0;
        b1 = dot3(tv, pv) * inv;
        b2 = dot3(d, cross3(tv, e1)) * inv;
    }
    b1 = clampf(b1, 0.0f, 1.0f); b2 = clampf(b2, 0.0f, 1.0f - b1);
    *bary = (float3)(1.0f - b1 - b2, b1, b2);
    return d;
}

/* The texel each mirror pixel of the eye pass reads: the reflection of its view ray about the
 * interpolated normal, looked up nearest in its reflector's cube map (NO_LOOKUP for every other
 * pixel). It needs only the frame's cube-map layout, so it runs before the cube maps are drawn;
 * with `mark`, it also sets read[texel] = 1 (the read mask; every writer stores the same 1), for
 * the whole footprint with `bilinear`, which also keeps the direction for the composite. */
kernel EPR_SCALAR_ITEMS void cube_lookups(composite_params p,
                         global const ulong *eye,            /* W*H words: depth | triangle id */
                         global const float4 *pos,           /* per vertex, relative to the eye */
                         global const float4 *nrm,           /* per vertex unit normal */
                         global const uint4 *tris,           /* vertex indices, object id */
                         global const int *object_reflector, /* reflector slot per object, -1 if none */
                         global const uint2 *cube,           /* per reflector slot: atlas offset, res (0: no map) */
                         global uint *lookup,                /* W*H: atlas texel index, or NO_LOOKUP */
                         global float4 *lookup_dir,          /* W*H: the reflected direction (with bilinear) */
                         global uint *read,                  /* per atlas texel: 1 where read (with mark) */
                         uint mark,
                         uint bilinear)                      /* the composite filters: keep (and mark) the footprint */
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= p.width || y >= p.height)
        return;
    uint pix = (uint)y * (uint)p.width + (uint)x;
    ulong w = eye[pix];
    uint out = NO_LOOKUP;
    if (w != EPR_EMPTY_WORD) {
        uint4 tri = tris[(uint)(w & 0xffffffffUL)];
        int slot = object_reflector[tri.w];
        if (slot >= 0 && cube[slot].y > 0) {
            float3 b;
            float3 d = pixel_hit(&p, x, y, pos, tri, &b);
            float3 n = b.x * nrm[tri.x].xyz + b.y * nrm[tri.y].xyz + b.z * nrm[tri.z].xyz;
            float nl = len3(n);
            n = nl > 0.0f ? n / nl : -d;
            if (dot3(n, d) > 0.0f) /* seen from behind: mirror about the visible side */
                n = -n;
            float3 r = d - 2.0f * dot3(d, n) * n;
            out = cube_texel(cube[slot].x, cube[slot].y, r);
            if (bilinear)
                lookup_dir[pix] = (float4)(r, 0.0f);
            if (mark && bilinear)
                mark_footprint(read, cube[slot].x, cube[slot].y, r);
            else if (mark)
                read[out] = 1u;
        }
    }
    lookup[pix] = out;
}

/* A mirror pixel's shade: its texel's color tinted, or the background where no point reached it
 * (counted in *empty); *mirror counts the pixel. */
EPR_INLINE float3 mirror_texel(const composite_params *p, ulong c, float3 tint, uint *mirror, uint *empty)
{
    ++*mirror;
    if (c == EPR_EMPTY_WORD) {
        ++*empty;
        return p->background.xyz;
    }
    return unpack_rgba8((uint)(c & 0xffffffffUL)) * tint;
}

/* A mirror pixel's shade with the seamless bilinear filter: the footprint's non-empty texels
 * blended, their weights renormalized (a hole or a texel nothing reached does not darken the
 * rest), tinted; the background where all are empty (counted in *empty). */
EPR_INLINE float3 mirror_bilinear(const composite_params *p, global const ulong *atlas, uint2 m, float3 d, float3 tint,
                                  uint *mirror, uint *empty)
{
    ++*mirror;
    uint texel[4];
    float weight[4];
    cube_footprint(m.x, m.y, d, texel, weight);
    float3 sum = (float3)(0.0f);
    float total = 0.0f;
    for (int i = 0; i < 4; ++i) {
        if (texel[i] == NO_TEXEL)
            continue;
        ulong c = atlas[texel[i]];
        if (c == EPR_EMPTY_WORD)
            continue;
        sum += weight[i] * unpack_rgba8((uint)(c & 0xffffffffUL));
        total += weight[i];
    }
    if (!(total > 0.0f)) {
        ++*empty;
        return p->background.xyz;
    }
    return sum / total * tint;
}

/* One pixel's shade: background, the cube-map texel cube_lookups chose (tinted; *mirror and
 * *empty count it), or the vertex colors at the hit. */
EPR_INLINE float3 composite_pixel(const composite_params *p, int x, int y, ulong w, uint l, global const float4 *pos,
                                  global const float4 *color, global const uint4 *tris,
                                  global const int *object_reflector, global const float4 *tint,
                                  global const ulong *atlas, global const uint2 *cube, global const float4 *lookup_dir,
                                  uint pix, uint bilinear, uint *mirror, uint *empty)
{
    if (w == EPR_EMPTY_WORD)
        return p->background.xyz;
    uint4 tri = tris[(uint)(w & 0xffffffffUL)];
    if (l != NO_LOOKUP && bilinear) {
        int slot = object_reflector[tri.w];
        return mirror_bilinear(p, atlas, cube[slot], lookup_dir[pix].xyz, tint[slot].xyz, mirror, empty);
    }
    if (l != NO_LOOKUP)
        return mirror_texel(p, atlas[l], tint[object_reflector[tri.w]].xyz, mirror, empty);
    float3 b;
    pixel_hit(p, x, y, pos, tri, &b);
    return b.x * color[tri.x].xyz + b.y * color[tri.y].xyz + b.z * color[tri.z].xyz;
}

#if EPR_VECTOR_EXACT
/* The diffuse shade of pixels x0 .. x0+7 of row y, lane l on triangle tri[l]: pixel_hit and
 * composite_pixel's blend lane by lane (the same bits). Its divisions and square root are most of
 * the composite's time. */
EPR_INLINE void diffuse8(const composite_params *p, int x0, int y, const uint4 *tri, int one, global const float4 *pos,
                         global const float4 *color, f8_t *r, f8_t *g, f8_t *bl)
{
    f8_t p0x, p0y, p0z, e1x, e1y, e1z, e2x, e2y, e2z;
    if (one) { /* one triangle under all eight (most runs): its vertices once */
        float3 p0 = pos[tri[0].x].xyz, e1 = pos[tri[0].y].xyz - p0, e2 = pos[tri[0].z].xyz - p0;
        p0x.v = p0.x; p0y.v = p0.y; p0z.v = p0.z;
        e1x.v = e1.x; e1y.v = e1.y; e1z.v = e1.z;
        e2x.v = e2.x; e2y.v = e2.y; e2z.v = e2.z;
    } else {
        for (int l = 0; l < 8; ++l) {
            float3 p0 = pos[tri[l].x].xyz, e1 = pos[tri[l].y].xyz - p0, e2 = pos[tri[l].z].xyz - p0;
            p0x.a[l] = p0.x; p0y.a[l] = p0.y; p0z.a[l] = p0.z;
            e1x.a[l] = e1.x; e1y.a[l] = e1.y; e1z.a[l] = e1.z;
            e2x.a[l] = e2.x; e2y.a[l] = e2.y; e2z.a[l] = e2.z;
        }
    }
    const float8 lane = (float8)(0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f, 7.0f);
    /* (float)x0 + l is exact: pixel coordinates stay far below 2^24 */
    float8 fx = 2.0f * (((float8)((float)x0) + lane) + 0.5f) / (float)p->width - 1.0f;
    float fy = 2.0f * ((float)y + 0.5f) / (float)p->height - 1.0f;
    float8 dx = p->forward.x + fx * p->right.x - fy * p->up.x;
    float8 dy = p->forward.y + fx * p->right.y - fy * p->up.y;
    float8 dz = p->forward.z + fx * p->right.z - fy * p->up.z;
    float8 len = sqrt8(dx * dx + dy * dy + dz * dz);
    dx /= len; dy /= len; dz /= len;
    float8 pvx = dy * e2z.v - dz * e2y.v, pvy = dz * e2x.v - dx * e2z.v, pvz = dx * e2y.v - dy * e2x.v;
    float8 det = e1x.v * pvx + e1y.v * pvy + e1z.v * pvz;
    int8 hit = fabs8(det) > 0.0f;
    float8 inv = 1.0f / det;
    float8 tx = -p0x.v, ty = -p0y.v, tz = -p0z.v;
    float8 qx = ty * e1z.v - tz * e1y.v, qy = tz * e1x.v - tx * e1z.v, qz = tx * e1y.v - ty * e1x.v;
    float8 b1 = hit ? (tx * pvx + ty * pvy + tz * pvz) * inv : (float8)(0.0f);
    float8 b2 = hit ? (dx * qx + dy * qy + dz * qz) * inv : (float8)(0.0f);
    b1 = clamp01_8(b1);
    float8 hi = 1.0f - b1;
    b2 = b2 > 0.0f ? b2 : (float8)(0.0f); /* clampf(b2, 0, hi): a NaN to 0 */
    b2 = b2 < hi ? b2 : hi;
    float8 b0 = 1.0f - b1 - b2;
    if (one) {
        float4 a = color[tri[0].x], b = color[tri[0].y], c = color[tri[0].z];
        r->v = b0 * a.x + b1 * b.x + b2 * c.x;
        g->v = b0 * a.y + b1 * b.y + b2 * c.y;
        bl->v = b0 * a.z + b1 * b.z + b2 * c.z;
        return;
    }
    f8_t ca[3], cb[3], cc[3];
    for (int l = 0; l < 8; ++l) {
        float4 a = color[tri[l].x], b = color[tri[l].y], c = color[tri[l].z];
        ca[0].a[l] = a.x; ca[1].a[l] = a.y; ca[2].a[l] = a.z;
        cb[0].a[l] = b.x; cb[1].a[l] = b.y; cb[2].a[l] = b.z;
        cc[0].a[l] = c.x; cc[1].a[l] = c.y; cc[2].a[l] = c.z;
    }
    r->v = b0 * ca[0].v + b1 * cb[0].v + b2 * cc[0].v;
    g->v = b0 * ca[1].v + b1 * cb[1].v + b2 * cc[1].v;
    bl->v = b0 * ca[2].v + b1 * cb[2].v + b2 * cc[2].v;
}
#endif

/* Shade every pixel of the eye pass, eight of a row a work item (W/8 x H of them). */
kernel EPR_SCALAR_ITEMS void composite(composite_params p,
                      global const ulong *eye,            /* W*H words: depth | triangle id */
                      global const float4 *pos,           /* per vertex, relative to the eye */
                      global const float4 *color,         /* per vertex shaded color */
                      global const uint4 *tris,           /* vertex indices, object id */
                      global const int *object_reflector, /* reflector slot per object, -1 if none */
                      global const float4 *tint,          /* per reflector slot: mirror tint rgb */
                      global const uint *lookup,          /* W*H: cube_lookups' texel, or NO_LOOKUP */
                      global const float4 *lookup_dir,    /* W*H: the lookup's direction (with bilinear) */
                      global const uint2 *cube,           /* per reflector slot: atlas offset, res */
                      uint bilinear,                      /* filter the mirror lookups (else the nearest texel) */
                      global const ulong *atlas,          /* every cube map's texels */
                      global float *image,                /* W*H linear rgb, packed (3 floats a pixel) */
                      global uint *counters)              /* [0] reflective pixels, [1] of them reading an empty texel */
{
    int x0 = 8 * (int)get_global_id(0), y = get_global_id(1);
    if (x0 >= p.width || y >= p.height)
        return;
    uint row = (uint)y * (uint)p.width, mirror = 0, empty = 0;
    int n = min_i(8, p.width - x0), diffuse = 0; /* lanes shaded in diffuse8 */
#if EPR_VECTOR_EXACT
    /* the diffuse pixels in lanes, the rest (background, mirrors) one by one below */
    uint4 tri[8];
    uint id[8];
    int first = -1;
    for (int l = 0; l < n; ++l) {
        ulong w = eye[row + (uint)(x0 + l)];
        if (w != EPR_EMPTY_WORD && lookup[row + (uint)(x0 + l)] == NO_LOOKUP) {
            id[l] = (uint)(w & 0xffffffffUL);
            diffuse |= 1 << l;
            if (first < 0)
                first = l;
        }
    }
    if (diffuse) {
        int one = 1;
        for (int l = 0; l < 8; ++l) { /* lanes without a diffuse pixel shade a copy of one that has */
            if (!(diffuse & (1 << l)))
                id[l] = id[first];
            one &= id[l] == id[first];
        }
        if (one)
            tri[0] = tris[id[first]];
        else
            for (int l = 0; l < 8; ++l)
                tri[l] = tris[id[l]];
        f8_t r, g, b;
        diffuse8(&p, x0, y, tri, one, pos, color, &r, &g, &b);
        for (int l = 0; l < n; ++l)
            if (diffuse & (1 << l))
                vstore3((float3)(r.a[l], g.a[l], b.a[l]), row + (uint)(x0 + l), image);
    }
#endif
    for (int l = 0; l < n; ++l) {
        if (diffuse & (1 << l))
            continue;
        uint pix = row + (uint)(x0 + l);
        vstore3(composite_pixel(&p, x0 + l, y, eye[pix], lookup[pix], pos, color, tris, object_reflector, tint,
                                atlas, cube, lookup_dir, pix, bilinear, &mirror, &empty),
                pix, image);
    }
    /* one atomic per counter and work item, not per pixel */
    if (mirror)
        atomic_add(counters, mirror);
    if (empty)
        atomic_add(counters + 1, empty);
}

/* Which objects the eye pass shows (so which reflectors the eye actually sees this frame):
 * seen[object] becomes nonzero. Only the first pixel of each run of an object's pixels (in pixel
 * order) pays an atomic: a pixel whose predecessor shows the same object leaves it to that one
 * (a per-pixel atomic would make every pixel contend for its object's word; reading `seen` first,
 * as this did, is a data race with the others' atomics, which Oclgrind reports). */
kernel void objects_seen(global const ulong *eye, global const uint4 *tris, global uint *seen, uint n_pixels)
{
    uint i = get_global_id(0);
    if (i >= n_pixels)
        return;
    ulong w = eye[i];
    if (w == EPR_EMPTY_WORD)
        return;
    uint o = tris[(uint)(w & 0xffffffffUL)].w;
    if (i > 0) {
        ulong prev = eye[i - 1];
        if (prev != EPR_EMPTY_WORD && tris[(uint)(prev & 0xffffffffUL)].w == o)
            return;
    }
    atomic_or(seen + o, 1u);
}

/* ---- distance-aware lookups (distance impostors, Szirmay-Kalos et al. 2005) ----
 * Nearest cube mapping treats the environment as infinitely far: it reads the texel in the
 * reflected direction r whatever the mirror point h. The stored distance says where the surface
 * of each direction is, so the lookup can instead find where the ray h + t r meets that surface.
 * Seen from the cube's center c, the ray's points sweep the great-circle arc from u0 = (h - c)/|h - c|
 * (t = 0) to r (t -> infinity): the point at angle phi from u0 along it has direction
 * u0 sin(alpha - phi) + r sin(phi) (alpha = the angle between u0 and r) and, by the sine rule,
 * 1/|point - c| = sin(alpha - phi) / (|h - c| sin(alpha)). The ray is in front of the stored surface
 * while g(phi) = 1/stored(phi) - 1/|point - c| < 0 (an empty texel: 1/stored = 0) and behind it once
 * g >= 0 (always at phi = alpha, the plain lookup's direction). The search takes `steps` equal steps
 * in phi, then refines the first bracket by regula falsi; every texel it reads lies on the arc,
 * which mark_arcs marks for the read mask. Holes (an empty texel found) and degenerate arcs fall
 * back to the plain lookup. */
#define ARC_REFINE 3 /* regula falsi steps after the bracket is found */

/* The mirror ray of pixel (x, y) on triangle tri (as cube_lookups makes it): the hit point h
 * relative to the eye, and the reflected direction (returned). */
EPR_INLINE float3 mirror_ray(const composite_params *p, int x, int y, global const float4 *pos,
                             global const float4 *nrm, uint4 tri, float3 *h)
{
    float3 b;
    float3 d = pixel_hit(p, x, y, pos, tri, &b);
    float3 n = b.x * nrm[tri.x].xyz + b.y * nrm[tri.y].xyz + b.z * nrm[tri.z].xyz;
    float nl = len3(n);
    n = nl > 0.0f ? n / nl : -d;
    if (dot3(n, d) > 0.0f)
        n = -n;
    *h = b.x * pos[tri.x].xyz + b.y * pos[tri.y].xyz + b.z * pos[tri.z].xyz;
    return d - 2.0f * dot3(d, n) * n;
}

/* The arc of a mirror ray about cube center c: u0, unit r, alpha, 1/(|h - c| sin alpha); 0 when it
 * is degenerate (the ray runs radially, or through the center). */
EPR_INLINE int mirror_arc(float3 h, float3 r, float3 c, float3 *u0, float3 *ru, float *alpha, float *k)
{
    float3 q = h - c;
    float rho = len3(q), rl = len3(r);
    if (!(rho > 0.0f) || !(rl > 0.0f))
        return 0;
    *u0 = q / rho;
    *ru = r / rl;
    float ca = clampf(dot3(*u0, *ru), -1.0f, 1.0f);
    *alpha = acos(ca);
    float sa = sin(*alpha);
    if (!(*alpha > 1e-4f) || !(sa > 1e-4f))
        return 0;
    *k = 1.0f / (rho * sa);
    return 1;
}

EPR_INLINE float3 arc_dir(float3 u0, float3 r, float alpha, float phi)
{
    return u0 * sin(alpha - phi) + r * sin(phi);
}

/* g(phi) and the texel it read. */
EPR_INLINE float arc_g(global const ulong *atlas, uint2 m, float3 u0, float3 r, float alpha, float k, float phi,
                       uint *texel)
{
    *texel = cube_texel(m.x, m.y, arc_dir(u0, r, alpha, phi));
    ulong w = atlas[*texel];
    float inv = w == EPR_EMPTY_WORD ? 0.0f : 1.0f / as_float((uint)(w >> 32));
    return inv - sin(alpha - phi) * k;
}

/* The reflected ray's arc for this work item's mirror pixel, as both kernels below take it: its
 * pixel index, cube map (atlas offset, res) and arc (mirror_arc's u0, r, alpha, k); 0 for a pixel
 * without a lookup or without an arc. */
EPR_INLINE int pixel_arc(const composite_params *p, global const ulong *eye, global const float4 *pos,
                         global const float4 *nrm, global const uint4 *tris, global const int *object_reflector,
                         global const uint2 *cube, global const float4 *center, global const uint *lookup,
                         uint *pix, uint2 *m, float3 *u0, float3 *r, float *alpha, float *k)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= p->width || y >= p->height)
        return 0;
    *pix = (uint)y * (uint)p->width + (uint)x;
    if (lookup[*pix] == NO_LOOKUP)
        return 0;
    uint4 tri = tris[(uint)(eye[*pix] & 0xffffffffUL)];
    int slot = object_reflector[tri.w];
    *m = cube[slot];
    float3 h;
    float3 rr = mirror_ray(p, x, y, pos, nrm, tri, &h);
    return mirror_arc(h, rr, center[slot].xyz, u0, r, alpha, k);
}

/* After the cube maps are drawn: each mirror pixel's texel from the distance search (lookup[pix]
 * keeps cube_lookups' plain texel where the search finds nothing or a hole). */
kernel EPR_SCALAR_ITEMS void distance_lookups(composite_params p,
                             global const ulong *eye,            /* W*H words: depth | triangle id */
                             global const float4 *pos,           /* per vertex, relative to the eye */
                             global const float4 *nrm,           /* per vertex unit normal */
                             global const uint4 *tris,           /* vertex indices, object id */
                             global const int *object_reflector, /* reflector slot per object, -1 if none */
                             global const uint2 *cube,           /* per reflector slot: atlas offset, res */
                             global const float4 *center,        /* per reflector slot: cube center, relative to the eye */
                             global const ulong *atlas,          /* every cube map's texels */
                             global uint *lookup,                /* W*H: plain texel in, searched texel out */
                             global float4 *lookup_dir,          /* W*H: with bilinear, plain direction in, searched out */
                             uint steps,                         /* equal steps in phi before refining */
                             uint bilinear)
{
    uint pix;
    uint2 m;
    float3 u0, r;
    float alpha, k;
    if (!pixel_arc(&p, eye, pos, nrm, tris, object_reflector, cube, center, lookup, &pix, &m, &u0, &r, &alpha, &k))
        return;
    uint ta, tb;
    float a = 0.0f, ga = arc_g(atlas, m, u0, r, alpha, k, 0.0f, &ta);
    if (!(ga < 0.0f)) /* the mirror point is already behind the stored surface: no bracket */
        return;
    float b = alpha, gb = 0.0f;
    int found = 0;
    for (uint i = 1; i <= steps; ++i) {
        b = i == steps ? alpha : alpha * (float)i / (float)steps;
        gb = arc_g(atlas, m, u0, r, alpha, k, b, &tb);
        if (gb >= 0.0f) {
            found = 1;
            break;
        }
        a = b;
        ga = gb;
    }
    if (!found)
        return;
    for (int j = 0; j < ARC_REFINE; ++j) {
        float c = a + (b - a) * (ga / (ga - gb));
        uint tc;
        float gc = arc_g(atlas, m, u0, r, alpha, k, c, &tc);
        if (gc >= 0.0f) { b = c; gb = gc; } else { a = c; ga = gc; }
    }
    float3 dir = arc_dir(u0, r, alpha, a + (b - a) * (ga / (ga - gb)));
    uint t = cube_texel(m.x, m.y, dir);
    if (atlas[t] != EPR_EMPTY_WORD) { /* a hole: keep the plain lookup */
        lookup[pix] = t;
        if (bilinear)
            lookup_dir[pix] = (float4)(dir, 0.0f);
    }
}

/* The read mask of the distance search: every texel within one of the arc of each mirror pixel
 * (cube_lookups has marked the plain texel). The march takes angle steps of at most 0.9 texel on
 * the face (the gnomonic projection stretches an angle by at most 1 + a^2 + b^2 at face
 * coordinates (a, b), evaluated a texel's margin beyond the current point, 3 near an edge) and
 * marks the 3x3 texels about each point on its face, so every point of the arc between two
 * marches (and a read a rounding error off it) lies in a marked texel. With `bilinear` it marks
 * 5x5 (seamless across the face's edges), which hold the footprint of every such point. */
kernel EPR_SCALAR_ITEMS void mark_arcs(composite_params p, global const ulong *eye, global const float4 *pos,
                      global const float4 *nrm, global const uint4 *tris, global const int *object_reflector,
                      global const uint2 *cube, global const float4 *center, global const uint *lookup,
                      global uint *read, uint bilinear)
{
    uint pix;
    uint2 m;
    float3 u0, r;
    float alpha, k;
    if (!pixel_arc(&p, eye, pos, nrm, tris, object_reflector, cube, center, lookup, &pix, &m, &u0, &r, &alpha, &k))
        return;
    int res = (int)m.y;
    float texel = 2.0f / (float)res, margin = 2.0f * texel;
    for (float phi = 0.0f;;) {
        float sc, tc, ma;
        int f = cube_face(arc_dir(u0, r, alpha, phi), &sc, &tc, &ma);
        float fa = sc / ma, fb = tc / ma;
        int col = clamp_i((int)epr_floor(0.5f * (fa + 1.0f) * (float)res), 0, res - 1);
        int row = clamp_i((int)epr_floor(0.5f * (fb + 1.0f) * (float)res), 0, res - 1);
        if (bilinear) { /* the footprints of points within a texel of this one: 5x5 texels, across edges */
            for (int yy = row - 2; yy <= row + 2; ++yy)
                for (int xx = col - 2; xx <= col + 2; ++xx) {
                    uint t = seamless_texel(m.x, res, f, xx, yy);
                    if (t != NO_TEXEL)
                        read[t] = 1u;
                }
        } else {
            global uint *face = read + m.x + (uint)f * (uint)res * (uint)res;
            for (int yy = row > 0 ? row - 1 : 0; yy <= min_i(row + 1, res - 1); ++yy)
                for (int xx = col > 0 ? col - 1 : 0; xx <= min_i(col + 1, res - 1); ++xx)
                    face[yy * res + xx] = 1u;
        }
        if (phi >= alpha)
            break;
        float ea = epr_fabs(fa) + margin, eb = epr_fabs(fb) + margin;
        float stretch = (ea >= 1.0f || eb >= 1.0f) ? 3.0f : epr_fmin(3.0f, 1.0f + ea * ea + eb * eb);
        phi = epr_fmin(alpha, phi + 0.9f * texel / stretch);
    }
}
