"""The host's work that needs no device result runs while the device does (techniques.HostWork):
the next animation frame's input made ahead, EPR's level report made during its count. Neither
may change a frame: a frame rendered after its predecessor is the same bits as one rendered
alone, and a scene changed between the two frames is rendered as changed."""

from __future__ import annotations

import numpy as np
import pytest

import epr
from epr.techniques import HostWork

SIZE = (64, 48)
KNOBS = dict(adaptive=True, min_cube_res=8, max_cube_res=64)


def _scene():
    return epr.load_scene("default", camera={"resolution": list(SIZE)})


def _same(a, b):
    np.testing.assert_array_equal(a.image.view(np.uint32), b.image.view(np.uint32))
    for x, y in zip(a.cubemaps, b.cubemaps):
        np.testing.assert_array_equal(x, y)


def test_host_work_runs_each_job_once_in_order():
    work, ran = HostWork(), []

    class Queue:  # records the flush, which must come before the jobs
        def flush(self):
            ran.append("flush")

    work.add(lambda: ran.append(1))
    work.add(lambda: ran.append(2))
    work.run(Queue())
    work.run(Queue())  # a later wait: nothing left
    assert [x for x in ran if x != "flush"] == [1, 2]
    assert ran[0] == "flush"


@pytest.mark.parametrize("technique", ["mvr", "epr"])
def test_a_frame_after_its_predecessor_is_the_frame_alone(device, technique):
    scene = _scene()
    r = epr.Renderer(scene, technique, 32, device=device, **KNOBS)
    r.render(3)
    calls = []
    real = scene.frame_input
    scene.frame_input = lambda f: calls.append(f) or real(f)  # (an instance attribute: the renderer still sees a Scene)
    after = r.render(4)
    # frame 4's input was made during frame 3; frame 4 makes frame 5's
    assert calls == [5]
    alone = epr.Renderer(_scene(), technique, 32, device=device, **KNOBS).render(4)
    _same(after, alone)
    if technique == "epr":
        assert after.stats["lod"] == alone.stats["lod"] and after.stats["lod"]


@pytest.mark.parametrize("change", ["pose", "orbit", "spin"])
def test_a_scene_changed_between_frames_is_rendered_as_changed(device, change):
    scene = _scene()
    r = epr.Renderer(scene, "epr", 32, device=device, **KNOBS)
    r.render(3)  # made frame 4's input from the scene as it was

    def edit(s):
        if change == "pose":
            k = s.reflectors[0]
            s.objects[k].translate = s.objects[k].translate + np.array([0.05, 0.0, 0.0])
        elif change == "orbit":
            s.camera.orbit.radius *= 0.9
        else:
            s.animation.spin += 0.5

    unchanged = epr.Renderer(_scene(), "epr", 32, device=device, **KNOBS).render(4)
    edit(scene)
    after = r.render(4)
    fresh = _scene()
    edit(fresh)
    _same(after, epr.Renderer(fresh, "epr", 32, device=device, **KNOBS).render(4))
    assert not np.array_equal(after.image, unchanged.image), "the change must show in the frame"


def test_a_caller_driven_frame_makes_nothing_ahead(device):
    scene = _scene()
    r = epr.Renderer(scene, "mvr", 32, device=device, **KNOBS)
    eye, target = scene.eye(2)
    r.render(2, camera=epr.Camera(eye=eye, target=target), poses=scene.model_matrices(2))
    assert "_next_input" not in r.__dict__
