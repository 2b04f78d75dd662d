"""A corpus of meshes as real files arrive, made by the tests themselves (no downloads): the same
kinds of shapes saved the ways exporters save them.

- bracket.stl: an L bracket of two boxes (overlapping at the corner, so not manifold), as an STL
  triangle soup: no vertex shared between faces.
- knot.obj: a (2, 3) torus-knot tube whose vertices are split along its UV seams (the same
  position under two indices, as an exporter writes a texture seam), with texture coordinates.
- sphere.ply / sphere.glb: an icosphere in the binary formats.
- fins.obj: two plates that share an edge with a third (an edge of three faces: non-manifold).
- twins.obj: a plate and its coincident opposite-winding twin, each with its own vertices (a
  double-sided sheet).
- sheet.stl: a thin box 1/500 as thick as it is wide.
- genus.obj: three linked tori in one mesh (genus 3).
- tiny.obj / huge.obj: the knot in units a thousand times smaller and ten thousand times larger.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from epr.generators import generate_mesh


def _soup(v, f):
    """Every face with vertices of its own."""
    return v[f].reshape(-1, 3), np.arange(3 * len(f)).reshape(-1, 3)


def _box(extents, segments, at=(0.0, 0.0, 0.0)):
    v, f = generate_mesh("box", {"extents": list(extents), "segments": segments})
    return v + np.asarray(at), f


def _join(*parts):
    vs, fs, base = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(f + base)
        base += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def _knot_tube(n_along=120, n_around=16, tube=0.12):
    """(positions (rows+1)(cols+1) with the seams duplicated, uv, faces) of a (2, 3) torus knot's
    tube: a grid in (along, around) whose last row and column repeat the first's positions."""
    t = np.linspace(0.0, 2 * np.pi, n_along + 1)
    p, q = 2, 3

    def curve(s):
        r = 2 + np.cos(q * s)
        return np.stack([r * np.cos(p * s), np.sin(q * s), r * np.sin(p * s)], axis=-1) * 0.25

    c = curve(t)
    c[-1] = c[0]
    tangent = curve(t + 1e-4) - curve(t - 1e-4)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    ref = np.array([0.0, 1.0, 0.0])
    n1 = np.cross(tangent, ref)
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 = np.cross(tangent, n1)
    a = np.linspace(0.0, 2 * np.pi, n_around + 1)
    ring = np.cos(a)[None, :, None] * n1[:, None, :] + np.sin(a)[None, :, None] * n2[:, None, :]
    pos = c[:, None, :] + tube * ring
    pos[-1] = pos[0]          # the seam along the tube: the same positions
    pos[:, -1] = pos[:, 0]    # the seam around it
    uv = np.stack(np.meshgrid(np.linspace(0, 1, n_along + 1), np.linspace(0, 1, n_around + 1), indexing="ij"), -1)
    cols = n_around + 1
    faces = []
    for i in range(n_along):
        for j in range(n_around):
            a0, a1, b0, b1 = i * cols + j, i * cols + j + 1, (i + 1) * cols + j, (i + 1) * cols + j + 1
            faces += [(a0, b0, a1), (a1, b0, b1)]
    v, f = pos.reshape(-1, 3), np.array(faces)
    # wind outward (the tube's frame may be left-handed)
    centroid_dir = v[f].mean(axis=1) - c[np.arange(len(f)) // (2 * n_around)]
    normal = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    if np.einsum("ij,ij->", normal, centroid_dir) < 0:
        f = f[:, ::-1]
    return v, uv.reshape(-1, 2), f


def _write_obj(path, v, f, uv=None):
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in v]
    if uv is not None:
        lines += [f"vt {s:.9g} {t:.9g}" for s, t in uv]
        lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in f]
    else:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    Path(path).write_text("\n".join(lines) + "\n")


def _export(path, v, f):
    trimesh.Trimesh(v, f, process=False).export(str(path))


