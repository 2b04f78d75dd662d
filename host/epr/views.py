"""Perspective views as the rasterizer sees them: cube faces and the eye's camera.

A view maps q = p - origin to homogeneous pixels X = row_x.q, Y = row_y.q, W = row_w.q; the
pixel is (X/W, Y/W) with row 0 at the top. Built in float64, uploaded as float32.
"""

from __future__ import annotations

import numpy as np

from .cubemap import FACE_AXES


def cube_face_rows(face: int, res: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows mapping a direction to texel coordinates of face `face` (x = s*res, y = t*res)."""
    sc, tc, ma = FACE_AXES[face]
    h = res / 2.0
    return h * (sc + ma), h * (tc + ma), ma.copy()


def camera_basis(eye, target, up=(0.0, 1.0, 0.0)):
    """(right, up, forward) unit vectors; a view straight up or down picks another up."""
    f = np.asarray(target, np.float64) - np.asarray(eye, np.float64)
    n = np.linalg.norm(f)
    f = f / n if n > 0 else np.array([0.0, 0.0, -1.0])
    u = np.asarray(up, np.float64)
    if abs(np.dot(f, u)) > 0.999:
        u = np.array([0.0, 0.0, -1.0]) if f[1] > 0 else np.array([0.0, 0.0, 1.0])
    r = np.cross(f, u)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    return r, u, f


def eye_rows(right, up, forward, fov_deg: float, width: int, height: int):
    """Rows of the eye's view; also (tan_x, tan_y), the half-extents of the image plane at depth 1."""
    tan_y = np.tan(np.radians(fov_deg) / 2.0)
    tan_x = tan_y * width / height
    row_x = (width / 2.0) * (right / tan_x + forward)
    row_y = (height / 2.0) * (-up / tan_y + forward)
    return row_x, row_y, forward.copy(), (tan_x, tan_y)
