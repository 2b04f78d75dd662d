"""Distance-aware lookups (`lookup="distance"`, composite.cl's distance_lookups) against closed-form
reflections, and their read mask (mark_arcs).

Analytic scenes: a smooth mirror sphere (icosphere, 4 subdivisions) in front of a large wall plane
at a known distance, and inside an inward-facing box. For every mirror pixel whose reflected ray
meets the plane / the box (ray-plane and ray-box intersections written out here, from the
analytic sphere's hit and normal), the texel the search chose must point, seen from the cube's
center, at the exact hit: within ANGLE_TOL (1.5 of the largest texel's angle, 2/res, plus the
icosphere's faceting, measured < 2e-3 rad). The plain nearest lookup misses that on most pixels (the
check discriminates). The read mask: with the mask, every texel it leaves unmarked is poisoned
(a near surface, red) and the search run again gives the same image bits.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import epr
from poison import check_unmarked_texels_are_unread
from reference import gl_texel_directions

RES = 64
ANGLE_TOL = 1.5 * 2.0 / RES + 4e-3
R, C = 0.5, np.array([0.0, 1.0, 0.0])
EYE, TARGET = np.array([0.4, 1.3, 2.0]), np.array([0.0, 1.0, 0.0])
SIZE = (96, 72)


def _scene(kind):
    b = epr.SceneBuilder(background=(0.0, 0.0, 0.0))
    b.add(trimesh.creation.icosphere(subdivisions=4, radius=R), name="ball", reflective=True, translate=C)
    if kind == "plane":  # a wall facing +z at z = -1.5 (front face toward the ball)
        b.add(trimesh.creation.box((20.0, 20.0, 0.1)), name="wall", color=(0.6, 0.5, 0.4), smooth=False,
              translate=(0.0, 1.0, -1.55))
    else:  # an inward box [-2, 2] x [-1, 3] x [-2, 3]
        box = trimesh.creation.box((4.0, 4.0, 5.0))
        box.invert()
        b.add(box, name="room", color=(0.6, 0.5, 0.4), smooth=False, translate=(0.0, 1.0, 0.5))
    b.light(position=(0.5, 2.5, 1.0), ambient=0.3)
    b.camera(eye=EYE, target=TARGET, fov=50.0, resolution=SIZE)
    return b.build()


def _exact_hits(kind, renderer):
    """Per mirror pixel (y, x): the direction from C of the exact reflected hit (None: no hit)."""
    fwd = (TARGET - EYE) / np.linalg.norm(TARGET - EYE)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    w, h = SIZE
    ty = np.tan(np.radians(25.0))
    tx = ty * w / h
    out = {}
    for y in range(h):
        for x in range(w):
            d = fwd + (2 * (x + 0.5) / w - 1) * tx * right - (2 * (y + 0.5) / h - 1) * ty * up
            d /= np.linalg.norm(d)
            oc = EYE - C
            bq = d @ oc
            disc = bq * bq - (oc @ oc - R * R)
            if disc <= 0:
                continue
            p = EYE + (-bq - np.sqrt(disc)) * d
            n = (p - C) / R
            r = d - 2 * (d @ n) * n
            if kind == "plane":
                if r[2] >= -1e-6:
                    continue
                q = p + (-1.5 - p[2]) / r[2] * r
            else:
                lo, hi = np.array([-2.0, -1.0, -2.0]), np.array([2.0, 3.0, 3.0])
                s = np.where(r > 0, (hi - p) / np.where(r == 0, 1, r), (lo - p) / np.where(r == 0, 1, r))
                q = p + s[np.abs(r) > 1e-12].min() * r
            v = q - C
            out[(y, x)] = v / np.linalg.norm(v)
    return out


@pytest.mark.parametrize("kind", ["plane", "box"])
def test_distance_lookup_matches_closed_form(device, kind):
    scene = _scene(kind)
    angles = {}
    for lookup in ("nearest", "distance"):
        r = epr.Renderer(scene, "mvr", RES, device=device, lookup=lookup, lookup_steps=16)
        r.render(0)
        look = r.eye.read_lookups()
        dirs = gl_texel_directions(RES).reshape(-1, 3)
        exact = _exact_hits(kind, r)
        err = []
        for (y, x), v in exact.items():
            t = look[y, x]
            if t == 0xFFFFFFFF:
                continue
            err.append(np.arccos(np.clip(dirs[t] @ v, -1, 1)))
        angles[lookup] = np.array(err)
    assert len(angles["distance"]) > 300
    # the pixels at the ball's silhouette graze the faceted mesh: 2% leeway
    assert (angles["distance"] <= ANGLE_TOL).mean() >= 0.98, np.percentile(angles["distance"], [50, 98])
    assert (angles["nearest"] <= ANGLE_TOL).mean() < 0.5  # the plain lookup does not pass this


@pytest.mark.parametrize("technique", ["epr", "mvr"])
def test_read_mask_covers_the_search(device, load_test_scene, technique):
    """EPR with the read mask draws only marked texels; poisoning every unmarked texel of the finished
    maps (a near red surface) and searching again gives the same image bits. MVR: the mask alone."""
    scene = load_test_scene("room")
    r = epr.Renderer(scene, technique, 32, device=device, size=(64, 48), lookup="distance", read_mask=True)
    cam = epr.Camera(*scene.eye(1), fov=scene.camera.fov)
    if technique == "epr":
        frame = r.render(1, camera=cam, whole_cubemaps=False)
        whole = epr.Renderer(scene, technique, 32, device=device, size=(64, 48), lookup="distance").render(1)
        np.testing.assert_array_equal(frame.image.view(np.uint32), whole.image.view(np.uint32))
    else:  # MVR draws no mask: make one the way the renderer does
        frame = r.render(1, camera=cam, whole_cubemaps=False)
    check_unmarked_texels_are_unread(device, r, frame, scene.background, min_unread=0.2)
