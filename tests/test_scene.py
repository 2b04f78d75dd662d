"""Tests of the scene format (epr.scene) and the procedural meshes (epr.generators)."""

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from epr.errors import InputError
from epr.generators import MESH_GENERATORS, generate_mesh, signed_volume
from epr.scene import Scene, load_scene, rotation_xyz

SMALL = {"size": 0.01}


def small_breakfast(**gen):
    return load_scene("breakfast", generator={**SMALL, **gen}, camera={"resolution": [64, 48]})


# ---- loading the shipped scenes ------------------------------------------------------------


def test_default_scene_loads():
    s = load_scene()
    assert isinstance(s, Scene)
    assert s.source.endswith("default.toml")
    assert 10_000 <= s.triangle_count <= 30_000
    assert s.camera.resolution == (320, 240) and s.camera.fov == 60.0
    assert s.animation.frames == 24 and s.animation.spin == 1.0 and s.animation.orbit == 1.0
    assert len(s.reflectors) == 2
    assert s.reflectors == [i for i, o in enumerate(s.objects) if o.reflective]
    assert load_scene("default").triangle_count == s.triangle_count


def test_default_reflectors_inside_room():
    s = load_scene()
    room = next(p for p in s.posed(0) if p.name == "room")
    lo, hi = room.vertices.min(0), room.vertices.max(0)
    for p in s.posed(5):
        assert np.all(p.vertices >= lo - 1e-9) and np.all(p.vertices <= hi + 1e-9), p.name
        eye, _ = s.eye(5)
        assert np.all(eye > lo) and np.all(eye < hi)


@pytest.mark.parametrize("n", [0, 1, 5, 20])
def test_breakfast_reflector_counts(n):
    s = small_breakfast(reflectors=n)
    assert len(s.reflectors) == n
    assert s.reflectors == list(range(len(s.objects) - n, len(s.objects)))
    diffuse = sum(o.mesh.triangle_count for o in s.objects if not o.reflective)
    assert 10_000 <= diffuse <= 20_000  # ~15K at size 0.01
    for i in s.reflectors:
        assert 250 <= s.objects[i].mesh.triangle_count <= 700  # ~450 at size 0.01


def test_breakfast_shipped_settings():
    s = load_scene("breakfast", generator={"size": 0.01})
    assert s.camera.resolution == (1024, 576) and s.camera.fov == 60.0
    assert s.animation.spin == 2.0 and s.animation.orbit == 2.0
    assert len(s.reflectors) == 20


def test_breakfast_deterministic_and_seeded():
    a, b = small_breakfast(reflectors=5, seed=3), small_breakfast(reflectors=5, seed=3)
    c = small_breakfast(reflectors=5, seed=4)
    pa, pb, pc = a.posed(2), b.posed(2), c.posed(2)
    assert [p.name for p in pa] == [p.name for p in pb]
    for x, y in zip(pa, pb):
        np.testing.assert_array_equal(x.vertices, y.vertices)
        np.testing.assert_array_equal(x.faces, y.faces)
    differs = any(x.vertices.shape != z.vertices.shape or not np.array_equal(x.vertices, z.vertices)
                  for x, z in zip(pa, pc))
    assert differs


def test_breakfast_reflector_prefix():
    few, many = small_breakfast(reflectors=3), small_breakfast(reflectors=7)
    for i, j in zip(few.reflectors, many.reflectors):
        np.testing.assert_array_equal(few.objects[i].translate, many.objects[j].translate)


