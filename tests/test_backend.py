"""epr as a backend: the caller's camera, poses and deformed vertices each frame (epr.inputs).

The scene's own animation is one producer of the same inputs, so a caller that hands over the
animation's camera and poses must get the same bits (images and cube maps, every technique,
adaptive resolution, LOD and the read mask included); a pose that moves one object may change
only the pixels and texels that object touches.
"""

from __future__ import annotations

import numpy as np
import pytest

import epr
from epr.cubemap import cubemap_directions

SIZE = (64, 48)


@pytest.fixture(scope="module")
def scene():
    return epr.load_scene("default", camera={"resolution": list(SIZE)})


def _bits(a, b):
    """Assert two frames are the same bits: image, cube maps (when read), eye buffer."""
    np.testing.assert_array_equal(a.image.view(np.uint32), b.image.view(np.uint32))
    assert len(a.cubemaps) == len(b.cubemaps)
    for x, y in zip(a.cubemaps, b.cubemaps):
        np.testing.assert_array_equal(x, y)
    if a.eye_words is not None or b.eye_words is not None:
        np.testing.assert_array_equal(a.eye_words, b.eye_words)


def _caller_input(scene, frame):
    """The animation's camera and poses, built the way a caller would: from the eye's position and
    target and the model matrices, not from Scene.frame_input."""
    eye, target = scene.eye(frame)
    cam = epr.Camera(eye=list(eye), target=list(target), fov=scene.camera.fov)
    return cam, epr.Poses(scene.model_matrices(frame), origin="center")


@pytest.mark.parametrize("technique", ["mvr", "vir", "epr"])
def test_caller_input_reproduces_the_animation_bitwise(device, scene, technique):
    r = epr.Renderer(scene, technique, 32, device=device, adaptive=True, min_cube_res=8, max_cube_res=64)
    for frame in (0, 7):
        cam, poses = _caller_input(scene, frame)
        # whole cube maps read back
        _bits(r.render(frame), r.render(camera=cam, poses=poses, read_cubemaps=True))
        # the image only (EPR: with its read mask), and the same through Scene.frame_input
        own = r.render(frame, read_cubemaps=False)
        _bits(own, r.render(camera=cam, poses=poses))
        _bits(own, r.render(**scene.frame_input(frame)._asdict()))
    # not vacuous: the two frames differ, and the cube maps hold texels
    a, b = r.render(0), r.render(7)
    assert not np.array_equal(a.image, b.image)
    assert a.cubemaps and all(c.size and (c != epr.cubemap.EMPTY).mean() > 0.5 for c in a.cubemaps)


def test_default_call_is_frame_zero(device, scene):
    r = epr.Renderer(scene, "mvr", 16, device=device)
    _bits(r.render(), r.render(0))


def test_mesh_frame_poses_are_converted_to_the_centered_frame(scene):
    """A pose of the vertices as given is M . T(center_offset) in epr's centered frame."""
    from epr.inputs import resolve

    centered = scene.model_matrices(3)
    given = centered.copy()
    for i, o in enumerate(scene.objects):
        given[i, :3, 3] -= given[i, :3, :3] @ o.mesh.center_offset
    assert any(np.any(o.mesh.center_offset != 0) for o in scene.objects)  # not vacuous
    base = scene.frame_input(3)
    got = resolve(scene, base, None, given, None, 60.0, SIZE).models
    np.testing.assert_allclose(got, centered, rtol=0, atol=1e-12)  # float64 rounding of one add
    # a partial mapping overrides only the objects it names, the others keep the animation's
    got = resolve(scene, base, None, {"red_box": given[2]}, None, 60.0, SIZE).models
    np.testing.assert_array_equal(np.delete(got, 2, axis=0), np.delete(centered, 2, axis=0))
    np.testing.assert_allclose(got[2], centered[2], rtol=0, atol=1e-12)


def _cone_mask(res, center, sphere_center, radius, margin_texels=3.0):
    """Texels of a cube map at `center` whose direction may meet a sphere (a wide margin)."""
    dirs = cubemap_directions(res)
    to = np.asarray(sphere_center, np.float64) - center
    dist = np.linalg.norm(to)
    half = np.arcsin(min(1.0, radius / dist)) + margin_texels * 2.0 / res
    cosang = dirs @ (to / dist)
    return cosang >= np.cos(half)


