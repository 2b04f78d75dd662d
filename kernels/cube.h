/* cube.h -- the cube-map face convention, the one place it is written: which face a direction
 * falls on, a direction's coordinates in a face's frame and the direction through a face's
 * coordinates, in the forms the kernels need side by side (scalar for any face, scalar for a face
 * whose axis is a compile-time constant, eight lanes). The forms are the same signed selections
 * of the same components, exact in float32, so each gives the others' bits. Included by epr.h. */
#ifndef EPR_CUBE_H
#define EPR_CUBE_H

/* Cube faces in the OpenGL order +X, -X, +Y, -Y, +Z, -Z. For a direction d, the face is the
 * major axis (ties: x before y before z), and (sc, tc, ma) follow the GL spec's cube-map table;
 * s = (sc/|ma| + 1)/2 runs along a row, t = (tc/|ma| + 1)/2 picks the row. */
EPR_INLINE int cube_face(float3 d, float *sc, float *tc, float *ma)
{
    float ax = epr_fabs(d.x), ay = epr_fabs(d.y), az = epr_fabs(d.z);
    if (ax >= ay && ax >= az) {
        if (d.x >= 0.0f) { *sc = -d.z; *tc = -d.y; *ma = ax; return 0; }
        *sc = d.z; *tc = -d.y; *ma = ax; return 1;
    }
    if (ay >= az) {
        if (d.y >= 0.0f) { *sc = d.x; *tc = d.z; *ma = ay; return 2; }
        *sc = d.x; *tc = -d.z; *ma = ay; return 3;
    }
    if (d.z >= 0.0f) { *sc = d.x; *tc = -d.y; *ma = az; return 4; }
    *sc = -d.x; *tc = -d.y; *ma = az; return 5;
}

/* (sc, tc, ma) of `d` in face f's own frame, whether or not f is d's major face. */
EPR_INLINE float3 face_coords(int f, float3 d)
{
    switch (f) {
    case 0: return (float3)(-d.z, -d.y, d.x);
    case 1: return (float3)(d.z, -d.y, -d.x);
    case 2: return (float3)(d.x, d.z, d.y);
    case 3: return (float3)(d.x, -d.z, -d.y);
    case 4: return (float3)(d.x, -d.y, d.z);
    default: return (float3)(-d.x, -d.y, -d.z);
    }
}

/* Direction through face coordinates (sc, tc) in [-1, 1] of face f (inverse of face_coords). */
EPR_INLINE float3 face_direction(int f, float sc, float tc)
{
    switch (f) {
    case 0: return (float3)(1.0f, -tc, -sc);
    case 1: return (float3)(-1.0f, -tc, sc);
    case 2: return (float3)(sc, 1.0f, tc);
    case 3: return (float3)(sc, -1.0f, -tc);
    case 4: return (float3)(sc, -tc, 1.0f);
    default: return (float3)(-sc, -tc, -1.0f);
    }
}

/* face_coords / face_direction of face 2 axis + neg, written per axis (the same expressions, so
 * the same bits) for callers where the axis is a constant. */
EPR_INLINE float3 axis_face_coords(int axis, int neg, float3 d)
{
    if (axis == 0) return neg ? (float3)(d.z, -d.y, -d.x) : (float3)(-d.z, -d.y, d.x);
    if (axis == 1) return neg ? (float3)(d.x, -d.z, -d.y) : (float3)(d.x, d.z, d.y);
    return neg ? (float3)(-d.x, -d.y, -d.z) : (float3)(d.x, -d.y, d.z);
}

EPR_INLINE float3 axis_face_direction(int axis, int neg, float sc, float tc)
{
    if (axis == 0) return neg ? (float3)(-1.0f, -tc, sc) : (float3)(1.0f, -tc, -sc);
    if (axis == 1) return neg ? (float3)(sc, -1.0f, -tc) : (float3)(sc, 1.0f, tc);
    return neg ? (float3)(-sc, -tc, -1.0f) : (float3)(sc, -tc, 1.0f);
}

#if EPR_VECTOR_EXACT
/* axis_face_coords in lanes: the axis as two masks (axis 0, axis 1; else 2), neg a mask */
EPR_INLINE void face_coords8(int8 is0, int8 is1, int8 neg, float8 x, float8 y, float8 z, float8 *fs, float8 *ft,
                             float8 *fm)
{
    *fs = is0 ? (neg ? z : -z) : (is1 ? x : (neg ? -x : x));
    *ft = is1 ? (neg ? -z : z) : -y;
    float8 m = is0 ? x : (is1 ? y : z);
    *fm = neg ? -m : m;
}

/* cube_face for eight directions (x, y, z) lane by lane: the face index per lane, its (sc, tc, ma) */
EPR_INLINE int8 cube_face8(float8 x, float8 y, float8 z, float8 *sc, float8 *tc, float8 *ma)
{
    float8 ax = fabs8(x), ay = fabs8(y), az = fabs8(z);
    int8 onx = (ax >= ay) & (ax >= az), ony = ~onx & (ay >= az);
    int8 posx = x >= 0.0f, posy = y >= 0.0f, posz = z >= 0.0f;
    *sc = onx ? (posx ? -z : z) : (ony ? x : (posz ? x : -x));
    *tc = onx ? -y : (ony ? (posy ? z : -z) : -y);
    *ma = onx ? ax : (ony ? ay : az);
    return onx ? (posx ? (int8)(0) : (int8)(1))
               : (ony ? (posy ? (int8)(2) : (int8)(3)) : (posz ? (int8)(4) : (int8)(5)));
}

/* face_direction(f, sc, tc) for eight (sc, tc) of one face f */
EPR_INLINE void face_direction8(int f, float8 sc, float8 tc, float8 *dx, float8 *dy, float8 *dz)
{
    switch (f) {
    case 0: *dx = (float8)(1.0f); *dy = -tc; *dz = -sc; break;
    case 1: *dx = (float8)(-1.0f); *dy = -tc; *dz = sc; break;
    case 2: *dx = sc; *dy = (float8)(1.0f); *dz = tc; break;
    case 3: *dx = sc; *dy = (float8)(-1.0f); *dz = -tc; break;
    case 4: *dx = sc; *dy = -tc; *dz = (float8)(1.0f); break;
    default: *dx = -sc; *dy = -tc; *dz = (float8)(-1.0f); break;
    }
}

/* face_direction(f, sc, tc) lane by lane, each lane its own face f */
EPR_INLINE void face_direction8_lanes(int8 f, float8 sc, float8 tc, float8 *dx, float8 *dy, float8 *dz)
{
    *dx = f == 0 ? (float8)(1.0f) : (f == 1 ? (float8)(-1.0f) : (f == 5 ? -sc : sc));
    *dy = f == 2 ? (float8)(1.0f) : (f == 3 ? (float8)(-1.0f) : -tc);
    *dz = f == 0 ? -sc : (f == 1 ? sc : (f == 2 ? tc : (f == 3 ? -tc : (f == 4 ? (float8)(1.0f) : (float8)(-1.0f)))));
}
#endif

#endif
