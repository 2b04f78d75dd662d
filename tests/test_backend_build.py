"""Scenes built in code (epr.SceneBuilder): the same Scene, checks and errors as a scene file."""

from __future__ import annotations

import tomllib
from importlib.resources import files

import numpy as np
import pytest
import trimesh

import epr
from epr.generators import generate_mesh


def _default_toml():
    return tomllib.loads((files("epr.scenes") / "default.toml").read_text())


def _builder_from_toml(data, size=(64, 48)):
    """The shipped default scene rebuilt in code, object by object, from its own tables."""
    cam = dict(data["camera"])
    cam["resolution"] = list(size)
    b = epr.SceneBuilder(camera=cam, light=data["light"], animation=data["animation"],
                         background=data.get("background"))
    for e in data["object"]:
        opts = {k: v for k, v in e.items() if k not in ("generator", "params")}
        b.add({"generator": e["generator"], "params": e.get("params", {})}, **opts)
    return b


def test_built_scene_renders_as_the_scene_file(device):
    data = _default_toml()
    built = _builder_from_toml(data).build()
    loaded = epr.load_scene("default", camera={"resolution": [64, 48]})
    assert [o.name for o in built.objects] == [o.name for o in loaded.objects]
    assert built.reflectors == loaded.reflectors
    for a, b in zip(built.objects, loaded.objects):
        np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
        np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)
        np.testing.assert_array_equal(a.model_matrix(12.0), b.model_matrix(12.0))
        np.testing.assert_array_equal(a.color, b.color)
    for technique in ("mvr", "epr"):
        x = epr.Renderer(built, technique, 16, device=device).render(5)
        y = epr.Renderer(loaded, technique, 16, device=device).render(5)
        np.testing.assert_array_equal(x.image.view(np.uint32), y.image.view(np.uint32))
        for p, q in zip(x.cubemaps, y.cubemaps):
            np.testing.assert_array_equal(p, q)