@pytest.mark.parametrize("technique", ["mvr", "vir", "epr"])
def test_a_pose_moving_one_object_changes_only_what_it_touches(device, scene, technique):
    r = epr.Renderer(scene, technique, 32, device=device)
    cam, poses = scene.frame_input(0)
    i = [o.name for o in scene.objects].index("red_box")
    moved = poses.matrices.copy()
    moved[i, :3, 3] += (0.35, 0.0, 0.25)
    a = r.render(camera=cam, poses=poses, read_cubemaps=True)
    b = r.render(camera=cam, poses=epr.Poses(moved, origin="center"), read_cubemaps=True)
    # eye image: only pixels showing the box (before or after) or a mirror may change
    tris = r.geometry.tris_host
    owner = {}
    for f in (a, b):
        tid = (f.eye_words & np.uint64(0xFFFFFFFF)).astype(np.int64)
        obj = np.where(tid < len(tris), tris[np.minimum(tid, len(tris) - 1), 3].astype(np.int64), -1)
        owner[id(f)] = obj
    touched = (owner[id(a)] == i) | (owner[id(b)] == i) | np.isin(owner[id(a)], scene.reflectors)
    changed = (a.image != b.image).any(axis=2)
    assert changed.any() and changed[(owner[id(a)] == i) | (owner[id(b)] == i)].any()
    assert not changed[~touched].any(), f"{int(changed[~touched].sum())} pixels changed away from the box"
    # cube maps: only texels whose direction can meet the box's bounding sphere (either pose)
    radius = scene.objects[i].mesh.bounding_radius * 1.01
    n_changed = 0
    for k, (x, y) in enumerate(zip(a.cubemaps, b.cubemaps)):
        res = x.shape[-1]
        c = a.cube_centers[k]
        near = _cone_mask(res, c, poses.matrices[i, :3, 3], radius) | _cone_mask(res, c, moved[i, :3, 3], radius)
        diff = x != y
        n_changed += int(diff.sum())
        assert not diff[~near].any(), f"map {k}: {int(diff[~near].sum())} texels changed away from the box"
    assert n_changed > 0


def test_a_mirroring_pose_renders_as_the_mirrored_scene(device, load_test_scene, tmp_path):
    """tests/scenes/mirrored.toml's box has scale -1 in x; the same scene unmirrored, posed with
    that scene's matrices, must render the same bits (its triangles rewound for the frame), and
    the next frame without the mirror must be the unmirrored scene's own again."""
    mirrored = load_test_scene("mirrored")
    from conftest import SCENES

    text = (SCENES / "mirrored.toml").read_text().replace("scale = [-1.0, 1.0, 1.0]", "scale = [1.0, 1.0, 1.0]")
    assert "scale = [1.0, 1.0, 1.0]" in text
    path = tmp_path / "unmirrored.toml"
    path.write_text(text)
    plain = epr.load_scene(str(path))
    for technique in ("mvr", "epr"):
        want = epr.Renderer(mirrored, technique, 32, device=device).render(0)
        r = epr.Renderer(plain, technique, 32, device=device)
        own = r.render(0)
        got = r.render(**mirrored.frame_input(0)._asdict(), read_cubemaps=True)
        _bits(want, got)
        assert not np.array_equal(own.cubemaps[0], want.cubemaps[0])  # the mirror shows
        _bits(own, r.render(0))  # and is undone


def test_deformed_vertices(device, scene):
    """Vertices equal to the mesh's give the same bits; a frame after a deformed one is the same
    as before it (no state carried); a reflector's vertices scaled about its center render like
    its pose scaled (to float32 rounding: the kernel multiplies in another order)."""
    cam, poses = scene.frame_input(2)  # poses of the centered frames: vertices in it too
    k = scene.reflectors[0]
    o = scene.objects[k]
    for technique in ("mvr", "epr"):
        # lod off: a deformed object is sampled at its full mesh only (the next test), which is
        # another sampling of it than the coarser level EPR may take at rest
        r = epr.Renderer(scene, technique, 32, device=device, adaptive=True, min_cube_res=8, max_cube_res=64,
                         lod=False)
        ref = r.render(2)
        _bits(ref, r.render(camera=cam, poses=poses, vertices={o.name: o.mesh.vertices.copy()}, read_cubemaps=True))
        big = r.render(camera=cam, poses=poses, vertices={k: 1.25 * o.mesh.vertices}, read_cubemaps=True)
        assert not np.array_equal(big.image, ref.image)
        _bits(ref, r.render(2))
        scaled = poses.matrices.copy()
        scaled[k, :3, :3] *= 1.25
        want = r.render(camera=cam, poses=epr.Poses(scaled, origin="center"), read_cubemaps=True)
        assert big.stats["cube_res"] == want.stats["cube_res"]  # the radius followed the vertices
        px = (np.abs(big.image - want.image) > 1e-3).any(axis=2)
        assert px.mean() < 0.01, f"{px.mean():.4f} of the pixels differ"
        for x, y in zip(big.cubemaps, want.cubemaps):
            dx, dy = epr.decode(x)[0], epr.decode(y)[0]
            same = np.isclose(dx, dy, rtol=1e-4, atol=0) | (np.isinf(dx) & np.isinf(dy))
            assert same.mean() > 0.99


