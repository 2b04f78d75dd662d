"""Scenes built in code: `epr.SceneBuilder` makes the same `Scene` a TOML file makes.

A program that holds its meshes already (trimesh objects, numpy arrays) adds them one by one,
each with a color, reflective or not, smooth or faceted, and a placement (translate, rotate,
scale, as a scene file's `[[object]]`), then sets the camera and the light:

    b = epr.SceneBuilder()
    b.add(trimesh.creation.box((4, 0.1, 4)), name="floor", color=(0.5, 0.4, 0.3), smooth=False)
    b.add((vertices, faces), name="ball", reflective=True, translate=(0, 1, 0))
    b.camera(eye=(0, 1.5, 4), target=(0, 1, 0), fov=50, resolution=(320, 240))
    scene = b.build()

Every value goes through the scene file's own checks (`epr.generators.check_*`, the mesh checks
of `epr.scene.mesh_from_arrays`) and a bad one raises the same `InputError`, its message naming
the builder's `source` and the key (`scene: object[1].color must be a list of 3 numbers, ...`).
The camera, light and animation take the scene file's tables as keyword dicts too (`camera=
{"fov": ..., "orbit": {...}}`), checked by the TOML loader itself.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import InputError
from .generators import check_bool, check_str, check_table, check_vec, check_float, fmt, generate_mesh, is_number
from .scene import Scene, SceneObject, _Loader, load_mesh_file, mesh_from_arrays, place

DEFAULT_BACKGROUND = (0.05, 0.05, 0.08)  # as a scene file without `background`
MAX_TRANSLATE = 1e12
MAX_SCALE = 1e6


def _plain(value):
    """numpy arrays and scalars as the lists and floats the scene file's checks take."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _arrays(mesh, source, shown):
    """(vertices, faces) numpy arrays of a mesh given as a trimesh object (or anything with
    `vertices` and `faces`) or a (vertices, faces) pair."""
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        v, f = mesh.vertices, mesh.faces
    elif isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        v, f = mesh
    else:
        raise InputError(source, f"{shown}: expected a trimesh.Trimesh, a (vertices, faces) pair, a mesh file "
                                 f"path or {{'generator': name, 'params': {{...}}}}, got {type(mesh).__name__}")
    try:
        v = np.asarray(v, np.float64)
    except (TypeError, ValueError):
        raise InputError(source, f"{shown}: vertices must be numbers (a (V, 3) array)") from None
    f = np.asarray(f)
    if f.dtype == object:
        raise InputError(source, f"{shown}: faces must be a (F, 3) integer array")
    return v, f


