"""The TOML scene format and the scene model.

A scene file names a camera that orbits a point, one point light, an animation (the eye orbits,
reflectors spin about their own vertical axis) and a list of objects, each a mesh file or a
named procedural mesh, optionally followed by a procedural group (`[generator]`). Y is up,
angles are in degrees, lengths in scene units. `load_scene` validates everything strictly:
every problem raises `InputError` whose message starts with the file and names the key
(`object[2].color`, indices from 0).

Mesh vertices are centered at load (the bounding-box center, in float64, is subtracted and
folded into the object's translation), so local coordinates stay small for meshes modelled far
from the origin, and a reflector's local origin is the center of its cube map.
"""

from __future__ import annotations

import copy
import importlib.resources
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from epr.errors import InputError
from epr.generators import (check_bool, check_float, check_int, check_str, check_table,
                            check_vec, fmt, generate_group, generate_mesh, is_number)

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".gltf", ".off")
MAX_RESOLUTION = 16384

# --------------------------------------------------------------------------------------------
# Model
# --------------------------------------------------------------------------------------------


def _unit(v):
    """Rows of v scaled to unit length; zero rows become +Y (degenerate faces)."""
    n = np.linalg.norm(v, axis=1, keepdims=True)
    out = np.divide(v, n, out=np.zeros_like(v), where=n > 0)
    out[n[:, 0] == 0] = (0.0, 1.0, 0.0)
    return out


def face_normals(vertices, faces, unit=True):
    """Per-face normals (area-weighted, i.e. twice the area, unless unit)."""
    a = vertices[faces[:, 0]]
    fn = np.cross(vertices[faces[:, 1]] - a, vertices[faces[:, 2]] - a)
    return _unit(fn) if unit else fn


def vertex_normals(vertices, faces):
    """Unit vertex normals: the area-weighted sum of the normals of the faces around each."""
    fn = face_normals(vertices, faces, unit=False)
    vn = np.empty_like(vertices)
    for c in range(3):
        vn[:, c] = sum(np.bincount(faces[:, k], weights=fn[:, c], minlength=len(vertices)) for k in range(3))
    return _unit(vn)


class Mesh:
    """Triangle mesh in local coordinates, centered on its bounding box.

    vertices (V,3) float64, normals (V,3) float64 unit vertex normals, faces (F,3) int32,
    center_offset (3,) the bounding-box center that was subtracted, bounding_radius max |v|.
    With smooth=False vertices are unmerged (three per face) so vertex normals = face normals.
    """

    def __init__(self, vertices, faces, smooth=True):
        v = np.asarray(vertices, np.float64)
        f = np.asarray(faces, np.int32)
        lo, hi = v.min(axis=0), v.max(axis=0)
        self.center_offset = (lo + hi) / 2.0
        v = v - self.center_offset
        self.smooth = bool(smooth)
        if smooth:
            self.vertices, self.faces, self.normals = v, f, vertex_normals(v, f)
        else:
            self.vertices = v[f.reshape(-1)]
            self.faces = np.arange(3 * len(f), dtype=np.int32).reshape(-1, 3)
            self.normals = np.repeat(face_normals(v, f), 3, axis=0)
        self.bounding_radius = float(np.sqrt((self.vertices**2).sum(axis=1).max()))

    @property
    def triangle_count(self) -> int:
        return len(self.faces)


def rotation_xyz(deg) -> np.ndarray:
    """3x3 rotation: about X, then Y, then Z (Euler XYZ, degrees): Rz @ Ry @ Rx."""
    x, y, z = np.radians(np.asarray(deg, np.float64))
    cx, sx, cy, sy, cz, sz = np.cos(x), np.sin(x), np.cos(y), np.sin(y), np.cos(z), np.sin(z)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


