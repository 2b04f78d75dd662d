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


def _table():
    return lod.LodTable(starts=[[0, 100, 150], [200, 300], [400]], counts=[[100, 50, 10], [100, 20], [8]],
                        errors=[[0.0, 0.01, 0.05], [0.0, 0.002], [0.0]], local_radius=np.array([0.5, 0.5, 0.5]))


def test_choose_follows_its_definition():
    """Per (object, cube map): the coarsest level whose error (scaled) is within tolerance x the
    smallest texel (2/3 / res) at the object's nearest approach to that map's center; -1 for the
    object's own map; with per_map off every map an object reaches takes the finest of them."""
    table = _table()
    models = np.tile(np.eye(4), (3, 1, 1))
    models[0, :3, 3] = (3.0, 0, 0)
    models[1, :3, 3] = (0.0, 0, 0)
    models[1, :3, :3] *= 2.0  # object 1 scaled 2x: its errors and radius double
    models[2, :3, 3] = (0.0, 20.0, 0)
    # cube maps of objects 1 (16^2, at the origin) and 2 (64^2, 20 units up)
    layout = CubeLayout.build([1, 2], [(0.0, 0.0, 0.0), (0.0, 20.0, 0.0)], (0, 0, 0), [1.0, 0.5], [16, 64])
    for tol in (0.0, 0.5, 1.0, 4.0, 40.0):
        got = table.choose(models, layout, tol)
        assert got.shape == (3, 2)
        assert got[1, 0] == -1 and got[2, 1] == -1  # never its own map
        for obj, k, dist, res in ((0, 0, 3.0 - 0.5, 16), (0, 1, np.hypot(3, 20) - 0.5, 64),
                                  (1, 1, 20.0 - 1.0, 64), (2, 0, 20.0 - 0.5, 16)):
            scale = 2.0 if obj == 1 else 1.0
            allowed = tol * dist * (2.0 / 3.0) / res
            want = max(i for i, e in enumerate(table.errors[obj]) if e * scale <= allowed) if tol > 0 else 0
            assert got[obj, k] == want, (tol, obj, k, got)
        one = table.choose(models, layout, tol, per_map=False)
        assert np.array_equal(one[0], [got[0].min()] * 2)  # the finest either map needs, for both
        assert one[1, 0] == -1 and one[1, 1] == got[1, 1]
    # a map switched off this frame takes no object
    off = CubeLayout.build([1, 2], [(0.0, 0.0, 0.0), (0.0, 20.0, 0.0)], (0, 0, 0), [1.0, 0.5], [16, 0])
    assert np.all(table.choose(models, off, 1.0)[:, 1] == -1)


def test_sampling_groups_and_their_triangles():
    """One group per distinct (object, level) in use, masking exactly the slots that chose it (32
    slots a word); the triangle list is each group's level, group after group."""
    choice = np.full((3, 40), -1)
    choice[0, [0, 5, 33]] = 1
    choice[0, [1, 39]] = 2
    choice[1, 2] = 0
    objects, levels, masks = lod.sampling_groups(choice)
    assert objects.tolist() == [0, 0, 1] and levels.tolist() == [1, 2, 0]  # object 2 reaches nothing
    assert masks.shape == (3, 2) and masks.dtype == np.uint32
    for g in range(3):
        bits = [k for k in range(40) if (int(masks[g, k // 32]) >> (k % 32)) & 1]
        assert bits == np.nonzero(choice[objects[g]] == levels[g])[0].tolist()
    ids, groups = _table().triangles(objects, levels)
    assert np.array_equal(ids, np.r_[np.arange(100, 150), np.arange(150, 160), np.arange(200, 300)].astype(np.uint32))
    assert np.array_equal(groups, np.repeat([0, 1, 2], [50, 10, 100]))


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
        # every full mesh (here each object can land in some cube map: there are two reflectors)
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


def test_stats_report_each_objects_levels_and_choices(device, default_scene):
    """frame.stats["lod"]: per object with coarser levels, each level's faces and measured error
    (scene units), and which level each cube map it lands in sampled, as LodTable.choose says."""
    r = epr.Renderer(default_scene, technique="epr", cube_res=16, size=(64, 48), device=device, lod=True,
                     lod_tolerance=1.0)
    f = r.render(0)
    report = f.stats["lod"]
    assert report, "the default scene has meshes with coarser levels"
    g = r.geometry
    names = [o.name for o in default_scene.objects]
    choice = r.technique.lod_choice
    for name, entry in report.items():
        i = names.index(name)
        assert entry["faces"] == g.lod.counts[i] and entry["faces"][0] == len(default_scene.objects[i].mesh.faces)
        assert entry["error"][0] == 0.0 and all(e > 0 for e in entry["error"][1:])
        for refl, level in entry["maps"].items():
            k = [names[j] for j in default_scene.reflectors].index(refl)  # slots: the scene's reflector order
            assert level == choice[i, k] and 0 <= level < len(entry["faces"])
        assert name not in entry["maps"]  # never its own map
    assert any(level > 0 for e in report.values() for level in e["maps"].values())


def test_level_caches_follow_a_deformed_object(device, default_scene):
    """What a renderer keeps of the levels from frame to frame (the padded error table, the lod
    report, the groups' radii) follows a deformed object and its return to rest: every frame's
    report, choice and image bits equal a fresh renderer's of the same frame, and a frame's report
    is its own (changing it changes no other frame's)."""
    def fresh():
        return epr.Renderer(default_scene, technique="epr", cube_res=16, size=(64, 48), device=device, lod=True,
                            lod_tolerance=1.0)
    kept = fresh()
    names = [o.name for o in default_scene.objects]
    rest = kept.render(0).stats["lod"]
    name = next(n for n, e in rest.items() if len(e["faces"]) > 1)  # an object with coarser levels
    mesh = default_scene.objects[names.index(name)].mesh
    frames = [{}, {name: 1.1 * mesh.vertices}, {name: 1.1 * mesh.vertices}, {}, {}]
    got = []
    for i, vertices in enumerate(frames):
        cam, poses = default_scene.frame_input(i)
        a = kept.render(camera=cam, poses=poses, vertices=vertices)
        b = fresh().render(camera=cam, poses=poses, vertices=vertices)
        assert a.stats["lod"] == b.stats["lod"], f"frame {i}"
        np.testing.assert_array_equal(a.image.view(np.uint32), b.image.view(np.uint32))
        got.append(a)
    assert name not in got[1].stats["lod"] and name in got[3].stats["lod"]  # deformed: its full mesh only
    before = got[4].stats["lod"][name]["maps"].copy()
    got[3].stats["lod"][name]["maps"].clear()
    got[3].stats["lod"][name]["faces"].append(-1)
    assert got[4].stats["lod"][name]["maps"] == before and -1 not in got[4].stats["lod"][name]["faces"]