def test_breakfast_reflectors_do_not_overlap_and_mix_shapes():
    s = small_breakfast(reflectors=64)
    posed = [p for p in s.posed(7) if p.reflective]
    c = np.array([p.center for p in posed])
    r = np.array([p.radius for p in posed])
    d = np.linalg.norm(c[:, None] - c[None], axis=2)
    np.fill_diagonal(d, np.inf)
    assert np.all(d >= r[:, None] + r[None])
    # Above the table top (y = 0.75) and below the ceiling (y = 3).
    assert np.all(c[:, 1] - r > 0.75) and np.all(c[:, 1] + r < 2.4)
    # Dishes on the table stay below the reflectors.
    table_things = [p for p in s.posed(0) if not p.reflective and p.vertices[:, 1].min() > 0.7
                    and p.vertices[:, 1].max() < 1.5 and np.all(np.abs(p.center[[0, 2]]) < 1.2)]
    assert len(table_things) > 10
    top = max(p.vertices[:, 1].max() for p in table_things)
    assert np.all(c[:, 1] - r > top)
    generators = {s.objects[i].name for i in s.reflectors}
    assert len(generators) == 64
    kinds = {o.mesh.triangle_count for o in (s.objects[i] for i in s.reflectors)}
    assert len(kinds) >= 3  # a mix of shapes, not one repeated mesh


def test_breakfast_layout():
    s = small_breakfast(reflectors=2)
    names = {o.name: o for o in s.objects}
    room = names["room"]
    v = room.mesh.vertices + room.translate
    np.testing.assert_allclose(v.max(0) - v.min(0), [8, 3, 6])
    top = next(p for p in s.posed(0) if p.name == "table_top")
    assert abs(top.vertices[:, 1].max() - 0.75) < 1e-9
    assert not names["table_top"].smooth and not names["room"].smooth
    assert names["fruit0"].smooth and names["plate0"].smooth
    assert any(k.startswith("chair") for k in names)


# ---- overrides -----------------------------------------------------------------------------


def test_overrides_deep_merge():
    s = load_scene("breakfast", generator={"reflectors": 5, "size": 0.02},
                   camera={"resolution": [64, 48]}, animation={"frames": 4})
    assert s.camera.resolution == (64, 48)
    assert s.camera.fov == 60.0  # untouched keys of the same table survive
    assert s.camera.orbit.radius == 2.6
    assert s.animation.frames == 4 and s.animation.spin == 2.0
    assert len(s.reflectors) == 5


def test_overrides_are_validated():
    with pytest.raises(InputError, match=r"breakfast\.toml.*camera\.fov"):
        load_scene("breakfast", generator=SMALL, camera={"fov": 180})
    with pytest.raises(InputError, match=r"generator\.reflectors"):
        load_scene("breakfast", generator={"reflectors": 65, "size": 0.01})
    with pytest.raises(InputError, match=r"unknown key generator\.colour"):
        load_scene("breakfast", generator={"colour": 1})


# ---- poses ---------------------------------------------------------------------------------


