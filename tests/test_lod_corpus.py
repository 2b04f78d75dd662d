"""Levels of detail on meshes as real files arrive (tests/mesh_corpus.py): every level keeps
every surface. Checked against trimesh (independent of epr's measurement): each level's area,
its true distance from the full mesh both ways (random surface samples and every vertex, to
trimesh's closest points), and, for a double-sided sheet, both sides."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from epr import lod
from epr.scene import load_mesh_file
from mesh_corpus import write_corpus

CORPUS = ["bracket.stl", "knot.obj", "tiny.obj", "huge.obj", "sphere.ply", "sphere.glb", "fins.obj",
          "twins.obj", "sheet.stl", "genus.obj"]
TRUE_SAMPLES = 4000
# epr's error is the largest distance over its own dense samples; the true (supremum) distance
# may exceed it between samples: on this corpus by at most a few percent
ERROR_SLACK = 1.10


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    return write_corpus(tmp_path_factory.mktemp("corpus"))


def true_error(full: trimesh.Trimesh, level: trimesh.Trimesh) -> float:
    """Largest distance from random samples and vertices of either surface to the other (trimesh)."""
    a = np.concatenate([trimesh.sample.sample_surface(full, TRUE_SAMPLES, seed=1)[0], full.vertices])
    b = np.concatenate([trimesh.sample.sample_surface(level, TRUE_SAMPLES, seed=2)[0], level.vertices])
    return max(float(trimesh.proximity.closest_point(level, a)[1].max()),
               float(trimesh.proximity.closest_point(full, b)[1].max()))


def corpus_levels(path, device):
    mesh = load_mesh_file(path, "corpus", "mesh")
    return mesh, lod.build_levels(mesh.vertices, mesh.faces, device)


@pytest.mark.parametrize("name", CORPUS)
def test_levels_keep_every_surface(device, corpus, name):
    mesh, levels = corpus_levels(corpus[name], device)
    full = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    prev = len(mesh.faces)
    for k, lv in enumerate(levels, start=1):
        coarse = trimesh.Trimesh(lv.vertices, lv.faces, process=False)
        assert len(lv.faces) <= prev * 2 // 3
        prev = len(lv.faces)
        # area: what epr reports, and within its tolerance
        assert lv.area_ratio == pytest.approx(coarse.area / full.area, rel=1e-9)
        assert abs(coarse.area / full.area - 1.0) <= lod.AREA_TOLERANCE, (name, k, coarse.area / full.area)
        # the error bounds the true distance, to the sampling's own slack
        exact = true_error(full, coarse)
        assert exact <= ERROR_SLACK * lv.error + 1e-6 * mesh.bounding_radius, (name, k, lv.error, exact)
        assert np.isfinite(lv.error)


def test_soup_and_split_seams_decimate_like_the_welded_mesh(device, corpus):
    """An STL soup and an OBJ split along UV seams get levels (welded first), each holding the
    whole surface (the soup's level 1 used to hold 19% of its area at a measured error of 0)."""
    for name in ("bracket.stl", "knot.obj"):
        mesh, levels = corpus_levels(corpus[name], device)
        assert levels, name
        assert all(abs(lv.area_ratio - 1) <= lod.AREA_TOLERANCE for lv in levels)
    v, f = lod.weld(*_soup_of(corpus["bracket.stl"]))
    assert len(v) < len(f) / 2  # a soup has 3 vertices a face; welded, the faces share them


def _soup_of(path):
    m = load_mesh_file(path, "corpus", "mesh")
    return m.vertices, m.faces


def test_double_sided_sheet_keeps_both_sides(device, corpus):
    """Every level of a plate and its opposite-winding twin faces both ways with equal area."""
    mesh, levels = corpus_levels(corpus["twins.obj"], device)
    for lv in [mesh] + levels:
        t = lv.vertices[lv.faces]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]) / 2
        up, down = n[n[:, 1] > 0, 1].sum(), -n[n[:, 1] < 0, 1].sum()
        assert up == pytest.approx(down, rel=1e-6) and up == pytest.approx(1.0, rel=lod.AREA_TOLERANCE)


def test_a_level_that_drops_faces_is_rejected(device):
    """The measurement itself: a 'level' that is the full mesh less a quarter of its faces, its
    vertices all kept, measures far from the full mesh (the old vertex-only measure said 0)."""
    from epr.generators import generate_mesh
    v, f = generate_mesh("sphere", {"radius": 1.0, "subdivisions": 3})
    full = lod.SurfaceSamples(v, f)
    holed = lod.SurfaceSamples(v, f[: 3 * len(f) // 4], full.spacing)
    assert full.distance_to(holed, device) > 0.1  # the hole's middle is far from what is left
    assert holed.distance_to(full, device) < 1e-5  # what is left is on the full surface
    flipped = lod.SurfaceSamples(v, np.concatenate([f[: len(f) // 2], f[len(f) // 2:, ::-1]]), full.spacing)
    assert flipped.distance_to(full, device) == np.inf  # half the surface faces the wrong way


def test_levels_do_not_depend_on_the_files_units(device, corpus):
    """The knot in millimetres, metres and tens of kilometres gets the same levels, scaled: the
    decimator works in units of the mesh's radius."""
    got = {}
    for name in ("knot.obj", "tiny.obj", "huge.obj"):
        mesh, levels = corpus_levels(corpus[name], device)
        got[name] = ([len(lv.faces) for lv in levels], [lv.error / mesh.bounding_radius for lv in levels])
    assert got["knot.obj"][0] and got["tiny.obj"][0] == got["knot.obj"][0] == got["huge.obj"][0]
    np.testing.assert_allclose(got["tiny.obj"][1], got["knot.obj"][1], rtol=1e-4)
    np.testing.assert_allclose(got["huge.obj"][1], got["knot.obj"][1], rtol=1e-4)