@dataclass
class SceneObject:
    """One object: a centered mesh and its pose.

    translate is the world position of the mesh's local origin (the bounding-box center of the
    mesh as given, posed), i.e. the scene file's translate plus the posed centering offset.
    """

    name: str
    mesh: Mesh
    translate: np.ndarray
    rotate: np.ndarray
    scale: np.ndarray
    color: np.ndarray
    reflective: bool = False
    smooth: bool = True

    def model_matrix(self, spin_deg=0.0, _spin_rot=None) -> np.ndarray:
        """4x4 M = T . Ry(spin) . R_xyz . S (spin about the vertical through the local origin).
        `_spin_rot`: rotation_xyz((0, spin_deg, 0)) when the caller made it already (the same
        bits); R_xyz is kept while `rotate` holds the same values, and an unspun object's whole
        matrix while its pose does (a frame's matrices are made for every object, every frame)."""
        key = _pose_key(self)
        cache = self.__dict__.get("_pose_cache")
        if key is not None and (cache is None or cache[0] != key):
            cache = self.__dict__["_pose_cache"] = [key, rotation_xyz(self.rotate), None]
        elif key is None:
            cache = None
        unspun = cache is not None and type(spin_deg) is float and spin_deg == 0.0 and math.copysign(1.0, spin_deg) > 0
        if unspun and cache[2] is not None:
            return cache[2].copy()
        spin = _spin_rot if _spin_rot is not None else rotation_xyz((0.0, spin_deg, 0.0))
        m = np.eye(4)
        m[:3, :3] = spin @ (cache[1] if cache is not None else rotation_xyz(self.rotate)) * self.scale
        m[:3, 3] = self.translate
        if unspun:
            cache[2] = m.copy()
        return m


def _pose_key(o):
    """The values a SceneObject's matrix is made of (None when they are not plain float arrays:
    nothing is kept then)."""
    parts = (o.rotate, o.scale, o.translate)
    if not all(type(a) is np.ndarray and a.dtype == np.float64 for a in parts):
        return None
    return tuple((a.shape, a.tobytes()) for a in parts)


_F64 = np.dtype(np.float64)


def _poses_key(objects):
    """Every object's pose values and whether it spins, as one bytes value (None when some pose
    is not plain float64 3-vectors: nothing is kept then)."""
    parts = [a for o in objects for a in (o.rotate, o.scale, o.translate)]
    if not parts or any(type(a) is not np.ndarray for a in parts) or {a.dtype for a in parts} != {_F64}:
        return None
    try:
        flat = np.concatenate(parts)
    except ValueError:  # not all 1-D
        return None
    if flat.shape != (3 * len(parts),):
        return None
    return flat.tobytes() + bytes([bool(o.reflective) for o in objects])


@dataclass
class Light:
    position: np.ndarray
    color: np.ndarray
    ambient: float


@dataclass
class Orbit:
    """The eye circles `center` at world height `height`; angle 0 puts it at +z of center."""

    center: np.ndarray
    radius: float
    height: float
    start: float
    target: np.ndarray


@dataclass
class Camera:
    fov: float  # vertical field of view, degrees
    resolution: tuple  # (width, height) pixels
    orbit: Orbit


@dataclass
class Animation:
    frames: int
    spin: float  # reflector revolutions over the sequence
    orbit: float  # eye revolutions over the sequence


@dataclass
class PosedObject:
    """An object in world coordinates at one frame (float64)."""

    name: str
    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    reflective: bool
    color: np.ndarray
    center: np.ndarray  # world position of the local origin (the cube-map center of a reflector)
    radius: float  # world bounding-sphere radius about center