def test_meshes_from_trimesh_and_arrays(device):
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    v, f = generate_mesh("box", {"extents": [4.0, 0.2, 4.0]})
    b = epr.SceneBuilder()
    b.add((v, f), name="floor", color=np.array([0.5, 0.4, 0.3]), smooth=False)
    b.add(sphere, name="ball", reflective=True, translate=np.array([0.0, 1.0, 0.0]))
    b.add(sphere, name="ball2", color=(0.9, 0.1, 0.1), translate=(0.8, 1.0, 0.0), scale=0.5)
    b.add((sphere.vertices + 7.0, sphere.faces.tolist()), name="offset_ball", translate=(-7.8, -6.0, -7.0))
    b.camera(eye=(0.0, 1.5, 3.0), target=(0.0, 1.0, 0.0), fov=50, resolution=(48, 36))
    b.light(position=(1.0, 3.0, 1.0), ambient=0.3)
    scene = b.build()
    assert scene.reflectors == [1]
    assert scene.objects[1].mesh is scene.objects[2].mesh  # one trimesh object, one Mesh
    assert not scene.objects[0].smooth and len(scene.objects[0].mesh.vertices) == 3 * len(f)
    # the mesh was centered and its offset folded into the placement: the posed vertices are
    # where the caller put them
    posed = scene.posed(0)
    np.testing.assert_allclose(posed[3].vertices, sphere.vertices + 7.0 + (-7.8, -6.0, -7.0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(posed[1].vertices, sphere.vertices + (0.0, 1.0, 0.0), rtol=0, atol=1e-12)
    eye, target = scene.eye(0)
    np.testing.assert_array_equal(eye, (0.0, 1.5, 3.0))
    f0 = epr.Renderer(scene, "epr", 16, device=device).render(0)
    assert f0.image.shape == (36, 48, 3) and f0.stats["reflective_pixels"] > 0
    assert (f0.cubemaps[0][3] != epr.cubemap.EMPTY).all()  # the floor fills the ball's -Y face


def test_mesh_file_path(tmp_path):
    path = tmp_path / "m.obj"
    trimesh.creation.box((1, 1, 1)).export(str(path))
    scene = epr.SceneBuilder().add(str(path), name="box").build()
    assert scene.objects[0].mesh.triangle_count == 12


def _raises(builder, *words):
    with pytest.raises(epr.InputError) as e:
        builder.build()
    msg = str(e.value)
    for w in words:
        assert w in msg, msg
    return msg


SPHERE = trimesh.creation.icosphere(subdivisions=1)


@pytest.mark.parametrize("kw,words", [
    (dict(color=(1.2, 0, 0)), ["scene: object[0].color", "[0, 1]"]),
    (dict(color=(1, 0)), ["object[0].color must be a list of 3 numbers"]),
    (dict(scale=0), ["object[0].scale must be nonzero"]),
    (dict(scale=(1, 1e-7, 1)), ["object[0].scale components must have magnitude >= 1e-6"]),
    (dict(translate=(0, np.nan, 0)), ["object[0].translate"]),
    (dict(reflective="yes"), ["object[0].reflective"]),
    (dict(name=3), ["object[0].name"]),
], ids=["color-range", "color-len", "scale-0", "scale-tiny", "translate-nan", "reflective-str", "name-int"])
def test_bad_object_options(kw, words):
    _raises(epr.SceneBuilder().add(SPHERE, **kw), *words)


@pytest.mark.parametrize("mesh,words", [
    ((np.zeros((0, 3)), np.zeros((0, 3), int)), ["object[0].mesh", "mesh is empty"]),
    ((np.zeros((4, 2)), [[0, 1, 2]]), ["vertices must be 3D points, got shape (4, 2)"]),
    ((np.zeros((4, 3)), [[0, 1, 2, 3]]), ["faces must be triangles"]),
    ((np.zeros((4, 3)), [[0, 1, 4]]), ["face index out of range", "found 4"]),
    ((np.zeros((4, 3)), [[0.0, 1.0, 2.0]]), ["face indices are not integers"]),
    ((np.full((4, 3), np.nan), [[0, 1, 2]]), ["NaN or infinite vertex coordinates"]),
    ((["a", "b", "c"], [[0, 1, 2]]), ["vertices must be numbers"]),
    ("nonesuch.obj", ["object[0].mesh = 'nonesuch.obj': mesh file not found"]),
    ({"generator": "blob"}, ["unknown mesh generator 'blob'"]),
    ({"generator": "sphere", "params": {"radius": -1}}, ["object[0].mesh.params.radius"]),
    ({"params": {}}, ["object[0].mesh.generator is required"]),
    (42, ["expected a trimesh.Trimesh, a (vertices, faces) pair"]),
], ids=["empty", "2d", "quads", "index", "float-faces", "nan", "strings", "file", "generator", "params",
        "no-generator", "int"])
def test_bad_meshes(mesh, words):
    _raises(epr.SceneBuilder().add(mesh), *words)


def test_bad_scene_tables():
    ok = epr.SceneBuilder().add(SPHERE)
    _raises(epr.SceneBuilder(), "scene has no objects")
    _raises(epr.SceneBuilder().add(SPHERE, name="a").add(SPHERE, name="a"), "two objects are named 'a'")
    _raises(ok.camera(fov=200), "camera.fov")
    _raises(epr.SceneBuilder(camera={"zoom": 2}).add(SPHERE), "unknown key camera.zoom")
    _raises(epr.SceneBuilder().add(SPHERE).camera(eye=(0, 0, 0), target=(0, 5, 0)), "radius 0",
            "straight above or below")
    _raises(epr.SceneBuilder().add(SPHERE).light(ambient=2.0), "light.ambient")
    _raises(epr.SceneBuilder().add(SPHERE).animation(frames=0), "animation.frames")
    _raises(epr.SceneBuilder(source="my_game").add(SPHERE).background((2, 0, 0)), "my_game: background")
    with pytest.raises(epr.InputError, match="give both eye= and target="):
        epr.SceneBuilder().camera(eye=(0, 0, 1))
