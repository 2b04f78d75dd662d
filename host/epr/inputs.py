"""Per-frame input from the caller: the camera, every object's pose, deformed vertices.

A program that drives epr as its backend hands each frame a `Camera` (an eye, a target and an
up vector, or a 4x4 view matrix; a field of view; an image size) and a `Poses` (one 4x4 world
matrix per object: rigid, mirrored or scaled), and for deforming objects new vertex positions
with the same topology. The scene's own animation (the eye's orbit, the reflectors' spin) is one
producer of the same objects: `Scene.frame_input(t)` returns them, and `Renderer.render(t)`
renders exactly what `render(camera=..., poses=...)` renders with them, through one path.

Every input is checked here, at the boundary, and a bad one raises `InputError` naming the
argument and the shape or range it expected (`poses[2]: expected a (4, 4) matrix, got shape
(3, 3)`), before anything reaches the device.

Frames of reference. A pose maps an object's *mesh frame* (the coordinates its vertices were
given in: the mesh file, or the arrays a program built the scene from) to the world, as an
engine's world matrix does. epr keeps each mesh centered on its bounding box (its local origin,
`Mesh.center_offset` away, is the center of a reflector's cube map); `Poses(..., origin="center")`
takes matrices of that centered frame instead, which is what `Scene.model_matrices` returns and
what the scene's own animation hands over (so its frames are the same bits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import InputError
from .views import camera_basis

MAX_RESOLUTION = 16384        # as a scene file's camera.resolution
MIN_SCALE, MAX_SCALE = 1e-6, 1e6   # singular values of a pose's linear part (a scene file's scale bounds)
MAX_COORD = 1e12              # as a scene file's translate
AFFINE_TOL = 1e-9             # a pose's or view's last row must be (0, 0, 0, 1) to this
ORTHO_TOL = 1e-5              # a view matrix's rotation: |R R^T - I| and |det R - 1| at most this
PARALLEL_DOT = 0.999          # an up vector this close to the view direction cannot orient it (views.py)
ORIGINS = ("mesh", "center")


def _array(value, name, shape, what="finite numbers"):
    """`value` as a float64 array of exactly `shape` (None: any length there), finite."""
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(name, f"expected {what} of shape {_shape_text(shape)}, got {type(value).__name__}") from None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        raise InputError(name, f"expected shape {_shape_text(shape)}, got shape {tuple(a.shape)}")
    if not np.isfinite(a).all():
        raise InputError(name, "has NaN or infinite values")
    return a


def _shape_text(shape) -> str:
    parts = ["N" if s is None else str(s) for s in shape]
    return "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")"


def _size(value, name):
    if value is None:
        return None
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2 or not all(
            isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in value):
        raise InputError(name, f"expected (width, height) positive integers, got {value!r}")
    w, h = int(value[0]), int(value[1])
    if not (1 <= w <= MAX_RESOLUTION and 1 <= h <= MAX_RESOLUTION):
        raise InputError(name, f"expected (width, height) in [1, {MAX_RESOLUTION}], got {value!r}")
    return (w, h)


def _fov(value, name):
    if value is None:
        return None
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool):
        raise InputError(name, f"expected a vertical field of view in degrees, got {value!r}")
    v = float(value)
    if not (0.0 < v < 180.0):
        raise InputError(name, f"expected degrees in (0, 180), got {value!r}")
    return v


class Camera:
    """The eye of one frame: where it is, where it looks, how wide, how many pixels.

    Give `eye` and `target` (and optionally `up`, default +Y), or `view`, a 4x4 world-to-camera
    matrix in the OpenGL convention (the camera looks down its -Z axis, +Y up, +X right; its
    rotation must be orthonormal: no scale, no mirror). `fov`: vertical field of view in
    degrees; `size`: (width, height) pixels. Either left None takes the renderer's (the scene
    camera's fov; the size the renderer was made with). A size other than the renderer's makes
    (once, then reused) an eye buffer of that size.
    """

    __slots__ = ("eye", "target", "up", "view", "fov", "size", "_basis")

    def __init__(self, eye=None, target=None, up=None, *, view=None, fov=None, size=None):
        if view is not None:
            if eye is not None or target is not None or up is not None:
                raise InputError("camera", "give either view= or eye/target/up, not both")
            v = _array(view, "camera.view", (4, 4))
            if np.abs(v[3] - (0.0, 0.0, 0.0, 1.0)).max() > AFFINE_TOL:
                raise InputError("camera.view", f"expected an affine view matrix (last row 0, 0, 0, 1), got {v[3].tolist()}")
            r = v[:3, :3]
            if np.abs(r @ r.T - np.eye(3)).max() > ORTHO_TOL or abs(np.linalg.det(r) - 1.0) > ORTHO_TOL:
                raise InputError("camera.view", "expected a rigid view matrix (orthonormal rotation, no scale or "
                                                "mirror, to 1e-5)")
            self.view = v
            self.eye = -r.T @ v[:3, 3]
            self.target = None
            self.up = None
            self._basis = (r[0].copy(), r[1].copy(), -r[2])
        else:
            if eye is None or target is None:
                raise InputError("camera", "expected eye= and target= (3 numbers each), or view= (a 4x4 matrix)")
            self.view = None
            self.eye = _array(eye, "camera.eye", (3,))
            self.target = _array(target, "camera.target", (3,))
            d = self.target - self.eye
            if not np.any(d):
                raise InputError("camera.target", "must differ from camera.eye")
            if up is None:
                self.up = None
                self._basis = camera_basis(self.eye, self.target)  # +Y, or another where the view is vertical
            else:
                self.up = _array(up, "camera.up", (3,))
                n = np.linalg.norm(self.up)
                if n == 0 or abs(np.dot(d / np.linalg.norm(d), self.up / n)) > PARALLEL_DOT:
                    raise InputError("camera.up", "must be nonzero and not parallel to the view direction")
                self._basis = camera_basis(self.eye, self.target, self.up / n)
        self.fov = _fov(fov, "camera.fov")
        self.size = _size(size, "camera.size")

    def basis(self):
        """(right, up, forward) unit vectors, float64."""
        return self._basis

    def view_matrix(self) -> np.ndarray:
        """The 4x4 world-to-camera matrix (OpenGL convention) of this camera."""
        right, up, forward = self._basis
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = right, up, -forward
        m[:3, 3] = -(m[:3, :3] @ self.eye)
        return m

    def __repr__(self):
        where = f"view=..., eye={self.eye.tolist()}" if self.view is not None else \
            f"eye={self.eye.tolist()}, target={self.target.tolist()}"
        return f"Camera({where}, fov={self.fov}, size={self.size})"


class Poses:
    """One 4x4 world matrix per object of a scene, in scene order.

    `matrices`: (N, 4, 4); each affine (last row 0, 0, 0, 1), its linear part invertible with
    singular values in [1e-6, 1e6] (rigid, mirrored, scaled or sheared), its translation within
    1e12. `origin="mesh"` (default): each matrix maps the object's vertices as they were given
    (mesh file, arrays) to the world; `"center"`: it maps epr's centered local frame (see the
    module notes). The count is checked against the scene when a renderer takes it.
    """

    __slots__ = ("matrices", "origin")

    def __init__(self, matrices, origin: str = "mesh"):
        if origin not in ORIGINS:
            raise InputError("poses.origin", f"expected one of {', '.join(ORIGINS)}, got {origin!r}")
        m = _array(matrices, "poses", (None, 4, 4))
        check_poses(m, "poses")
        self.matrices = m
        self.origin = origin

    def __len__(self):
        return len(self.matrices)

    def __repr__(self):
        return f"Poses({len(self.matrices)} objects, origin={self.origin!r})"


def check_poses(m, name) -> None:
    """Every matrix of (N, 4, 4) `m` a valid pose (all at once: one batched SVD); the first bad
    one raises InputError naming `name[i]`."""
    if not len(m):
        return
    bad_row = np.abs(m[:, 3] - (0.0, 0.0, 0.0, 1.0)).max(axis=1) > AFFINE_TOL
    sv = np.linalg.svd(m[:, :3, :3], compute_uv=False)
    bad_sv = (sv.min(axis=1) < MIN_SCALE) | (sv.max(axis=1) > MAX_SCALE)
    bad_t = np.abs(m[:, :3, 3]).max(axis=1) > MAX_COORD
    bad = np.nonzero(bad_row | bad_sv | bad_t)[0]
    if not len(bad):
        return
    i = int(bad[0])
    where = f"{name}[{i}]"
    if bad_row[i]:
        raise InputError(where, f"expected an affine matrix (last row 0, 0, 0, 1), got {m[i, 3].tolist()}")
    if bad_sv[i]:
        raise InputError(where, f"expected a linear part with singular values in [{MIN_SCALE:g}, {MAX_SCALE:g}] "
                                f"(an invertible rotation/scale), got {sv[i].min():.3g} .. {sv[i].max():.3g}")
    raise InputError(where, f"expected a translation within {MAX_COORD:g}, got {m[i, :3, 3].tolist()}")


def check_pose(m, name) -> None:
    """One 4x4 pose (see check_poses); InputError naming `name`."""
    try:
        check_poses(np.asarray(m)[None], "_")
    except InputError as e:
        raise InputError(name, e.problem) from None


class FrameInput(NamedTuple):
    """What one frame needs from its producer (the scene's animation, or the caller)."""

    camera: Camera
    poses: Poses


def animation_input(scene, frame) -> FrameInput:
    """The scene's own animation at `frame` as a camera and poses (the eye orbits, reflectors spin)."""
    eye, target = scene.eye(frame)
    cam = Camera(eye, target, fov=scene.camera.fov)
    return FrameInput(cam, Poses._trusted(np.array(scene.model_matrices(frame), np.float64), "center"))


def _trusted(cls, matrices, origin):
    """A Poses from matrices epr made itself (already valid): no re-check per frame."""
    p = cls.__new__(cls)
    p.matrices, p.origin = matrices, origin
    return p


Poses._trusted = classmethod(_trusted)


# --------------------------------------------------------------------------------------------
# Resolving one frame's input against a scene
# --------------------------------------------------------------------------------------------

@dataclass
class ResolvedInput:
    """A frame's input in the renderer's terms (float64): the camera and fov and size in effect,
    every object's model matrix of its centered local frame, and the deformed objects' centered
    local vertices."""

    camera: Camera
    fov: float
    size: tuple
    models: np.ndarray           # (N, 4, 4)
    vertices: dict               # object index -> (V, 3) centered local positions


def object_index(scene, key, name) -> int:
    """An object of `scene` by index or by name."""
    n = len(scene.objects)
    if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
        if not 0 <= int(key) < n:
            raise InputError(name, f"object index {int(key)} out of range (the scene has {n} objects)")
        return int(key)
    if isinstance(key, str):
        for i, o in enumerate(scene.objects):
            if o.name == key:
                return i
        names = ", ".join(o.name for o in scene.objects[:8]) + (", ..." if n > 8 else "")
        raise InputError(name, f"no object named {key!r} (objects: {names})")
    raise InputError(name, f"expected an object index or name, got {key!r}")


def _to_center(matrices, scene, indices):
    """Model matrices of the centered local frame from matrices of the mesh frame: M . T(offset)."""
    out = np.array(matrices, np.float64)
    for j, i in enumerate(indices):
        off = scene.objects[i].mesh.center_offset
        out[j, :3, 3] = out[j, :3, 3] + out[j, :3, :3] @ off
    return out


def resolve(scene, base: FrameInput, camera, poses, vertices, default_fov, default_size) -> ResolvedInput:
    """This frame's input: `camera`/`poses` where given, else `base` (the scene's animation; may be
    None when the call gives a camera and every pose).

    camera: a Camera, or None. poses: a Poses or an (N, 4, 4) array (every object, mesh frame),
    or a mapping {object index or name: 4x4 matrix (mesh frame)} overriding some objects of
    `base`, or None. vertices: None or a mapping {object index or name: (V, 3) positions in the
    frame its pose maps (mesh frame unless poses has origin "center")}, V and the order those of
    the object's mesh (`scene.objects[i].mesh.vertices`: a faceted mesh has three a face).
    """
    n = len(scene.objects)
    if camera is None:
        camera = base.camera
    elif not isinstance(camera, Camera):
        raise InputError("camera", f"expected an epr.Camera, got {type(camera).__name__}")
    origin = "mesh"  # the frame deformed vertices are in: the mesh frame unless poses say "center"
    if poses is None:
        models = base.poses.matrices
        if base.poses.origin == "mesh":
            models = _to_center(models, scene, range(n))
    elif isinstance(poses, dict):
        models = np.array(base.poses.matrices, np.float64)
        if base.poses.origin == "mesh":
            models = _to_center(models, scene, range(n))
        for key, m in poses.items():
            i = object_index(scene, key, "poses")
            a = _array(m, f"poses[{key!r}]", (4, 4))
            check_pose(a, f"poses[{key!r}]")
            models[i] = _to_center(a[None], scene, [i])[0]
    else:
        if not isinstance(poses, Poses):
            poses = Poses(poses)
        if len(poses) != n:
            raise InputError("poses", f"expected shape ({n}, 4, 4) for the scene's {n} objects, "
                                      f"got shape {tuple(poses.matrices.shape)}")
        origin = poses.origin
        models = poses.matrices if origin == "center" else _to_center(poses.matrices, scene, range(n))
    deformed = {}
    if vertices is not None:
        if not isinstance(vertices, dict):
            raise InputError("vertices", "expected a mapping {object index or name: (V, 3) vertex positions}, "
                                         f"got {type(vertices).__name__}")
        for key, v in vertices.items():
            i = object_index(scene, key, "vertices")
            mesh = scene.objects[i].mesh
            shown = f"vertices[{key!r}]"
            a = _array(v, shown, (len(mesh.vertices), 3))
            if np.abs(a).max(initial=0.0) > MAX_COORD:
                raise InputError(shown, f"expected coordinates within {MAX_COORD:g}")
            deformed[i] = a - mesh.center_offset if origin == "mesh" else a
    fov = camera.fov if camera.fov is not None else default_fov
    size = camera.size if camera.size is not None else default_size
    return ResolvedInput(camera, fov, size, models, deformed)


def eye_angles(fov: float, width: int, height: int) -> tuple[float, float]:
    """(smallest angle one pixel subtends, radians; focal length in pixels) of a view."""
    tan_y = np.tan(np.radians(fov) / 2.0)
    tan_x = tan_y * width / height
    # the smallest angle a pixel subtends is at the image corners
    corner = np.sqrt(1.0 + tan_x ** 2 + tan_y ** 2)
    return (2.0 * tan_y / height) / corner ** 2, (height / 2.0) / tan_y


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """A 4x4 world-to-camera matrix (OpenGL convention), for callers that keep view matrices."""
    return Camera(eye, target, up).view_matrix()