class SceneBuilder:
    """Collects objects, a camera, a light and an animation; `build()` checks and makes the Scene.

    `source` names the builder in error messages (as a scene file's path does)."""

    def __init__(self, *, camera=None, light=None, animation=None, background=None, source: str = "scene"):
        self.source = str(source)
        self._objects = []   # (where, default name, mesh spec, options)
        self._camera = {} if camera is None else camera
        self._light = {} if light is None else light
        self._animation = {} if animation is None else animation
        self._background = background

    # ---- the scene-wide tables ----------------------------------------------------------------
    def camera(self, eye=None, target=None, *, fov=None, resolution=None, orbit=None) -> "SceneBuilder":
        """A fixed eye at `eye` looking at `target`, or an `orbit` table as a scene file's
        `[camera.orbit]`; `fov` vertical degrees, `resolution` (width, height)."""
        d = {}
        if fov is not None:
            d["fov"] = fov
        if resolution is not None:
            d["resolution"] = list(resolution) if isinstance(resolution, tuple) else resolution
        if orbit is not None:
            if eye is not None or target is not None:
                raise InputError(self.source, "camera: give either eye= and target= or orbit=, not both")
            d["orbit"] = orbit
        elif eye is not None or target is not None:
            if eye is None or target is None:
                raise InputError(self.source, "camera: give both eye= and target=")
            e = _plain(eye)
            if not isinstance(e, list) or len(e) != 3:
                raise InputError(self.source, f"camera.eye must be a list of 3 numbers, got {fmt(e)}")
            # a still eye: an orbit of radius 0 about the eye, at the eye's height
            d["orbit"] = {"center": e, "radius": 0.0, "height": e[1], "target": target}
        self._camera = d
        return self

    def light(self, position=None, color=None, ambient=None) -> "SceneBuilder":
        """The point light (as a scene file's `[light]`)."""
        self._light = {k: v for k, v in (("position", position), ("color", color), ("ambient", ambient))
                       if v is not None}
        return self

    def animation(self, frames=None, spin=None, orbit=None) -> "SceneBuilder":
        """The scene's own animation (as a scene file's `[animation]`), for `Renderer.render(t)`."""
        self._animation = {k: v for k, v in (("frames", frames), ("spin", spin), ("orbit", orbit)) if v is not None}
        return self

    def background(self, color) -> "SceneBuilder":
        self._background = color
        return self

    # ---- objects ------------------------------------------------------------------------------
    def add(self, mesh, *, name=None, color=(0.8, 0.8, 0.8), reflective=False, smooth=True,
            translate=(0.0, 0.0, 0.0), rotate=(0.0, 0.0, 0.0), scale=1.0) -> "SceneBuilder":
        """One object. `mesh`: a trimesh.Trimesh (or anything with `vertices` and `faces`), a
        (vertices (V, 3), faces (F, 3)) pair, a mesh file path, or {"generator": name, "params":
        {...}} (a named procedural mesh). `color` linear RGB in [0, 1]; `smooth` False draws it
        faceted (face normals); `rotate` Euler XYZ degrees; `scale` a number or three (nonzero,
        magnitude >= 1e-6; negative mirrors). Nothing is checked until `build()`."""
        i = len(self._objects)
        self._objects.append((f"object[{i}]", f"object{i}", mesh,
                              dict(name=name, color=color, reflective=reflective, smooth=smooth,
                                   translate=translate, rotate=rotate, scale=scale)))
        return self

    def build(self) -> Scene:
        """Check everything and make the Scene; the first problem raises InputError."""
        s = self.source
        loader = _Loader(s, Path.cwd())
        for what, value in (("camera", self._camera), ("light", self._light), ("animation", self._animation)):
            if not isinstance(value, dict):
                raise InputError(s, f"{what} must be a table (a dict), got {fmt(value)}")
        camera = loader.camera(_plain(self._camera))
        light = loader.light(_plain(self._light))
        animation = loader.animation(_plain(self._animation))
        background = (check_vec(_plain(self._background), "background", s, 3, 0.0, 1.0)
                      if self._background is not None else np.array(DEFAULT_BACKGROUND))
        if not self._objects:
            raise InputError(s, "scene has no objects (add some with SceneBuilder.add)")
        cache = {}
        objects = [self._object(where, default, mesh, opts, cache) for where, default, mesh, opts in self._objects]
        seen = set()
        for o in objects:
            if o.name in seen:
                raise InputError(s, f"two objects are named {fmt(o.name)}")
            seen.add(o.name)
        return Scene(objects, camera, light, animation, background, s)

    def _object(self, where, default_name, mesh, opts, cache) -> SceneObject:
        s = self.source
        o = {k: _plain(v) for k, v in opts.items()}
        name = check_str(o["name"], f"{where}.name", s) if o["name"] is not None else default_name
        smooth = check_bool(o["smooth"], f"{where}.smooth", s)
        reflective = check_bool(o["reflective"], f"{where}.reflective", s)
        color = check_vec(o["color"], f"{where}.color", s, 3, 0.0, 1.0)
        translate = check_vec(o["translate"], f"{where}.translate", s, 3, -MAX_TRANSLATE, MAX_TRANSLATE)
        rotate = check_vec(o["rotate"], f"{where}.rotate", s, 3, -1e6, 1e6)
        scale = _scale(o["scale"], f"{where}.scale", s)
        m = self._mesh(mesh, where, smooth, cache)
        return place(name, m, translate, rotate, scale, color, reflective, smooth)

    def _mesh(self, mesh, where, smooth, cache):
        s = self.source
        if isinstance(mesh, (str, os.PathLike)):
            path = Path(mesh).resolve()
            key = ("file", str(path), smooth)
            if key not in cache:
                cache[key] = load_mesh_file(path, s, f"{where}.mesh", smooth, os.fspath(mesh))
            return cache[key]
        if isinstance(mesh, dict):
            check_table(mesh, f"{where}.mesh", s, {"generator", "params"})
            if "generator" not in mesh:
                raise InputError(s, f"{where}.mesh.generator is required")
            gname = check_str(mesh["generator"], f"{where}.mesh.generator", s)
            params = _plain(mesh.get("params", {}))
            key = ("generator", gname, repr(params), smooth)
            if key not in cache:
                v, f = generate_mesh(gname, params, s, f"{where}.mesh.params")
                cache[key] = mesh_from_arrays(v, f, s, f"{where}.mesh", smooth)
            return cache[key]
        key = ("object", id(mesh), smooth)  # the same mesh object twice: one Mesh (and one set of LOD levels)
        if key not in cache:
            v, f = _arrays(mesh, s, f"{where}.mesh")
            cache[key] = (mesh, mesh_from_arrays(v, f, s, f"{where}.mesh", smooth))  # keep mesh alive: ids stay unique
        return cache[key][1]


def _scale(sc, where, s) -> np.ndarray:
    """A scene file's scale: one nonzero number or three, each of magnitude >= 1e-6."""
    if is_number(sc):
        k = check_float(sc, where, s, -MAX_SCALE, MAX_SCALE)
        if k == 0:
            raise InputError(s, f"{where} must be nonzero")
        scale = np.full(3, k)
    else:
        scale = check_vec(sc, where, s, 3, -MAX_SCALE, MAX_SCALE, nonzero=True)
    if np.any(np.abs(scale) < 1e-6):
        raise InputError(s, f"{where} components must have magnitude >= 1e-6, got {fmt(sc)}")
    return scale