@dataclass
class Scene:
    objects: list
    camera: Camera
    light: Light
    animation: Animation
    background: np.ndarray
    source: str
    reflectors: list = field(default_factory=list)

    def __post_init__(self):
        self.reflectors = [i for i, o in enumerate(self.objects) if o.reflective]

    @property
    def triangle_count(self) -> int:
        return sum(o.mesh.triangle_count for o in self.objects)

    def spin_deg(self, frame) -> float:
        """Spin angle of every reflector at `frame`, degrees."""
        return 360.0 * self.animation.spin * frame / self.animation.frames

    def eye(self, frame):
        """(eye position (3,), look-at target (3,)) float64 at `frame`."""
        o = self.camera.orbit
        a = math.radians(o.start + 360.0 * self.animation.orbit * frame / self.animation.frames)
        pos = o.center + np.array([o.radius * math.sin(a), 0.0, o.radius * math.cos(a)])
        pos[1] = o.height
        return pos, o.target.copy()

    def frame_input(self, frame):
        """The animation at `frame` as the camera and poses a caller would hand
        `Renderer.render` (epr.inputs.FrameInput: (Camera, Poses of the centered local frames))."""
        from epr.inputs import animation_input
        return animation_input(self, frame)

    def animation_key(self):
        """Every value `frame_input` reads (poses, camera orbit and fov, the animation), as one
        value: equal keys give equal frame inputs. None when some pose is not plain float64 (then
        nothing may be kept)."""
        poses = _poses_key(self.objects)
        if poses is None:
            return None
        o, a = self.camera.orbit, self.animation
        try:
            where = np.asarray(o.center, np.float64).tobytes() + np.asarray(o.target, np.float64).tobytes()
        except (TypeError, ValueError):
            return None
        return poses, where, repr((self.camera.fov, o.radius, o.height, o.start, a.frames, a.spin, a.orbit))

    def model_matrices(self, frame) -> np.ndarray:
        """(N,4,4) float64 model matrices at `frame` (only reflectors spin)."""
        spin = self.spin_deg(frame)
        spin_rot = rotation_xyz((0.0, spin, 0.0))  # one rotation for every reflector (the same bits)
        objs = self.objects
        key = _poses_key(objs)
        kept = self.__dict__.get("_unspun")
        if key is None or kept is None or kept[0] != key:
            out = np.stack([o.model_matrix(spin, spin_rot) if o.reflective else o.model_matrix(0.0) for o in objs])
            if key is not None:
                refl = np.array([i for i, o in enumerate(objs) if o.reflective], np.int64)
                # the reflectors' R_xyz and scales, stacked: each frame spins them all at once
                rot = np.array([rotation_xyz(objs[i].rotate) for i in refl]).reshape(-1, 3, 3)
                scale = np.array([objs[i].scale for i in refl]).reshape(-1, 3)
                self.__dict__["_unspun"] = (key, out.copy(), refl, rot, scale[:, None, :])
            return out
        # no pose changed since: the unspun objects' matrices as they were, only the reflectors'
        # rotation anew (model_matrix's `spin @ R_xyz * scale`, stacked: the same bits)
        out = kept[1].copy()
        refl, rot, scale = kept[2:]
        out[refl, :3, :3] = np.matmul(spin_rot, rot) * scale
        return out

    def posed(self, frame) -> list:
        """Every object in world coordinates at `frame`.

        Faces are reversed for mirroring scales (negative determinant) so winding stays
        counter-clockwise seen from the front.
        """
        out = []
        for o, m in zip(self.objects, self.model_matrices(frame)):
            lin = m[:3, :3]
            v = o.mesh.vertices @ lin.T + m[:3, 3]
            n = _unit(o.mesh.normals @ np.linalg.inv(lin))  # inverse transpose, row vectors
            f = o.mesh.faces if np.linalg.det(lin) > 0 else np.ascontiguousarray(o.mesh.faces[:, ::-1])
            out.append(PosedObject(o.name, v, n, f, o.reflective, o.color.copy(), m[:3, 3].copy(),
                                   o.mesh.bounding_radius * float(np.abs(o.scale).max())))
        return out


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------

SHIPPED = ("default", "breakfast")