def write_corpus(folder) -> dict:
    """Write every corpus mesh into `folder`; {name: path}."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {}

    arm = _box((1.0, 0.12, 0.6), 12, at=(0.0, -0.34, 0.0))
    post = _box((0.12, 0.8, 0.6), 12, at=(-0.44, 0.0, 0.0))
    v, f = _soup(*_join(arm, post))
    out["bracket.stl"] = folder / "bracket.stl"
    _export(out["bracket.stl"], v, f)

    kv, kuv, kf = _knot_tube()
    out["knot.obj"] = folder / "knot.obj"
    _write_obj(out["knot.obj"], kv, kf, kuv)
    for name, k in (("tiny.obj", 1e-3), ("huge.obj", 1e4)):
        out[name] = folder / name
        _write_obj(out[name], kv * k, kf, kuv)

    sv, sf = generate_mesh("sphere", {"radius": 0.5, "subdivisions": 4})
    for name in ("sphere.ply", "sphere.glb"):
        out[name] = folder / name
        _export(out[name], sv, sf)

    # three plates on one edge (x = 0, the z axis): a fan of fins
    fins = []
    for angle in (0.0, 120.0, 240.0):
        pv, pf = generate_mesh("plane", {"extents": [0.5, 1.0], "segments": 16})
        pv = pv + np.array([0.25, 0.0, 0.0])
        r = np.radians(angle)
        rot = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
        fins.append((pv @ rot.T, pf))
    out["fins.obj"] = folder / "fins.obj"
    _write_obj(out["fins.obj"], *_join(*fins))

    pv, pf = generate_mesh("plane", {"extents": [1.0, 1.0], "segments": 20})
    out["twins.obj"] = folder / "twins.obj"
    _write_obj(out["twins.obj"], *_join((pv, pf), (pv.copy(), pf[:, ::-1])))

    out["sheet.stl"] = folder / "sheet.stl"
    _export(out["sheet.stl"], *_soup(*_box((1.0, 0.002, 1.0), 16)))

    tori = []
    for k, (axis, shift) in enumerate((("x", -0.7), ("y", 0.0), ("x", 0.7))):
        tv, tf = generate_mesh("torus", {"major": 0.5, "minor": 0.12, "major_segments": 48, "minor_segments": 16})
        if axis == "x":  # stand it up so it links with the flat one
            tv = tv[:, [1, 0, 2]]
            tf = tf[:, ::-1]
        tori.append((tv + np.array([shift, 0.0, 0.0]), tf))
    out["genus.obj"] = folder / "genus.obj"
    _write_obj(out["genus.obj"], *_join(*tori))
    return out


# Where the corpus room puts each mesh: (file, translate, scale). A scale undoes the tiny and
# huge units, so every object is about the same size in the room.
ROOM_PLACES = [("bracket.stl", [1.2, 1.0, 0.0], 0.8), ("knot.obj", [-1.2, 1.2, 0.3], 1.0),
               ("sphere.ply", [0.0, 1.0, 1.3], 0.6), ("sphere.glb", [0.2, 0.5, -1.4], 0.5),
               ("fins.obj", [-0.9, 0.6, -1.1], 0.8), ("twins.obj", [1.0, 2.2, -0.8], 0.7),
               ("sheet.stl", [-1.3, 2.3, -0.2], 0.8), ("genus.obj", [0.9, 0.4, 1.1], 0.6),
               ("tiny.obj", [0.3, 1.0, 0.45], 300.0), ("huge.obj", [-0.4, 1.5, 1.0], 3e-5)]
ID_STEP = 20  # object i's albedo red channel is i * ID_STEP / 255: with ambient 1 its texels say who it is


def write_corpus_room(folder) -> Path:
    """A scene: a 4 x 3 x 4 room, every corpus mesh around a mirror ball at (0, 1.1, 0), lit by
    ambient light only so each texel's red channel names its object (red // ID_STEP = index)."""
    files = write_corpus(folder)
    lines = ["[camera]\nresolution = [64, 48]\n[camera.orbit]\ncenter = [0.0, 1.0, 0.0]\nradius = 2.0\n"
             "height = 1.3\n[light]\nambient = 1.0\n",
             '[[object]]\nname = "room"\ngenerator = "room"\nparams = { extents = [4.0, 3.0, 4.0], segments = 4 }\n'
             "translate = [0.0, 1.5, 0.0]\nsmooth = false\ncolor = [0.0, 0.0, 0.0]\n"]
    for i, (name, at, scale) in enumerate(ROOM_PLACES, start=1):
        lines.append(f'[[object]]\nname = "{name}"\nmesh = "{files[name].name}"\ntranslate = {at}\nscale = {scale}\n'
                     f"rotate = [15.0, 30.0, 0.0]\ncolor = [{i * ID_STEP / 255!r}, 0.0, 0.0]\n")
    lines.append('[[object]]\nname = "mirror"\ngenerator = "sphere"\nparams = { radius = 0.2, subdivisions = 3 }\n'
                 "translate = [0.0, 1.1, 0.0]\nreflective = true\n")
    path = Path(folder) / "corpus_room.toml"
    path.write_text("\n".join(lines))
    return path
