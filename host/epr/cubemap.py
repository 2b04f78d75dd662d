"""Cube maps on the host: the packed texel word, the OpenGL face convention, image layouts.

Faces are in GL order +X, -X, +Y, -Y, +Z, -Z; a face array is indexed [row t][column s] with
s = (sc/|ma| + 1)/2 and t = (tc/|ma| + 1)/2 as in the GL spec's cube-map table, so a (6, res,
res) buffer uploads to GL_TEXTURE_CUBE_MAP face by face unchanged.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError

EMPTY = np.uint64(0xFFFFFFFFFFFFFFFF)
FACE_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")

# Per face, the rows (sc, tc, ma) such that (sc, tc, ma) = AXES[f] @ d (GL cube-map table).
FACE_AXES = np.array([
    [[0, 0, -1], [0, -1, 0], [1, 0, 0]],    # +X: sc=-z tc=-y ma=+x
    [[0, 0, 1], [0, -1, 0], [-1, 0, 0]],    # -X: sc=+z tc=-y ma=-x
    [[1, 0, 0], [0, 0, 1], [0, 1, 0]],      # +Y: sc=+x tc=+z ma=+y
    [[1, 0, 0], [0, 0, -1], [0, -1, 0]],    # -Y: sc=+x tc=-z ma=-y
    [[1, 0, 0], [0, -1, 0], [0, 0, 1]],     # +Z: sc=+x tc=-y ma=+z
    [[-1, 0, 0], [0, -1, 0], [0, 0, -1]],   # -Z: sc=-x tc=-y ma=-z
], dtype=np.float64)


def encode(distance, rgba) -> np.ndarray:
    """Pack distances (float32, >= 0 or inf) and RGBA8 words (uint32, or (..., 4) uint8)."""
    d = np.asarray(distance, np.float32)
    if np.any(~(d >= 0)):
        raise InputError("distance", "distances must be non-negative (no NaN)")
    d = d + np.float32(0.0)  # -0.0 + 0.0 is +0.0: its sign bit would sort it after inf
    c = np.asarray(rgba)
    if c.dtype == np.uint8 and c.shape[-1:] == (4,):
        c = c.astype(np.uint32)
        c = c[..., 0] | (c[..., 1] << 8) | (c[..., 2] << 16) | (c[..., 3] << 24)
    elif not np.issubdtype(c.dtype, np.integer) or (c.size and (c.min() < 0 or c.max() > 0xFFFFFFFF)):
        raise InputError("rgba", "expected uint32 RGBA8 words (integers in [0, 2^32)) or a (..., 4) uint8 "
                                 f"array, got dtype {c.dtype}")
    try:
        np.broadcast_shapes(d.shape, c.shape)
    except ValueError:
        raise InputError("rgba", f"shape {c.shape} does not broadcast with the distances' shape {d.shape}") from None
    c = c.astype(np.uint64)
    return (d.view(np.uint32).astype(np.uint64) << np.uint64(32)) | c


def decode(cubemap) -> tuple[np.ndarray, np.ndarray]:
    """(distance float32 with inf where empty, rgba uint8 (..., 4)) of packed words."""
    w = np.asarray(cubemap)
    if w.dtype != np.uint64:
        raise InputError("cubemap", f"expected a uint64 array of packed texels, got dtype {w.dtype}")
    empty = w == EMPTY
    dist = (w >> np.uint64(32)).astype(np.uint32).view(np.float32).copy()
    dist[empty] = np.inf
    low = (w & np.uint64(0xFFFFFFFF)).astype(np.uint32)
    rgba = np.stack([(low >> np.uint32(8 * i)) & np.uint32(255) for i in range(4)], axis=-1).astype(np.uint8)
    rgba[empty] = 0
    return dist, rgba


def cubemap_directions(res: int) -> np.ndarray:
    """(6, res, res, 3) float64 unit directions through the texel centers."""
    if not isinstance(res, (int, np.integer)) or isinstance(res, bool) or res < 1:
        raise InputError("res", f"expected a positive integer resolution, got {res!r}")
    c = (np.arange(res) + 0.5) / res * 2.0 - 1.0
    tc, sc = np.meshgrid(c, c, indexing="ij")
    one = np.ones_like(sc)
    out = np.empty((6, res, res, 3))
    for f in range(6):
        # d = AXES^T (sc, tc, 1): the axes are orthonormal, so the transpose inverts them
        local = np.stack([sc, tc, one], axis=-1)
        out[f] = local @ FACE_AXES[f]
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def face_select(d) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """numpy port of epr.h's cube_face: (face, s, t) for directions (..., 3)."""
    d = np.asarray(d, np.float64)
    a = np.abs(d)
    face = np.where((a[..., 0] >= a[..., 1]) & (a[..., 0] >= a[..., 2]),
                    np.where(d[..., 0] >= 0, 0, 1),
                    np.where(a[..., 1] >= a[..., 2], np.where(d[..., 1] >= 0, 2, 3),
                             np.where(d[..., 2] >= 0, 4, 5)))
    stm = np.einsum("...ij,...j->...i", FACE_AXES[face], d)
    s = 0.5 * (stm[..., 0] / stm[..., 2] + 1.0)
    t = 0.5 * (stm[..., 1] / stm[..., 2] + 1.0)
    return face, s, t


def lookup(cubemap, d) -> np.ndarray:
    """Nearest-texel words of directions d (..., 3) in a (6, res, res) cube map."""
    res = cubemap.shape[-1]
    face, s, t = face_select(d)
    col = np.clip(np.floor(s * res).astype(np.int64), 0, res - 1)
    row = np.clip(np.floor(t * res).astype(np.int64), 0, res - 1)
    return cubemap[face, row, col]


# Horizontal cross: row 0 holds +Y, row 1 holds -X +Z +X -Z, row 2 holds -Y (a common layout
# for viewing; faces are pasted as stored, rows top to bottom).
_CROSS = {1: (1, 0), 4: (1, 1), 0: (1, 2), 5: (1, 3), 2: (0, 1), 3: (2, 1)}


def cross_layout(faces: np.ndarray, fill=0) -> np.ndarray:
    """(3 res, 4 res, ...) image of a (6, res, res, ...) per-texel array in a horizontal cross."""
    res = faces.shape[1]
    out = np.full((3 * res, 4 * res) + faces.shape[3:], fill, dtype=faces.dtype)
    for f, (r, c) in _CROSS.items():
        out[r * res:(r + 1) * res, c * res:(c + 1) * res] = faces[f]
    return out