def test_posed_matches_model_matrices():
    s = load_scene()
    frame = 5
    mats = s.model_matrices(frame)
    assert mats.shape == (len(s.objects), 4, 4) and mats.dtype == np.float64
    for o, m, p in zip(s.objects, mats, s.posed(frame)):
        h = np.c_[o.mesh.vertices, np.ones(len(o.mesh.vertices))]
        np.testing.assert_allclose(p.vertices, (h @ m.T)[:, :3], atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(p.normals, axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(p.center, m[:3, 3])
        dist = np.linalg.norm(p.vertices - p.center, axis=1)
        assert dist.max() <= p.radius * (1 + 1e-12)
        assert p.reflective == o.reflective


def test_spin_only_reflectors_and_about_own_axis():
    s = load_scene()
    assert s.spin_deg(6) == pytest.approx(360.0 * 1.0 * 6 / 24)
    m0, m6 = s.model_matrices(0), s.model_matrices(6)
    for i, o in enumerate(s.objects):
        np.testing.assert_allclose(m0[i][:3, 3], m6[i][:3, 3])  # spin keeps the center
        if o.reflective:
            expected = rotation_xyz((0, 90.0, 0)) @ m0[i][:3, :3]
            np.testing.assert_allclose(m6[i][:3, :3], expected, atol=1e-12)
        else:
            np.testing.assert_array_equal(m0[i], m6[i])


def test_model_matrix_order():
    s = load_scene()
    o = s.objects[s.reflectors[1]]
    m = o.model_matrix(30.0)
    r = rotation_xyz((0, 30, 0)) @ rotation_xyz(o.rotate) @ np.diag(o.scale)
    np.testing.assert_allclose(m[:3, :3], r)
    # Euler XYZ: X first, then Y, then Z.
    rx = rotation_xyz((90, 0, 0))
    np.testing.assert_allclose(rx @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    rxy = rotation_xyz((90, 90, 0))
    np.testing.assert_allclose(rxy @ [0, 1, 0], [1, 0, 0], atol=1e-12)


def test_eye_orbit():
    s = load_scene()
    o = s.camera.orbit
    pos, target = s.eye(0)
    np.testing.assert_allclose(pos, [o.center[0], o.height, o.center[2] + o.radius])
    np.testing.assert_allclose(target, o.target)
    pos6, _ = s.eye(6)  # a quarter turn: angle 90 puts the eye at +x
    np.testing.assert_allclose(pos6, [o.center[0] + o.radius, o.height, o.center[2]], atol=1e-12)
    assert pos.dtype == np.float64


def write(tmp_path, text, name="scene.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_centering_far_from_origin(tmp_path):
    far = np.array([1e6, -2e5, 3e6])
    tri = trimesh.creation.box(extents=[1, 2, 3])
    tri.apply_translation(far)
    tri.export(tmp_path / "far.ply")
    p = write(tmp_path, '[[object]]\nmesh = "far.ply"\ntranslate = [1.0, 2.0, 3.0]\n'
                        'rotate = [0.0, 90.0, 0.0]\nscale = 2.0\nsmooth = false\n')
    s = load_scene(p)
    o = s.objects[0]
    np.testing.assert_allclose(o.mesh.vertices.min(0), [-0.5, -1, -1.5])
    np.testing.assert_allclose(o.mesh.vertices.max(0), [0.5, 1, 1.5])
    np.testing.assert_allclose(o.mesh.center_offset, far)
    assert o.mesh.bounding_radius == pytest.approx(math.sqrt(0.25 + 1 + 2.25))
    # World positions are as if the uncentered mesh had been transformed directly.
    world = (rotation_xyz((0, 90, 0)) @ (2.0 * np.asarray(tri.vertices)).T).T + [1, 2, 3]
    posed = np.unique(np.round(s.posed(0)[0].vertices, 6), axis=0)
    np.testing.assert_allclose(posed, np.unique(np.round(world, 6), axis=0), rtol=0, atol=1e-6)


def test_flat_and_smooth_normals(tmp_path):
    p = write(tmp_path, '[[object]]\ngenerator = "box"\nsmooth = false\n'
                        '[[object]]\ngenerator = "sphere"\nparams = { radius = 2.0 }\n')
    s = load_scene(p)
    box, ball = s.objects
    assert len(box.mesh.vertices) == 36
    fn = np.cross(*(box.mesh.vertices[box.mesh.faces[:, k]] - box.mesh.vertices[box.mesh.faces[:, 0]]
                    for k in (1, 2)))
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    np.testing.assert_allclose(box.mesh.normals[box.mesh.faces[:, 0]], fn, atol=1e-12)
    # Smooth sphere normals point away from the center.
    v = ball.mesh.vertices
    np.testing.assert_allclose(ball.mesh.normals, v / np.linalg.norm(v, axis=1, keepdims=True),
                               atol=0.02)


def test_mirror_scale_keeps_winding(tmp_path):
    p = write(tmp_path, '[[object]]\ngenerator = "sphere"\nscale = [-1.0, 1.0, 1.0]\n')
    posed = load_scene(p).posed(0)[0]
    assert signed_volume(posed.vertices, posed.faces) > 0
    np.testing.assert_allclose(np.einsum("ij,ij->i", posed.normals, posed.vertices) > 0, True)


def test_mesh_cache_and_formats(tmp_path):
    for ext in ("obj", "ply", "stl", "glb"):
        trimesh.creation.icosphere(subdivisions=1).export(tmp_path / f"ball.{ext}")
    body = "".join(f'[[object]]\nname = "b{ext}"\nmesh = "ball.{ext}"\n'
                   for ext in ("obj", "ply", "stl", "glb", "obj"))
    body = body.replace('name = "bobj"', 'name = "bobj2"', 1)
    s = load_scene(write(tmp_path, body))
    assert [o.mesh.triangle_count for o in s.objects] == [80] * 5
    assert s.objects[0].mesh is s.objects[4].mesh


# ---- generators ----------------------------------------------------------------------------

CLOSED = {
    "box": {"extents": [1.0, 2.0, 0.5]},
    "sphere": {"radius": 0.7, "subdivisions": 2},
    "torus": {"major": 1.0, "minor": 0.3, "major_segments": 20, "minor_segments": 9},
    "twisted_torus": {"major": 1.0, "minor": [0.3, 0.1], "twists": 3},
    "cylinder": {"radius": 0.4, "height": 1.5, "segments": 17},
    "superquadric": {"radii": [1.0, 0.5, 0.7], "exponents": [0.4, 1.6], "segments": [24, 12]},
    "lathe": {"profile": [[0.0, 0.0], [0.5, 0.0], [0.3, 0.5], [0.6, 1.0], [0.0, 1.2]],
              "segments": 20, "profile_segments": 12, "lobes": 4, "lobe_amplitude": 0.2,
              "twist": 120.0},
    "knot": {"p": 2, "q": 3, "segments": [120, 10]},
}
EXTRA_CLOSED = [
    ("lathe", {"profile": [[0.5, 1.0], [0.5, 0.0]]}),  # open ends get caps; downward profile
    ("lathe", {"profile": [[0.0, 0.2], [0.3, 0.1], [0.0, 0.0]]}),  # profile going down
    ("knot", {"p": 3, "q": 2, "major": 1.0, "minor": 0.3, "tube": 0.1}),
    ("knot", {"p": 1, "q": 0}),
    ("superquadric", {"exponents": [1.0, 1.0], "segments": 3}),
]


@pytest.mark.parametrize("name,params", list(CLOSED.items()) + EXTRA_CLOSED)
def test_generator_closed_outward(name, params):
    v, f = generate_mesh(name, params, "test")
    assert v.dtype == np.float64 and f.dtype == np.int32 and f.shape[1] == 3
    assert signed_volume(v, f) > 0
    m = trimesh.Trimesh(v, f, process=True)  # merges duplicate seam vertices, if any
    assert m.is_watertight and m.is_winding_consistent
    assert m.volume > 0
    # Each face normal points away from the mesh's centroid more often than not (convex-ish).
    if name in ("box", "sphere", "cylinder", "superquadric"):
        fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        assert np.all(np.einsum("ij,ij->i", fn, v[f].mean(1)) > 0)


def test_every_generator_is_tested():
    assert set(MESH_GENERATORS) == set(CLOSED) | {"room", "plane", "quad"}


def test_room_faces_inward():
    v, f = generate_mesh("room", {"extents": [8.0, 3.0, 6.0]}, "test")
    assert signed_volume(v, f) == pytest.approx(-144.0)
    assert trimesh.Trimesh(v, f).is_watertight


@pytest.mark.parametrize("name", ["plane", "quad"])
def test_plane_faces_up(name):
    v, f = generate_mesh(name, {"extents": [2.0, 3.0], "segments": 3}, "test")
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert len(f) == 18 and np.all(fn[:, 1] > 0) and np.allclose(fn[:, [0, 2]], 0)
    assert np.allclose(np.abs(fn[:, 1]).sum() / 2, 6.0)


@pytest.mark.parametrize("name,params,problem", [
    ("blob", {}, "unknown mesh generator"),
    ("box", {"extent": [1, 1, 1]}, "unknown key params.extent"),
    ("box", {"extents": [1, 0, 1]}, "params.extents"),
    ("sphere", {"subdivisions": 9}, "params.subdivisions"),
    ("sphere", {"subdivisions": 2.0}, "params.subdivisions must be an integer"),
    ("torus", {"major": 1.0, "minor": 2.0}, "minor must be smaller"),
    ("knot", {"p": 2, "q": 4}, "coprime"),
    ("lathe", {}, "params.profile is required"),
    ("lathe", {"profile": [[0.0, 0.0], [0.0, 1.0]]}, "encloses no surface"),
    ("lathe", {"profile": [[0.0, 0.0], [-1.0, 1.0], [0.0, 2.0]]}, "radii"),
    ("superquadric", {"segments": [10]}, "params.segments"),
    ("plane", {"extents": [1.0, 1.0], "segments": 2000000}, "params.segments"),
    ("torus", {"major_segments": 10000, "minor_segments": 10000}, "more than"),
])
def test_generator_bad_params(name, params, problem):
    with pytest.raises(InputError) as e:
        generate_mesh(name, params, "my.toml")
    assert str(e.value).startswith("my.toml: ") and problem in str(e.value)


# ---- bad input -----------------------------------------------------------------------------

GOOD_OBJECT = '[[object]]\ngenerator = "box"\n'


def bad_cases():
    o = GOOD_OBJECT
    return {
        "syntax": ("[camera\nfov = 60\n", "line 1"),
        "syntax_line3": ("[camera]\nfov = 60\nresolution = = 2\n", "line 3"),
        "unknown_top": ("colour = 1\n" + o, "unknown key colour"),
        "unknown_camera": ("[camera]\nzoom = 2\n" + o, "unknown key camera.zoom"),
        "unknown_orbit": ("[camera.orbit]\nspeed = 2\n" + o, "unknown key camera.orbit.speed"),
        "unknown_object": (o + o + "shiny = true\n", "unknown key object[1].shiny"),
        "fov_zero": ("[camera]\nfov = 0\n" + o, "camera.fov"),
        "fov_180": ("[camera]\nfov = 180.0\n" + o, "camera.fov"),
        "fov_string": ('[camera]\nfov = "wide"\n' + o, "camera.fov must be a number"),
        "resolution_neg": ("[camera]\nresolution = [-1, 10]\n" + o, "camera.resolution"),
        "resolution_float": ("[camera]\nresolution = [10.0, 10]\n" + o, "camera.resolution"),
        "resolution_len": ("[camera]\nresolution = [10]\n" + o, "camera.resolution"),
        "resolution_bool": ("[camera]\nresolution = [true, 10]\n" + o, "camera.resolution"),
        "camera_not_table": ("camera = 3\n" + o, "camera must be a table"),
        "frames_zero": ("[animation]\nframes = 0\n" + o, "animation.frames"),
        "frames_float": ("[animation]\nframes = 2.5\n" + o, "animation.frames"),
        "spin_nan": ("[animation]\nspin = nan\n" + o, "animation.spin"),
        "spin_inf": ("[animation]\nspin = inf\n" + o, "animation.spin"),
        "ambient": ("[light]\nambient = 1.5\n" + o, "light.ambient"),
        "light_color": ("[light]\ncolor = [1, 1]\n" + o, "light.color"),
        "background": ("background = [0, 0, 2]\n" + o, "background"),
        "color_range": (o + "color = [0.5, 1.2, 0.0]\n", "object[0].color"),
        "color_type": (o + 'color = "red"\n', "object[0].color"),
        "scale_zero": (o + "scale = 0.0\n", "object[0].scale"),
        "scale_vec_zero": (o + "scale = [1.0, 0.0, 1.0]\n", "object[0].scale"),
        "scale_tiny": (o + "scale = 1e-300\n", "object[0].scale"),
        "scale_inf": (o + "scale = [1.0, inf, 1.0]\n", "object[0].scale"),
        "translate_len": (o + "translate = [1.0, 2.0]\n", "object[0].translate"),
        "rotate_type": (o + "rotate = 45\n", "object[0].rotate"),
        "reflective_int": (o + "reflective = 1\n", "object[0].reflective"),
        "smooth_str": (o + 'smooth = "yes"\n', "object[0].smooth"),
        "name_int": (o + "name = 3\n", "object[0].name"),
        "duplicate_names": (o + 'name = "a"\n' + o + 'name = "a"\n', "two objects are named"),
        "both": (o + 'mesh = "x.obj"\n', "exactly one of mesh or generator"),
        "neither": ("[[object]]\ncolor = [1, 1, 1]\n", "exactly one of mesh or generator"),
        "params_with_mesh": ('[[object]]\nmesh = "x.obj"\nparams = {}\n', "params"),
        "unknown_generator": ('[[object]]\ngenerator = "blob"\n', "unknown mesh generator"),
        "unknown_param": (o + "params = { size = 2 }\n", "unknown key object[0].params.size"),
        "bad_param": (o + "params = { extents = [1, -1, 1] }\n", "object[0].params.extents"),
        "params_not_table": (o + "params = 3\n", "object[0].params must be a table"),
        "object_not_array": ("object = 3\n", "object must be an array"),
        "object_not_table": ("object = [1, 2]\n", "object[0] must be a table"),
        "no_objects": ("[camera]\nfov = 50\n", "no objects"),
        "missing_mesh": ('[[object]]\nmesh = "nope.obj"\n', "mesh file not found"),
        "mesh_dir": ('[[object]]\nmesh = "."\n', "not a file"),
        "mesh_suffix": ('[[object]]\nmesh = "bad_mesh_suffix.toml"\n', "unsupported mesh format"),
        "group_unknown": ('[generator]\nname = "kitchen"\n', "unknown scene generator"),
        "group_no_name": ("[generator]\nreflectors = 2\n", "generator.name is required"),
        "group_param": ('[generator]\nname = "breakfast_room"\nchairs = 2\n',
                        "unknown key generator.chairs"),
        "group_reflectors": ('[generator]\nname = "breakfast_room"\nreflectors = -1\n',
                             "generator.reflectors"),
        "group_size": ('[generator]\nname = "breakfast_room"\nsize = 0\n', "generator.size"),
        "group_seed": ('[generator]\nname = "breakfast_room"\nseed = 1.5\nsize = 0.01\n',
                       "generator.seed"),
        "orbit_radius": ("[camera.orbit]\nradius = -1.0\n" + o, "camera.orbit.radius"),
        "orbit_vertical": ("[camera.orbit]\nradius = 0.0\n" + o, "camera.orbit"),
        "datetime": ("[camera]\nfov = 1979-05-27\n" + o, "camera.fov must be a number"),
    }


@pytest.mark.parametrize("case", sorted(bad_cases()))
def test_bad_scene(tmp_path, case):
    text, problem = bad_cases()[case]
    path = write(tmp_path, text, f"bad_{case}.toml")
    with pytest.raises(InputError) as e:
        load_scene(path)
    msg = str(e.value)
    assert msg.startswith(str(path) + ": "), msg
    assert problem in msg, msg
    assert "\n" not in msg and "Traceback" not in msg


MESH_FILES = {
    "nan.obj": ("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n", "NaN or infinite"),
    "inf.obj": ("v 0 0 0\nv 1 0 0\nv inf 1 0\nf 1 2 3\n", "NaN or infinite"),
    "empty.obj": ("", "mesh is empty"),
    "nofaces.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "mesh is empty"),
    # indices in the file's own numbering (OBJ: 1-based), with the line
    "range.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "line 4: face index 7 is out of range"),
    "range99.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n", "face index 99 is out of range: 3 vertices"),
    "zero.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "face index 0 is out of range"),
    "negative.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", "face index -4 is out of range"),
    "degenerate.obj": ("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n", "no triangle has a nonzero area"),
    "huge.obj": ("v 0 0 0\nv 1e38 0 0\nv 0 1e38 0\nf 1 2 3\n", "beyond epr's range"),
    "tiny.obj": ("v 0 0 0\nv 1e-38 0 0\nv 0 1e-38 0\nf 1 2 3\n", "no triangle has a nonzero area"),
    "range.ply": ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                  "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                  "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n", "face index out of range"),
    "garbage.stl": ("this is not an stl file\x00\x01\x02", "mesh"),
    "garbage.glb": ("glTF junk", "cannot read mesh"),
    "garbage.ply": ("ply\nformat nonsense\n", "cannot read mesh"),
}


@pytest.mark.parametrize("fname", sorted(MESH_FILES))
def test_bad_mesh_file(tmp_path, fname):
    content, problem = MESH_FILES[fname]
    (tmp_path / fname).write_bytes(content.encode("latin-1"))
    path = write(tmp_path, f'[[object]]\nmesh = "{fname}"\n')
    with pytest.raises(InputError) as e:
        load_scene(path)
    msg = str(e.value)
    assert msg.startswith(str(path) + ": ") and fname in msg and problem in msg, msg
    assert "object[0].mesh" in msg


def test_text_meshes_in_any_common_encoding(tmp_path):
    """An OBJ whose comment is Latin-1 (not UTF-8), or that is UTF-16 or UTF-8 with a byte-order
    mark, loads like its UTF-8 twin; negative (relative) indices count back from the last vertex."""
    body = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n"
    (tmp_path / "latin1.obj").write_bytes("# caf\u00e9 \u00a9 1998\n".encode("latin-1") + body.encode())
    (tmp_path / "utf8.obj").write_bytes("# caf\u00e9 \u00a9 1998\n".encode("utf-8") + body.encode())
    (tmp_path / "utf16.obj").write_bytes(("# caf\u00e9 \u00a9 1998\n" + body).encode("utf-16"))  # with its BOM
    (tmp_path / "bom8.obj").write_bytes(("# caf\u00e9 \u00a9 1998\n" + body).encode("utf-8-sig"))
    b = load_scene(write(tmp_path, '[[object]]\nmesh = "utf8.obj"\n')).objects[0].mesh
    assert b.faces.tolist() == [[0, 1, 2]]
    for name in ("latin1.obj", "utf16.obj", "bom8.obj"):
        a = load_scene(write(tmp_path, f'[[object]]\nmesh = "{name}"\n')).objects[0].mesh
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces), name


def test_what_epr_does_not_model_is_said_once(tmp_path):
    """A material library (absent or present) and materials are named in one notice; a plain
    mesh says nothing."""
    import warnings

    from epr.errors import InputNotice
    (tmp_path / "here.mtl").write_text("newmtl wood\nKd 0.5 0.3 0.1\n")
    (tmp_path / "m.obj").write_text("mtllib here.mtl\nmtllib gone.mtl\nusemtl wood\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
                                    "vt 0 0\nf 1/1 2/1 3/1\nusemtl wood\n")
    (tmp_path / "plain.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_scene(write(tmp_path, '[[object]]\nmesh = "m.obj"\n[[object]]\nmesh = "plain.obj"\n'))
    notes = [str(w.message) for w in caught if issubclass(w.category, InputNotice)]
    assert len(notes) == 1, notes
    assert "m.obj" in notes[0] and "'here.mtl'" in notes[0] and "'gone.mtl' (absent)" in notes[0]
    assert "'here.mtl' (absent)" not in notes[0] and "material 'wood'" in notes[0] and "\n" not in notes[0]


def test_quads_are_triangulated(tmp_path):
    (tmp_path / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    s = load_scene(write(tmp_path, '[[object]]\nmesh = "quad.obj"\n'))
    assert s.triangle_count == 2


def test_non_triangle_faces_from_arrays():
    from epr.scene import mesh_from_arrays

    with pytest.raises(InputError, match="faces must be triangles"):
        mesh_from_arrays(np.zeros((4, 3)), np.array([[0, 1, 2, 3]]), "x.toml", "object[0].mesh")
    with pytest.raises(InputError, match="out of range"):
        mesh_from_arrays(np.zeros((3, 3)), np.array([[0, 1, -1]]), "x.toml", "object[0].mesh")


def test_unreadable_scene_files(tmp_path):
    with pytest.raises(InputError, match=r"missing\.toml: scene file not found"):
        load_scene(tmp_path / "missing.toml")
    with pytest.raises(InputError, match="is a directory"):
        load_scene(tmp_path)
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(InputError, match=r"binary\.toml: scene file is not UTF-8"):
        load_scene(tmp_path / "binary.toml")
    with pytest.raises(InputError, match=r"^kitchen: no such scene file"):
        load_scene("kitchen")
    with pytest.raises(InputError):
        load_scene(42)


# ---- fuzzing -------------------------------------------------------------------------------


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf
                                             else repr(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def to_toml(d):
    """Top-level scalars, then tables, then [[object]] arrays (enough for the scene format)."""
    lines = [f"{k} = {toml_value(v)}" for k, v in d.items()
             if not isinstance(v, dict) and not (k == "object" and isinstance(v, list)
                                                 and all(isinstance(x, dict) for x in v))]
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {toml_value(vv)}" for kk, vv in v.items()]
    if isinstance(d.get("object"), list) and all(isinstance(x, dict) for x in d["object"]):
        for o in d["object"]:
            lines.append("[[object]]")
            lines += [f"{kk} = {toml_value(vv)}" for kk, vv in o.items()]
    return "\n".join(lines) + "\n"


scalars = st.one_of(st.booleans(), st.integers(-10, 10**6), st.floats(allow_nan=True),
                    st.floats(-10, 10), st.sampled_from(["box", "sphere", "torus", "x", ""]))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4), max_leaves=8)
vec3 = st.lists(st.floats(-5, 5), min_size=3, max_size=3)
small_params = st.dictionaries(
    st.sampled_from(["extents", "radius", "subdivisions", "major", "minor", "segments",
                     "profile", "p", "q", "radii", "exponents", "bogus"]),
    st.one_of(st.integers(-2, 40), st.floats(-1, 3), vec3,
              st.lists(st.lists(st.floats(0, 2), min_size=2, max_size=2), max_size=5)),
    max_size=3)
objects = st.fixed_dictionaries(
    {"generator": st.sampled_from(["box", "sphere", "torus", "knot", "lathe", "superquadric",
                                   "cylinder", "plane", "nope"])},
    optional={"params": small_params, "translate": st.one_of(vec3, values),
              "rotate": st.one_of(vec3, values), "scale": st.one_of(st.floats(-3, 3), vec3, values),
              "color": st.one_of(st.lists(st.floats(0, 1), min_size=3, max_size=3), values),
              "reflective": st.one_of(st.booleans(), values), "smooth": st.booleans(),
              "name": st.one_of(st.text("abc", min_size=1, max_size=3), values),
              "mesh": st.sampled_from(["missing.obj", "m.obj"]), "junk": values})
tables = {
    "camera": st.dictionaries(st.sampled_from(["fov", "resolution", "zoom"]),
                              st.one_of(values, st.lists(st.integers(-2, 50), min_size=2,
                                                         max_size=2)), max_size=3),
    "light": st.dictionaries(st.sampled_from(["position", "color", "ambient"]),
                             st.one_of(values, vec3), max_size=3),
    "animation": st.dictionaries(st.sampled_from(["frames", "spin", "orbit"]), values, max_size=3),
    "generator": st.dictionaries(st.sampled_from(["name", "reflectors", "size", "seed"]),
                                 st.one_of(values, st.just("breakfast_room"),
                                           st.just(0.002), st.integers(0, 3)), max_size=4),
}
scenes = st.fixed_dictionaries(
    {}, optional={**tables, "background": values,
                  "object": st.one_of(st.lists(objects, max_size=3), values)})


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(scenes)
def test_fuzz_loader(tmp_path, d):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    path = tmp_path / "fuzz.toml"
    path.write_text(to_toml(d))
    try:
        s = load_scene(path)
    except InputError as e:
        assert str(e).startswith(str(path) + ": ")
        return
    assert s.triangle_count > 0
    s.posed(0)


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=80))
def test_fuzz_raw_text(text):
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "raw.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            load_scene(path)
        except InputError as e:
            assert str(e).startswith(str(path) + ": ")
