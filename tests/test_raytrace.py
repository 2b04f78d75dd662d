"""The Embree references (host/epr/raytrace.py): `raytrace` (exact one-bounce reflections with
epr's shading) and `ideal` (a ray per cube-map texel, through epr's composite).

- Diffuse pixels match epr's own eye pass and composite: on pixels whose 3x3 neighborhood shows one
  triangle in epr's eye pass (so both hit the same triangle), |raytrace - epr| <= DIFFUSE_TOL per
  channel (float64 shading vs float32; measured ~1e-5 mean on the breakfast room).
- A plane mirror in a room of differently colored walls lit by ambient light only: every mirror
  pixel is tint x the albedo of the wall the reflected ray reaches, found in closed form (ray-plane
  intersections written out here), away from the walls' edges.
- The ideal cube map equals MVR's rasterized one to MVR's own precision.
- Without embreex, asking for either is an InputError naming the extra (exit 2 on the command line).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
import trimesh

import epr
from embree_reference import embree_available

pytestmark = pytest.mark.skipif(not embree_available(), reason="embreex (the test extra) is not installed")

DIFFUSE_TOL = 1e-4      # per channel, linear, on diffuse pixels inside one triangle
MIRROR_TOL = 1e-5       # per channel: the closed-form mirror (ambient light: constant colors)
EDGE_MARGIN = 0.05      # closed form: skip reflected hits this close (scene units) to a wall's edge


def _interior(words):
    """Pixels whose 3x3 neighborhood is one triangle of the eye pass (not the border)."""
    tri = np.where(words == np.uint64(0xFFFFFFFFFFFFFFFF), -1, (words & np.uint64(0xFFFFFFFF)).astype(np.int64))
    ok = tri >= 0
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            ok[1:-1, 1:-1] &= tri[1 + dy:tri.shape[0] - 1 + dy, 1 + dx:tri.shape[1] - 1 + dx] == tri[1:-1, 1:-1]
    ok[0, :] = ok[-1, :] = ok[:, 0] = ok[:, -1] = False
    return ok, tri


def test_diffuse_pixels_match_epr(device, load_test_scene):
    scene = load_test_scene("room")
    size = (96, 72)
    ref = epr.Renderer(scene, "raytrace", device=device, size=size).render(1)
    f = epr.Renderer(scene, "mvr", 32, device=device, size=size).render(1)
    r = epr.Renderer(scene, "mvr", 32, device=device, size=size)
    ok, tri = _interior(f.eye_words)
    obj = r.geometry.tris_host[np.maximum(tri, 0), 3]
    diffuse = ok & ~np.array([o.reflective for o in scene.objects])[obj]
    assert diffuse.sum() > 0.5 * size[0] * size[1]
    err = np.abs(ref.image - f.image)[diffuse]
    assert err.max() <= DIFFUSE_TOL, err.max()
    # and the mirrors are mirror pixels in both
    assert ref.stats["reflective_pixels"] > 0


def _mirror_room():
    """A mirror floor (top at y = 0) in a box room whose six walls are separate objects of distinct
    colors, ambient light only; the camera looks down at the mirror."""
    b = epr.SceneBuilder(background=(0.0, 0.0, 0.0))
    half = 2.0
    walls = {"+x": (0.9, 0.1, 0.1), "-x": (0.1, 0.9, 0.1), "+y": (0.1, 0.1, 0.9), "-z": (0.9, 0.9, 0.1),
             "+z": (0.1, 0.9, 0.9)}
    for name, color in walls.items():
        axis = "xyz".index(name[1])
        sign = 1.0 if name[0] == "+" else -1.0
        ext = [2 * half + 0.2] * 3
        ext[axis] = 0.1
        t = [0.0, half, 0.0]
        t[axis] += sign * (half + 0.05)
        b.add(trimesh.creation.box(ext), name=name, color=color, smooth=False, translate=t)
    b.add(trimesh.creation.box((2 * half, 0.1, 2 * half)), name="mirror", color=(0.8, 0.9, 1.0), reflective=True,
          smooth=False, translate=(0.0, -0.05, 0.0))
    b.light(position=(0.0, 3.0, 0.0), ambient=1.0)
    b.camera(eye=(0.3, 1.2, 1.5), target=(-0.2, 0.0, -0.5), fov=60.0, resolution=(64, 48))
    return b.build(), walls, half


def test_plane_mirror_closed_form(device):
    """The walls are slabs: the reflected ray meets the slab face toward the room, in closed form."""
    scene, walls, half = _mirror_room()
    frame = epr.Renderer(scene, "raytrace", device=device).render(0)
    eye, target = np.array([0.3, 1.2, 1.5]), np.array([-0.2, 0.0, -0.5])
    # the camera's rays, written out: forward, right, up from eye/target; pixel centers
    f = target - eye
    f /= np.linalg.norm(f)
    rgt = np.cross(f, [0.0, 1.0, 0.0])
    rgt /= np.linalg.norm(rgt)
    up = np.cross(rgt, f)
    w, h = 64, 48
    ty = np.tan(np.radians(30.0))
    tx = ty * w / h
    checked = 0
    for y in range(h):
        for x in range(w):
            d = f + (2 * (x + 0.5) / w - 1) * tx * rgt - (2 * (y + 0.5) / h - 1) * ty * up
            d /= np.linalg.norm(d)
            if d[1] >= -1e-3:
                continue
            t = -eye[1] / d[1]
            p = eye + t * d
            if np.abs(p[[0, 2]]).max() > half - EDGE_MARGIN:
                continue  # not on the mirror, or too near its edge
            r = d * np.array([1.0, -1.0, 1.0])
            # the inner faces of the walls: x = +-half, y = 2 half, z = +-half
            cands = []
            for name in walls:
                axis = "xyz".index(name[1])
                plane = (2 * half) if name == "+y" else (half if name[0] == "+" else -half)
                if abs(r[axis]) > 1e-9:
                    s = (plane - p[axis]) / r[axis]
                    if s > 0:
                        cands.append((s, name))
            s, name = min(cands)
            q = p + s * r
            inside = [abs(q[a] - c) for a, c in ((0, 0.0), (1, half), (2, 0.0))]
            lim = [half, half, half]
            axis = "xyz".index(name[1])
            if any(inside[a] > lim[a] - EDGE_MARGIN for a in range(3) if a != axis):
                continue  # near another wall's edge
            want = np.array(walls[name]) * np.array([0.8, 0.9, 1.0])
            np.testing.assert_allclose(frame.image[y, x], want, atol=MIRROR_TOL)
            checked += 1
    assert checked > 300


def test_ideal_cube_maps_equal_mvr(device, load_test_scene):
    scene = load_test_scene("room")
    a = epr.Renderer(scene, "mvr", 32, device=device, size=(32, 24)).render(0)
    b = epr.Renderer(scene, "ideal", 32, device=device, size=(32, 24)).render(0)
    for ca, cb in zip(a.cubemaps, b.cubemaps):
        da, ra = epr.decode(ca)
        db, rb = epr.decode(cb)
        both = np.isfinite(da) & np.isfinite(db)
        assert (np.isfinite(da) == np.isfinite(db)).mean() >= 0.995
        rel = np.abs(da[both].astype(np.float64) - db[both]) / db[both]
        assert (rel <= 1e-3).mean() >= 0.99
        same_color = np.abs(ra[both].astype(int) - rb[both]).max(axis=-1) <= 2
        assert same_color.mean() >= 0.98


def test_missing_embree_is_an_input_error(device, load_test_scene, monkeypatch):
    for name in [m for m in sys.modules if m == "embreex" or m.startswith("embreex.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "embreex", None)  # import embreex... raises ImportError
    for tech in ("raytrace", "ideal"):
        with pytest.raises(epr.InputError, match="embreex"):
            epr.Renderer(load_test_scene("room"), tech, 16, device=device)


def test_cli_raytrace_writes_an_image(tmp_path):
    from epr.cli import main
    out = tmp_path / "rt.png"
    assert main(["render", "tests/scenes/room.toml", "-t", "raytrace", "--size", "32x24", "--out", str(out),
                 "--quiet"]) in (0, None)
    assert out.exists()
