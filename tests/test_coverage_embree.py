"""Whole cube maps of every technique against an independent ray cast (Embree, tests/
embree_reference.py), reported per object: on the corpus room (tests/mesh_corpus.py) every object
the ray cast shows is shown by epr on its texels (same object, named by its texels' color), none
is left empty, and on the full meshes at the ray cast's distance."""

from __future__ import annotations

import numpy as np
import pytest

import epr
from embree_reference import embree_available, embree_cubemap
from mesh_corpus import ID_STEP, write_corpus_room

pytestmark = pytest.mark.skipif(not embree_available(), reason="embreex (the test extra) is not installed")

SAME_OBJECT = 0.995   # per object: share of its reference texels epr shows it on
DISTANCE_REL = 1e-3   # on the full meshes: relative distance to the ray cast's ...
AT_DISTANCE = 0.995   # ... on at least this share of each object's texels


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    scene = epr.load_scene(write_corpus_room(tmp_path_factory.mktemp("room")))
    mirror = [o.name for o in scene.objects].index("mirror")
    return scene, mirror, {res: embree_cubemap(scene, 0, mirror, res) for res in (64, 256)}


def per_object(scene, ref, cube):
    """{object name: (reference texels, same-object share, share within DISTANCE_REL, holes)}."""
    dist, rgba = epr.decode(cube)
    ident = np.where(np.isfinite(dist), rgba[..., 0].astype(np.int64) // ID_STEP, -1)
    ident[np.isfinite(dist) & (rgba[..., 0] == 0)] = 0  # the room's black walls
    out = {}
    for i in np.unique(ref.obj[ref.obj >= 0]):
        sel = ref.obj == i
        d = dist[sel].astype(np.float64)
        close = np.abs(d - ref.dist[sel]) <= DISTANCE_REL * ref.dist[sel]
        out[scene.objects[i].name] = (int(sel.sum()), float((ident[sel] == i).mean()), float(close.mean()),
                                      int((~np.isfinite(d)).sum()))
    return out


CASES = [("mvr", {}), ("vir", {"lod": False}), ("epr", {"lod": False}),
         # levels of detail at a tolerance whose silhouette moves this corpus stays within SAME_OBJECT,
         # given, and as the defaults are (a default that moves past it fails here)
         ("vir", {"lod_tolerance": 0.1}), ("epr", {"lod_tolerance": 0.1}), ("vir", {}), ("epr", {}),
         ("epr", {"lod_tolerance": 0.1, "direct_centers": 64})]


@pytest.mark.parametrize("res", [64, 256])
@pytest.mark.parametrize("tech,knobs", CASES, ids=[f"{t}-{'-'.join(f'{k}{v}' for k, v in kn.items())}" for t, kn in CASES])
def test_every_object_on_its_texels(device, room, res, tech, knobs):
    scene, mirror, refs = room
    frame = epr.Renderer(scene, technique=tech, cube_res=res, adaptive=False, device=device, **knobs).render(0)
    report = per_object(scene, refs[res], frame.cubemaps[0])
    assert len(report) == len(scene.objects) - 1  # every object but the mirror is in its map
    for name, (texels, same, close, holes) in report.items():
        assert holes == 0, (name, texels, holes)
        assert same >= SAME_OBJECT, (name, texels, same)
        if knobs.get("lod", True) is False or tech == "mvr":
            assert close >= AT_DISTANCE, (name, texels, close)
