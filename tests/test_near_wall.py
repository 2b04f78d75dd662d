"""A mirror 1e-4 of the scene's size from a wall (its cube map's center 6e-4 from the wall of a
4 x 3 x 4 room, the eye about 2 units away), every technique against the float64 ray cast
(tests/reference.py): no holes (VIR's wall triangles need ~1e11 points each: they are
rasterized instead, never sampled coarser), and distances within each technique's stated bound
(docs/design.md, "Precision")."""

from __future__ import annotations

import numpy as np
import pytest

import epr
import reference as R

GAP = 6e-4
RES = 64
SCENE = f"""
[camera]
resolution = [64, 48]
[camera.orbit]
center = [0.0, 1.0, 0.0]
radius = 1.7
height = 1.4
[[object]]
name = "room"
generator = "room"
params = {{ extents = [4.0, 3.0, 4.0], segments = 2 }}
translate = [0.0, 1.5, 0.0]
smooth = false
[[object]]
name = "mirror"
generator = "sphere"
params = {{ radius = 3e-4, subdivisions = 2 }}
translate = [{2.0 - GAP!r}, 1.0, 0.3]
reflective = true
"""


@pytest.fixture(scope="module")
def near_wall(tmp_path_factory):
    path = tmp_path_factory.mktemp("near_wall") / "near_wall.toml"
    path.write_text(SCENE)
    scene = epr.load_scene(path)
    return scene, R.reference_cubemap(scene, 0, 1, RES)


@pytest.mark.parametrize("technique", ["mvr", "vir", "epr"])
def test_mirror_next_to_a_wall(device, near_wall, technique):
    scene, ref = near_wall
    frame = epr.Renderer(scene, technique=technique, cube_res=RES, adaptive=False, device=device).render(0)
    dist, _ = epr.decode(frame.cubemaps[0])
    dist = dist.astype(np.float64)
    hit, rh = np.isfinite(dist), ref.front_hit
    assert rh.mean() > 0.99  # a closed room: every texel sees a wall
    assert int((rh & ~hit).sum()) == 0, "holes"
    assert not (hit & ~rh).any()
    rel = np.abs(dist[rh] - ref.front_dist[rh]) / ref.front_dist[rh]
    near = ref.front_dist[rh] < 10 * GAP  # the wall beside the mirror
    assert near.sum() > 0.2 * rh.sum()
    if technique == "epr":
        # footprints' texel-center rays: the plane's float32 offset about the center
        assert rel.max() <= 1e-4, rel.max()
    else:
        # MVR's rasterizer (VIR's over-the-cap wall triangles too): the snapping bound at each
        # texel's incidence, on >= 99.5% of texels
        tol = R.distance_tolerance(ref, RES)[rh]
        assert (rel <= tol).mean() >= 0.995, (rel > tol).mean()
        assert (rel[near] <= tol[near]).mean() >= 0.995
    if technique == "vir":
        assert frame.stats["capped_triangles"] > 0  # the wall's triangles beside the mirror