def test_deformed_vertices_are_in_the_frame_their_pose_maps(scene):
    from epr.inputs import resolve

    i = next(j for j, o in enumerate(scene.objects) if np.any(o.mesh.center_offset != 0))
    m = scene.objects[i].mesh
    given = m.vertices + m.center_offset + 0.5
    base = scene.frame_input(0)
    for poses in (None, {i: np.eye(4)}, np.stack([np.eye(4)] * len(scene.objects))):
        got = resolve(scene, base, None, poses, {i: given}, 60.0, SIZE).vertices[i]
        np.testing.assert_allclose(got, m.vertices + 0.5, rtol=0, atol=1e-12)  # the mesh frame
    got = resolve(scene, base, None, base.poses, {i: given}, 60.0, SIZE).vertices[i]
    np.testing.assert_array_equal(got, given)  # poses of the centered frame: vertices in it


def test_a_deformed_object_skips_its_levels_of_detail(device):
    """A smooth mesh with levels of detail, deformed: only its full mesh is sampled that frame
    (the levels were made from the rest shape), and the next frame uses them again."""
    scene = epr.load_scene("breakfast", generator={"reflectors": 2, "size": 0.05}, camera={"resolution": [48, 36]})
    r = epr.Renderer(scene, "epr", 32, device=device)
    g = r.geometry
    i = next(j for j, errs in enumerate(g.lod.errors) if len(errs) > 1 and not scene.objects[j].reflective)
    o = scene.objects[i]
    errors = list(g.lod.errors[i])
    r.render(0)
    r.render(0, vertices={i: o.mesh.vertices + o.mesh.center_offset})
    assert g.lod.errors[i] == [0.0]
    r.render(0)
    assert g.lod.errors[i] == errors


def test_camera_size_and_fov(device, scene):
    """A camera's own size renders as a renderer made with that size; its fov as the scene's."""
    cam, poses = scene.frame_input(1)
    r = epr.Renderer(scene, "epr", 32, device=device)
    small = epr.Camera(cam.eye, cam.target, fov=cam.fov, size=(40, 30))
    got = r.render(camera=small, poses=poses, read_cubemaps=True)
    assert got.image.shape == (30, 40, 3)
    _bits(epr.Renderer(scene, "epr", 32, device=device, size=(40, 30)).render(1), got)
    _bits(r.render(1), r.render(camera=cam, poses=poses, read_cubemaps=True))  # back to its own size
    wide = r.render(camera=epr.Camera(cam.eye, cam.target, fov=90.0), poses=poses)
    other = epr.load_scene("default", camera={"resolution": list(SIZE), "fov": 90.0})
    _bits(epr.Renderer(other, "epr", 32, device=device).render(1, read_cubemaps=False), wide)


def test_view_matrix_camera(device, scene):
    cam, poses = scene.frame_input(4)
    v = epr.Camera(view=cam.view_matrix(), fov=cam.fov)
    np.testing.assert_allclose(v.eye, cam.eye, rtol=0, atol=1e-12)
    for x, y in zip(v.basis(), cam.basis()):
        np.testing.assert_array_equal(x, y)  # the rows are the basis itself
    np.testing.assert_allclose(epr.look_at(cam.eye, cam.target), cam.view_matrix(), rtol=0, atol=1e-15)
    r = epr.Renderer(scene, "mvr", 16, device=device)
    a, b = r.render(4, read_cubemaps=False), r.render(camera=v, poses=poses)
    # the eye position comes back through R^T t in float64: equal to ~1e-16, the same pixels here
    assert (a.image != b.image).any(axis=2).mean() < 0.01


# ---- validation at the boundary --------------------------------------------------------------

BAD_CAMERAS = [
    (dict(eye=[0, 0], target=[0, 0, -1]), "camera.eye: expected shape (3,), got shape (2,)"),
    (dict(eye=[0, 0, 0], target=[0, 0, np.nan]), "camera.target: has NaN"),
    (dict(eye=[0, 0, 0], target=[0, 0, 0]), "camera.target: must differ"),
    (dict(eye=[0, 0, 0], target=[0, 1, 0], up=[0, 2, 0]), "camera.up: must be nonzero and not parallel"),
    (dict(eye=[0, 0, 0]), "camera: expected eye= and target="),
    (dict(view=np.eye(3)), "camera.view: expected shape (4, 4), got shape (3, 3)"),
    (dict(view=np.diag([2.0, 2.0, 2.0, 1.0])), "camera.view: expected a rigid view matrix"),
    (dict(view=np.diag([-1.0, 1.0, 1.0, 1.0])), "camera.view: expected a rigid view matrix"),
    (dict(view=np.eye(4), eye=[0, 0, 0]), "camera: give either view="),
    (dict(eye=[0, 0, 0], target=[0, 0, -1], fov=180), "camera.fov: expected degrees in (0, 180)"),
    (dict(eye=[0, 0, 0], target=[0, 0, -1], fov="wide"), "camera.fov: expected a vertical field"),
    (dict(eye=[0, 0, 0], target=[0, 0, -1], size=(0, 10)), "camera.size: expected (width, height) in"),
    (dict(eye=[0, 0, 0], target=[0, 0, -1], size=(10.5, 10)), "camera.size: expected (width, height) positive"),
]