def _deep_merge(base, over):
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _resolve(path_or_name):
    """(path of the scene file, name to show in messages)."""
    if path_or_name is None:
        path_or_name = "default"
    if not isinstance(path_or_name, (str, os.PathLike)):
        raise InputError("scene", f"expected a path or a scene name, got {fmt(path_or_name)}")
    text = os.fspath(path_or_name)
    p = Path(text)
    if p.suffix == "" and os.sep not in text and "/" not in text and not p.exists():
        res = importlib.resources.files("epr.scenes") / f"{text}.toml"
        if not res.is_file():
            raise InputError(text, "no such scene file, and not a shipped scene "
                                   f"(shipped: {', '.join(SHIPPED)})")
        return Path(str(res)), str(res)
    return p, text


def _read_toml(path, shown):
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(shown, "scene file not found") from None
    except IsADirectoryError:
        raise InputError(shown, "is a directory, not a scene file") from None
    except OSError as e:
        raise InputError(shown, f"cannot read scene file ({e.strerror or e})") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise InputError(shown, "scene file is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(shown, f"invalid TOML: {e}") from None


# Text mesh formats: read as UTF-8, else Latin-1 (every byte is a character), so a comment in any
# common 8-bit encoding never stops a load. Binary formats (GLB, binary PLY/STL) go to trimesh as is.
TEXT_MESH_SUFFIXES = (".obj", ".off")
# Largest local coordinate magnitude accepted: beyond it float32 squares overflow on the device.
MAX_MESH_COORDINATE = 1e12


def load_mesh_file(path, source, where, smooth=True, given=None) -> Mesh:
    """Read and check one mesh file; every problem is an InputError naming `source`. What the
    file asks for that epr does not model (materials, textures) is said once, as an
    `InputNotice` warning."""
    import trimesh

    shown = f"{where} = {(given if given is not None else str(path))!r}"
    if not path.exists():
        raise InputError(source, f"{shown}: mesh file not found")
    if not path.is_file():
        raise InputError(source, f"{shown}: not a file")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputError(source, f"{shown}: unsupported mesh format "
                                 f"(supported: {', '.join(MESH_SUFFIXES)})")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise InputError(source, f"{shown}: cannot read mesh ({e.strerror or e})") from None
    text = None
    if suffix in TEXT_MESH_SUFFIXES:
        text = _decode_text(data)
        if suffix == ".obj":
            _check_obj_indices(text, source, shown)
    try:
        import io
        stream = io.BytesIO(text.encode("utf-8") if text is not None else data)
        m = trimesh.load(stream, file_type=suffix[1:], force="mesh", process=False,
                         resolver=trimesh.resolvers.FilePathResolver(str(path)))
        v = np.asarray(m.vertices, np.float64)
        f = np.asarray(m.faces)
    except Exception as e:  # trimesh raises many kinds; all mean "cannot read this file"
        reason = str(e).splitlines()[0][:120] if str(e) else type(e).__name__
        raise InputError(source, f"{shown}: cannot read mesh ({reason})") from None
    mesh = mesh_from_arrays(v, f, source, shown, smooth)
    unmodeled = _unmodeled(text, path) if suffix == ".obj" else _unmodeled_visual(m)
    if unmodeled:
        import warnings

        from epr.errors import InputNotice
        warnings.warn(InputNotice(source, f"{shown}: epr draws it in the object's color and ignores "
                                          f"{'; '.join(unmodeled)}"), stacklevel=2)
    return mesh


def _decode_text(data: bytes) -> str:
    """A text mesh's characters: UTF-16 or UTF-8 by their byte-order marks, else UTF-8, else
    Latin-1 (which every byte sequence is; comments in Windows-1252 and the like read fine)."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            return data.decode("utf-16")
        except UnicodeDecodeError:
            pass
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _check_obj_indices(text, source, shown):
    """Every face index of an OBJ within its vertices, in the file's own numbering (1-based, or
    negative: relative to the last vertex so far); the error names the line."""
    n = 0
    for lineno, line in enumerate(text.splitlines(), start=1):
        if line.startswith("v ") or line.startswith("v\t"):
            n += 1
        elif line.startswith("f ") or line.startswith("f\t"):
            for token in line.split()[1:]:
                head = token.split("/", 1)[0]
                try:
                    i = int(head)
                except ValueError:
                    raise InputError(source, f"{shown}: line {lineno}: face index {head!r} is not an integer") from None
                if i == 0 or i > n or i < -n:
                    raise InputError(source, f"{shown}: line {lineno}: face index {i} is out of range: "
                                             f"{n} vertices defined so far (OBJ numbers them 1..{n}, or -1..-{n} "
                                             "counting back)" if n else
                                             f"{shown}: line {lineno}: face index {i} before any vertex")


def _unmodeled(text, path) -> list[str]:
    """What an OBJ names that epr does not model: material libraries (and whether each is
    there) and materials. (Texture coordinates alone ask for nothing.)"""
    libs, mats = [], []
    for line in text.splitlines():
        parts = line.split(maxsplit=1)
        if not parts:
            continue
        if parts[0] == "mtllib" and len(parts) > 1:
            libs.append(parts[1].strip())
        elif parts[0] == "usemtl" and len(parts) > 1:
            if parts[1].strip() not in mats:
                mats.append(parts[1].strip())
    out = []
    for lib in libs:
        out.append(f"material library {lib!r}" + ("" if (path.parent / lib).is_file() else " (absent)"))
    if mats:
        shown = ", ".join(repr(m) for m in mats[:3]) + (f" and {len(mats) - 3} more" if len(mats) > 3 else "")
        out.append(f"material{'s' if len(mats) > 1 else ''} {shown}")
    return out


def _unmodeled_visual(mesh) -> list[str]:
    """What a PLY/STL/GLB carries that epr does not model, as trimesh read it."""
    visual = getattr(mesh, "visual", None)
    kind = getattr(visual, "kind", None)
    if kind == "texture":
        return ["its material and texture"]
    if kind in ("vertex", "face"):
        return [f"its {kind} colors"]
    return []


def mesh_from_arrays(v, f, source, shown, smooth=True) -> Mesh:
    """Check raw arrays (shape, finiteness, indices) and build a centered Mesh."""
    if f.size == 0 or v.size == 0:
        raise InputError(source, f"{shown}: mesh is empty (no triangles)")
    if v.ndim != 2 or v.shape[1] != 3:
        raise InputError(source, f"{shown}: vertices must be 3D points, got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise InputError(source, f"{shown}: faces must be triangles, got {f.shape[-1]}-gons")
    if not np.issubdtype(f.dtype, np.integer):
        raise InputError(source, f"{shown}: face indices are not integers")
    if not np.isfinite(v).all():
        raise InputError(source, f"{shown}: mesh has NaN or infinite vertex coordinates")
    if f.min() < 0 or f.max() >= len(v):
        raise InputError(source, f"{shown}: face index out of range (0..{len(v) - 1}, counting from 0), "
                                 f"found {int(f.min()) if f.min() < 0 else int(f.max())}")
    big = float(np.abs(v).max())
    if big > MAX_MESH_COORDINATE:
        raise InputError(source, f"{shown}: vertex coordinate {big:.3g} is beyond epr's range "
                                 f"(|x| <= {MAX_MESH_COORDINATE:.0e}; scale the mesh down and use the object's scale)")
    mesh = Mesh(v, f.astype(np.int32), smooth=smooth)
    # what the device sees: float32 coordinates about the mesh's center
    t = mesh.vertices.astype(np.float32)[mesh.faces]
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        area = np.abs(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])).max(axis=1)
    if not np.any(area > 0):
        raise InputError(source, f"{shown}: no triangle has a nonzero area at float32 precision "
                                 f"(all {len(f)} are degenerate, or the mesh spans {2 * mesh.bounding_radius:.3g} "
                                 "units: scale it up and use the object's scale)")
    return mesh


def place(name, mesh, translate, rotate, scale, color, reflective, smooth) -> SceneObject:
    """A SceneObject of a centered Mesh at a placement of the mesh as given: the centering offset
    is folded into the translation (world = T + R S (v_local + offset)), as the TOML loader and
    epr.build.SceneBuilder do."""
    r = rotation_xyz(rotate)
    translate = translate + r @ (scale * mesh.center_offset)
    return SceneObject(name, mesh, translate, rotate, scale, color, reflective, smooth)


class _Loader:
    def __init__(self, source, base_dir):
        self.source = source
        self.base_dir = base_dir
        self.cache = {}

    # ---- top level -----------------------------------------------------------------------
    def scene(self, d) -> Scene:
        s = self.source
        check_table(d, "", s, {"background", "camera", "light", "animation", "generator", "object"})
        background = (check_vec(d["background"], "background", s, 3, 0.0, 1.0)
                      if "background" in d else np.array([0.05, 0.05, 0.08]))
        camera = self.camera(d.get("camera", {}))
        light = self.light(d.get("light", {}))
        animation = self.animation(d.get("animation", {}))
        entries = d.get("object", [])
        if not isinstance(entries, list):
            raise InputError(s, f"object must be an array of tables ([[object]]), got {fmt(entries)}")
        objects = [self.object(e, f"object[{i}]", f"object{i}") for i, e in enumerate(entries)]
        if "generator" in d:
            g = check_table(d["generator"], "generator", s,
                            {"name", "reflectors", "size", "seed"})
            if "name" not in g:
                raise InputError(s, "generator.name is required")
            params = {k: v for k, v in g.items() if k != "name"}
            for i, e in enumerate(generate_group(g["name"], params, s)):
                objects.append(self.object(e, f"generator.object[{i}]", f"generated{i}"))
        if not objects:
            raise InputError(s, "scene has no objects (add [[object]] entries or a [generator])")
        seen = set()
        for o in objects:
            if o.name in seen:
                raise InputError(s, f"two objects are named {fmt(o.name)}")
            seen.add(o.name)
        return Scene(objects, camera, light, animation, background, str(s))

    def camera(self, d) -> Camera:
        s = self.source
        check_table(d, "camera", s, {"fov", "resolution", "orbit"})
        fov = check_float(d.get("fov", 60.0), "camera.fov", s, 0.0, 180.0, True, True)
        res = d.get("resolution", [320, 240])
        if not isinstance(res, list) or len(res) != 2:
            raise InputError(s, f"camera.resolution must be [width, height], got {fmt(res)}")
        res = tuple(check_int(x, "camera.resolution", s, 1, MAX_RESOLUTION) for x in res)
        o = check_table(d.get("orbit", {}), "camera.orbit", s,
                        {"center", "radius", "height", "start", "target"})
        center = check_vec(o.get("center", [0.0, 1.0, 0.0]), "camera.orbit.center", s)
        radius = check_float(o.get("radius", 4.0), "camera.orbit.radius", s, 0.0)
        height = check_float(o.get("height", 1.6), "camera.orbit.height", s)
        start = check_float(o.get("start", 0.0), "camera.orbit.start", s)
        target = (check_vec(o["target"], "camera.orbit.target", s) if "target" in o
                  else center.copy())
        if radius == 0 and target[0] == center[0] and target[2] == center[2]:
            raise InputError(s, "camera.orbit: with radius 0 the target must not be straight "
                                "above or below the eye")
        return Camera(fov, res, Orbit(center, radius, height, start, target))

    def light(self, d) -> Light:
        s = self.source
        check_table(d, "light", s, {"position", "color", "ambient"})
        return Light(check_vec(d.get("position", [2.0, 3.5, 1.0]), "light.position", s),
                     check_vec(d.get("color", [1.0, 1.0, 1.0]), "light.color", s, 3, 0.0, 1.0),
                     check_float(d.get("ambient", 0.2), "light.ambient", s, 0.0, 1.0))

    def animation(self, d) -> Animation:
        s = self.source
        check_table(d, "animation", s, {"frames", "spin", "orbit"})
        return Animation(check_int(d.get("frames", 1), "animation.frames", s, 1, 10_000_000),
                         check_float(d.get("spin", 0.0), "animation.spin", s, -1e6, 1e6),
                         check_float(d.get("orbit", 0.0), "animation.orbit", s, -1e6, 1e6))

    # ---- objects -------------------------------------------------------------------------
    def object(self, d, where, default_name) -> SceneObject:
        s = self.source
        check_table(d, where, s, {"name", "mesh", "generator", "params", "translate", "rotate",
                                  "scale", "color", "reflective", "smooth"})
        name = check_str(d["name"], f"{where}.name", s) if "name" in d else default_name
        smooth = check_bool(d.get("smooth", True), f"{where}.smooth", s)
        reflective = check_bool(d.get("reflective", False), f"{where}.reflective", s)
        translate = check_vec(d.get("translate", [0.0, 0.0, 0.0]), f"{where}.translate", s, 3,
                              -1e12, 1e12)
        rotate = check_vec(d.get("rotate", [0.0, 0.0, 0.0]), f"{where}.rotate", s, 3, -1e6, 1e6)
        sc = d.get("scale", 1.0)
        if is_number(sc):
            k = check_float(sc, f"{where}.scale", s, -1e6, 1e6)
            if k == 0:
                raise InputError(s, f"{where}.scale must be nonzero")
            scale = np.full(3, k)
        else:
            scale = check_vec(sc, f"{where}.scale", s, 3, -1e6, 1e6, nonzero=True)
        if np.any(np.abs(scale) < 1e-6):
            raise InputError(s, f"{where}.scale components must have magnitude >= 1e-6, got {fmt(sc)}")
        color = check_vec(d.get("color", [0.8, 0.8, 0.8]), f"{where}.color", s, 3, 0.0, 1.0)
        if ("mesh" in d) == ("generator" in d):
            raise InputError(s, f"{where} needs exactly one of mesh or generator")
        if "params" in d and "mesh" in d:
            raise InputError(s, f"{where}.params goes with generator, not with mesh")
        if "mesh" in d:
            rel = check_str(d["mesh"], f"{where}.mesh", s)
            path = (self.base_dir / rel).resolve()
            key = (str(path), smooth)
            if key not in self.cache:
                self.cache[key] = load_mesh_file(path, s, f"{where}.mesh", smooth, rel)
        else:
            gname = check_str(d["generator"], f"{where}.generator", s)
            params = d.get("params", {})
            check_table(params, f"{where}.params", s, set(params) if isinstance(params, dict) else ())
            key = (gname, repr(params), smooth)
            if key not in self.cache:
                v, f = generate_mesh(gname, params, s, f"{where}.params")
                self.cache[key] = mesh_from_arrays(v, f, s, f"{where}.generator", smooth)
        # the same placement as a scene built in code (epr.build.SceneBuilder places with it too)
        return place(name, self.cache[key], translate, rotate, scale, color, reflective, smooth)


def load_scene(path_or_name=None, **overrides) -> Scene:
    """Load and validate a scene file (a path, or a shipped name: "default", "breakfast").

    overrides: top-level tables deep-merged into the file before validation, e.g.
    load_scene("breakfast", generator={"reflectors": 5, "size": 0.02}, camera={"resolution": [64, 48]}).
    """
    path, shown = _resolve(path_or_name)
    data = _read_toml(path, shown)
    if overrides:
        data = _deep_merge(data, overrides)
    return _Loader(shown, path.parent).scene(data)
