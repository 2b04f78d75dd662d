"""The seamless bilinear lookup (`lookup_filter="bilinear"`, composite.cl's cube_footprint) against
a float64 port of GL's seamless cube-map filter on a hand-made cube map.

The map: 4x4 texels a face, each a random RGBA8 color, 15% of them empty (the filter blends the
non-empty ones, renormalized). A mirror sphere inside a box sees every direction, so at this
resolution many footprints straddle an edge (a texel past the face's edge is the neighbour face's
texel beside it) or a corner (three texels, the missing fourth their mean). The port finds a
texel past an edge by folding its center over the edge onto the neighbour face in 3D and taking
the texel whose center on the cube is nearest (no index arithmetic shared with the kernel); it
filters about the direction the kernel's lookups kept (`EyeStage.read_lookup_dirs`), so the check
is the filter's, not the reflection's (test_lookup_distance.py checks those).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import epr
import epr.raytrace
from poison import check_unmarked_texels_are_unread
from reference import gl_face_point, gl_select

RES = 4
COLOR_TOL = 2e-5  # float32 weights and sums of colors in [0, 1]


def _scene():
    b = epr.SceneBuilder(background=(0.0, 0.0, 0.0))
    b.add(trimesh.creation.icosphere(subdivisions=3, radius=0.5), name="ball", reflective=True,
          color=(1.0, 1.0, 1.0), translate=(0.0, 1.0, 0.0))
    box = trimesh.creation.box((4.0, 4.0, 5.0))
    box.invert()
    b.add(box, name="room", color=(0.6, 0.5, 0.4), smooth=False, translate=(0.0, 1.0, 0.5))
    b.light(position=(0.5, 2.5, 1.0), ambient=0.3)
    b.camera(eye=(0.4, 1.3, 2.0), target=(0.0, 1.0, 0.0), fov=50.0, resolution=(96, 72))
    return b.build()


def _handmade(rng):
    rgb = rng.integers(0, 256, (6 * RES * RES, 3)).astype(np.uint64)
    color = rgb[:, 0] | (rgb[:, 1] << np.uint64(8)) | (rgb[:, 2] << np.uint64(16)) | np.uint64(255 << 24)
    words = (np.uint64(np.float32(1.0).view(np.uint32)) << np.uint64(32)) | color
    words[rng.random(len(words)) < 0.15] = np.uint64(0xFFFFFFFFFFFFFFFF)
    return words


def _texel_color(word):
    return None if word == 0xFFFFFFFFFFFFFFFF else np.array([(int(word) >> s) & 0xFF for s in (0, 8, 16)]) / 255.0


def _port(d, words, centers):
    """GL seamless bilinear of direction d, float64: (color or None where all empty, texels read,
    whether the footprint crossed an edge, whether it had a corner)."""
    face, s, t = (a[0] for a in gl_select(np.asarray(d, np.float64)[None]))
    u, v = s * RES - 0.5, t * RES - 0.5
    i0, j0 = int(np.floor(u)), int(np.floor(v))
    au, av = u - i0, v - j0
    taps, crossed, corner = [], False, False
    for di, dj, w in ((0, 0, (1 - au) * (1 - av)), (1, 0, au * (1 - av)), (0, 1, (1 - au) * av), (1, 1, au * av)):
        i, j = i0 + di, j0 + dj
        out_i, out_j = not 0 <= i < RES, not 0 <= j < RES
        if out_i and out_j:
            corner = True
            taps.append((None, w))
            continue
        sc, tc = (2.0 * i + 1.0) / RES - 1.0, (2.0 * j + 1.0) / RES - 1.0
        if out_i or out_j:  # fold the center over the edge: past it by e, so e inside the neighbour face
            crossed = True
            axis = gl_face_point(face, 0.0, 0.0)
            if out_i:
                p = gl_face_point(face, np.sign(sc), tc) - (abs(sc) - 1.0) * axis
            else:
                p = gl_face_point(face, sc, np.sign(tc)) - (abs(tc) - 1.0) * axis
        else:
            p = gl_face_point(face, sc, tc)
        taps.append((int(np.argmin(np.linalg.norm(centers - p, axis=1))), w))
    if corner:
        missing = next(w for k, w in taps if k is None)
        taps = [(k, w + missing / 3.0) for k, w in taps if k is not None]
    got = [(_texel_color(words[k]), w) for k, w in taps]
    total = sum(w for c, w in got if c is not None)
    color = None if total <= 0 else sum(w * c for c, w in got if c is not None) / total
    return color, [k for k, _ in taps], crossed, corner


def test_bilinear_matches_seamless_port(device, monkeypatch):
    words = _handmade(np.random.default_rng(7))
    monkeypatch.setattr(epr.raytrace, "ideal_cubemap", lambda geo, center, skip, res: words.reshape(6, res, res))
    scene = _scene()
    r = epr.Renderer(scene, "ideal", RES, device=device, lookup_filter="bilinear")
    image = r.render(0).image
    look, dirs = r.eye.read_lookups(), r.eye.read_lookup_dirs()
    nearest = epr.Renderer(scene, "ideal", RES, device=device).render(0).image
    centers = np.stack([gl_face_point(f, *np.meshgrid((2.0 * np.arange(RES) + 1.0) / RES - 1.0,
                                                      (2.0 * np.arange(RES) + 1.0) / RES - 1.0, indexing="xy"))
                        for f in range(6)]).reshape(-1, 3)  # [face][row][col] as the atlas
    bg = np.asarray(scene.background, np.float64)[:3]
    crossed = corners = differs = 0
    pixels = np.argwhere(look != 0xFFFFFFFF)
    assert len(pixels) > 300
    for y, x in pixels:
        color, _, c, k = _port(dirs[y, x], words, centers)
        crossed += c
        corners += k
        want = bg if color is None else color
        np.testing.assert_allclose(image[y, x], want, atol=COLOR_TOL, err_msg=f"pixel {(y, x)}")
        differs += not np.allclose(nearest[y, x], want, atol=COLOR_TOL)
    assert crossed > 0.2 * len(pixels) and corners > 10, (crossed, corners)
    assert differs > 0.8 * len(pixels)  # nearest texels do not pass this


@pytest.mark.parametrize("lookup", ["nearest", "distance"])
def test_read_mask_marks_the_footprints(device, load_test_scene, lookup):
    """EPR with the read mask and the bilinear filter draws only marked texels, yet gives the image
    bits of whole cube maps; poisoning the unmarked texels changes nothing, poisoning all does."""
    scene = load_test_scene("room")
    kw = dict(device=device, size=(64, 48), lookup=lookup, lookup_filter="bilinear")
    r = epr.Renderer(scene, "epr", 8, read_mask=True, **kw)
    cam = epr.Camera(*scene.eye(1), fov=scene.camera.fov)
    frame = r.render(1, camera=cam, whole_cubemaps=False)
    whole = epr.Renderer(scene, "epr", 8, **kw).render(1)
    np.testing.assert_array_equal(frame.image.view(np.uint32), whole.image.view(np.uint32))
    check_unmarked_texels_are_unread(device, r, frame, scene.background, min_unread=0.1)


def test_unknown_filter_is_an_input_error():
    from epr.config import RenderConfig
    from epr.errors import InputError
    with pytest.raises(InputError, match="--lookup-filter"):
        RenderConfig(lookup_filter="trilinear").validated()