@pytest.mark.parametrize("kw,message", BAD_CAMERAS, ids=[m.split(":")[0] + str(i) for i, (_, m) in enumerate(BAD_CAMERAS)])
def test_bad_camera(kw, message):
    with pytest.raises(epr.InputError) as e:
        epr.Camera(**kw)
    assert str(e.value).startswith(message), str(e.value)


def _affine(**edit):
    m = np.eye(4)
    for k, v in edit.items():
        m[tuple(int(c) for c in k[1:])] = v
    return m


BAD_POSES = [
    (np.zeros((10, 3, 3)), "poses: expected shape (N, 4, 4), got shape (10, 3, 3)"),
    (np.stack([np.eye(4)] * 3), "poses: expected shape (10, 4, 4) for the scene's 10 objects, got shape (3, 4, 4)"),
    (np.stack([np.eye(4)] * 9 + [_affine(m30=1.0)]), "poses[9]: expected an affine matrix (last row 0, 0, 0, 1)"),
    (np.stack([np.eye(4)] * 9 + [_affine(m00=0.0)]), "poses[9]: expected a linear part with singular values"),
    (np.stack([np.eye(4)] * 9 + [_affine(m03=1e13)]), "poses[9]: expected a translation within"),
    (np.stack([np.eye(4)] * 9 + [_affine(m11=np.inf)]), "poses: has NaN or infinite"),
    ({"nonesuch": np.eye(4)}, "poses: no object named 'nonesuch'"),
    ({12: np.eye(4)}, "poses: object index 12 out of range (the scene has 10 objects)"),
    ({"red_box": np.eye(3)}, "poses['red_box']: expected shape (4, 4), got shape (3, 3)"),
    ({True: np.eye(4)}, "poses: expected an object index or name"),
]


@pytest.mark.parametrize("poses,message", BAD_POSES, ids=[str(i) for i in range(len(BAD_POSES))])
def test_bad_poses(scene, poses, message):
    from epr.inputs import resolve

    assert len(scene.objects) == 10
    with pytest.raises(epr.InputError) as e:
        resolve(scene, scene.frame_input(0), None, poses, None, 60.0, SIZE)
    assert str(e.value).startswith(message), str(e.value)


def test_bad_vertices_and_frame(device, scene):
    from epr.inputs import resolve

    n = len(scene.objects[2].mesh.vertices)
    cases = [
        ({"red_box": np.zeros((n + 1, 3))}, f"vertices['red_box']: expected shape ({n}, 3), got shape ({n + 1}, 3)"),
        ({"red_box": np.full((n, 3), np.nan)}, "vertices['red_box']: has NaN"),
        ([np.zeros((n, 3))], "vertices: expected a mapping"),
        ({"red_box": np.full((n, 3), 1e13)}, "vertices['red_box']: expected coordinates within"),
    ]
    for vertices, message in cases:
        with pytest.raises(epr.InputError) as e:
            resolve(scene, scene.frame_input(0), None, None, vertices, 60.0, SIZE)
        assert str(e.value).startswith(message), str(e.value)
    r = epr.Renderer(scene, "mvr", 16, device=device)
    for kw, message in [(dict(camera="front"), "camera: expected an epr.Camera"),
                        (dict(frame=-1), "frame: expected a non-negative integer"),
                        (dict(read_cubemaps="yes"), "read_cubemaps: expected True or False")]:
        with pytest.raises(epr.InputError) as e:
            r.render(**kw)
        assert str(e.value).startswith(message), str(e.value)


def test_eye_buffers_for_other_sizes_are_bounded(device, scene):
    from epr.renderer import EYE_SIZES_KEPT

    r = epr.Renderer(scene, "mvr", 8, device=device)
    cam, poses = scene.frame_input(0)
    own = r.eye
    for w in range(20, 20 + 2 * (EYE_SIZES_KEPT + 2), 2):
        f = r.render(camera=epr.Camera(cam.eye, cam.target, size=(w, 16)), poses=poses)
        assert f.image.shape == (16, w, 3)
    assert len(r._eye_stages) == EYE_SIZES_KEPT + 1 and r._eye_stages[SIZE] is own
    _bits(r.render(0, read_cubemaps=False), epr.Renderer(scene, "mvr", 8, device=device).render(0, read_cubemaps=False))
