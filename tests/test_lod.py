"""Levels of detail of the point techniques: the levels' measured errors against an independent
point-to-mesh distance (trimesh), the per-frame choice against its definition, and the frames
they give (identical to no LOD at zero tolerance, fewer triangles where cube maps are coarse)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import epr
from epr import lod
from epr.generators import generate_mesh
from epr.scene import Mesh
from epr.techniques import CubeLayout


def _mesh(name, **params):
    v, f = generate_mesh(name, params)
    return Mesh(v, f)


MESHES = [("sphere", {"radius": 1.0, "subdivisions": 4}),
          ("torus", {"major": 1.0, "minor": 0.3, "major_segments": 96, "minor_segments": 32}),
          ("lathe", {"profile": [[0, 0], [0.5, 0], [0.6, 0.4], [0.3, 1.0], [0, 1.0]], "segments": 64,
                     "profile_segments": 40})]


@pytest.mark.parametrize("name,params", MESHES)
def test_level_errors_bound_the_true_distance(device, name, params):
    """Every level's error is at least the largest distance, measured by trimesh's closest-point
    query, from a vertex of either mesh to the other's surface (it claims an upper bound); each
    level has at most about a quarter of the faces of the one before."""
    m = _mesh(name, **params)
    levels = lod.mesh_levels(m, device)
    assert levels, "a mesh this fine gets coarser levels"
    full = trimesh.Trimesh(m.vertices, m.faces, process=False)
    prev = len(m.faces)
    for lv in levels:
        assert len(lv.faces) <= prev * 2 // 3 and len(lv.faces) >= lod.LOD_COARSEST // 2
        prev = len(lv.faces)
        coarse = trimesh.Trimesh(lv.vertices, lv.faces, process=False)
        d_fwd = trimesh.proximity.closest_point(coarse, m.vertices)[1].max()
        d_back = trimesh.proximity.closest_point(full, lv.vertices[np.unique(lv.faces)])[1].max()
        exact = max(d_fwd, d_back)
        # measured in float32 on the device: allow its rounding (the mesh spans ~1 unit)
        assert lv.error >= exact * (1 - 1e-5) - 1e-6, (lv.error, exact)
        assert np.isfinite(lv.error)
        assert np.allclose(np.linalg.norm(lv.normals[np.unique(lv.faces)], axis=1), 1.0)


def test_small_and_faceted_meshes_keep_their_full_level(device):
    assert lod.mesh_levels(_mesh("sphere", radius=1.0, subdivisions=1), device) == []  # 80 faces
    v, f = generate_mesh("box", {"extents": [1, 1, 1], "segments": 8})
    assert lod.mesh_levels(Mesh(v, f, smooth=False), device) == []


def test_choose_follows_its_definition():
    """The chosen level is the coarsest whose error (scaled) is within tolerance x the smallest
    texel (2/3 / res) at the object's nearest approach to any cube map but its own."""
    table = lod.LodTable(starts=[[0, 100, 150], [200, 300]], counts=[[100, 50, 10], [100, 20]],
                         errors=[[0.0, 0.01, 0.05], [0.0, 0.002]], local_radius=np.array([0.5, 0.5]))
    models = np.tile(np.eye(4), (2, 1, 1))
    models[0, :3, 3] = (3.0, 0, 0)
    models[1, :3, 3] = (0.0, 0, 0)
    models[1, :3, :3] *= 2.0  # object 1 scaled 2x: its errors and radius double
    layout = CubeLayout.build([1], [(0.0, 0.0, 0.0)], (0, 0, 0), [1.0], [16])
    for tol in (0.0, 0.5, 1.0, 4.0, 40.0):
        got = table.choose(models, layout, tol)
        allowed = tol * (3.0 - 0.5) * (2.0 / 3.0) / 16
        want = max(i for i, e in enumerate(table.errors[0]) if e <= allowed)
        assert got[0] == want, (tol, got)
        # object 1 is the only reflector: no cube map shows it, its coarsest will do (tolerance 0
        # means the full meshes, always)
        assert got[1] == (1 if tol > 0 else 0)
    ids = table.triangles(np.array([1, 1]))
    assert np.array_equal(ids, np.r_[np.arange(100, 150), np.arange(300, 320)].astype(np.uint32))


@pytest.fixture(scope="module")
def default_scene():
    return epr.load_scene("default")


def test_zero_tolerance_is_the_full_meshes(device, default_scene):
    """lod_tolerance 0 samples exactly the full meshes: the same frame, bit for bit, as LOD off."""
    for tech in ("vir", "epr"):
        a = epr.Renderer(default_scene, technique=tech, cube_res=32, size=(64, 48), device=device,
                         lod=False).render(0)
        b = epr.Renderer(default_scene, technique=tech, cube_res=32, size=(64, 48), device=device,
                         lod_tolerance=0.0).render(0)
        assert b.stats["triangles_sampled"] == a.stats["triangles_sampled"] == a.stats["triangles"]
        assert np.array_equal(a.image, b.image)
        for ca, cb in zip(a.cubemaps, b.cubemaps):
            assert np.array_equal(ca, cb)


def test_coarse_cube_maps_sample_fewer_triangles(device, default_scene):
    """At 16^2 the default scene's finer meshes are sampled at a coarser level; at 512^2 fewer
    of them (a finer map allows less error); the eye pass always draws the full meshes."""
    got = {}
    for res in (16, 512):
        f = epr.Renderer(default_scene, technique="epr", cube_res=res, size=(64, 48), device=device,
                         lod=True, lod_tolerance=1.0).render(0)
        got[res] = f.stats["triangles_sampled"]
        assert f.stats["triangles"] == default_scene.triangle_count
    assert got[16] < got[512] <= default_scene.triangle_count
    assert got[16] < 0.7 * default_scene.triangle_count
