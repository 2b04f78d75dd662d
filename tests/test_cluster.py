"""Rendering on a Dask LocalCluster of 2 worker processes gives the in-process frames, bit for
bit, survives a worker killed mid-run, and resumes an interrupted run without redoing frames."""

import os
import signal
import threading
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

import epr  # noqa: E402
from epr.cluster import render_on_cluster  # noqa: E402
from epr.config import RenderConfig  # noqa: E402
from epr.frames import FrameJob, frame_done, render_frame, sidecar_path  # noqa: E402

FRAMES = 12
SIZE = (96, 72)


def read_exr(path):
    import OpenImageIO as oiio
    buf = oiio.ImageBuf(path)
    assert not buf.has_error, buf.geterror()
    return buf.get_pixels(oiio.FLOAT)


def make_job(tmp_path, name, technique="epr", cube_res=32):
    scene = epr.load_scene("default")
    config = RenderConfig(technique=technique, cube_res=cube_res).validated()
    return FrameJob(scene=str(scene.source), config=config, size=SIZE, device=None,
                    out_pattern=str(tmp_path / name / "f_%04d.exr"))


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The 12 frames rendered in this process."""
    tmp = tmp_path_factory.mktemp("inproc")
    job = make_job(tmp, "ref")
    r = epr.Renderer(epr.load_scene(job.scene), device=None, size=job.size, config=job.config)
    stats = [render_frame(r, job, f) for f in range(FRAMES)]
    return job, [read_exr(job.image_path(f)) for f in range(FRAMES)], stats


def test_cluster_frames_identical_to_in_process(client, reference, tmp_path):
    ref_job, ref_images, ref_stats = reference
    job = make_job(tmp_path, "cluster")
    stats = render_on_cluster(job, range(FRAMES), client, chunk_size=2)
    assert [s["frame"] for s in stats] == list(range(FRAMES))  # merged in frame order
    assert len({s["worker"] for s in stats}) == 2, "both workers should have rendered chunks"
    for f in range(FRAMES):
        assert np.array_equal(read_exr(job.image_path(f)), ref_images[f]), f"frame {f} differs"
        assert stats[f]["points"] == ref_stats[f]["points"]


def test_resume_renders_only_missing_frames(client, reference, tmp_path):
    _, ref_images, _ = reference
    job = make_job(tmp_path, "resume")
    # an "interrupted" run: frames 0-4 complete, frame 5's image written but not its stats,
    # frame 6 left only as a temporary file (what an interrupted atomic write leaves)
    r = epr.Renderer(epr.load_scene(job.scene), size=job.size, config=job.config)
    for f in range(5):
        render_frame(r, job, f)
    render_frame(r, job, 5)
    os.remove(sidecar_path(job.image_path(5)))
    tmp6 = os.path.join(os.path.dirname(job.image_path(6)), ".f_0006.exr.tmp-1.exr")
    with open(tmp6, "wb") as fh:
        fh.write(b"truncated")
    before = {f: os.stat(job.image_path(f)).st_mtime_ns for f in range(5)}
    stats = render_on_cluster(job, range(FRAMES), client, resume=True, chunk_size=1)
    rerendered = sorted(s["frame"] for s in stats if "worker" in s)
    assert rerendered == list(range(5, FRAMES))
    assert all(os.stat(job.image_path(f)).st_mtime_ns == before[f] for f in range(5))
    for f in range(FRAMES):
        assert frame_done(job, f) is not None
        assert np.array_equal(read_exr(job.image_path(f)), ref_images[f])


def test_worker_killed_mid_run_loses_no_frame(client, tmp_path):
    """Runs last in this module: it kills one of the shared cluster's workers (the nanny
    restarts it)."""
    # heavier frames (VIR's points at 256^2): the kill lands mid-run even where frames are fast
    # (Intel's runtime on an idle machine finished all twelve of 32^2 before it)
    job = make_job(tmp_path, "killed", technique="vir", cube_res=256)
    pids = client.run(os.getpid)
    result, error = {}, []

    def run():
        try:
            result["stats"] = render_on_cluster(job, range(FRAMES), client, chunk_size=1)
        except Exception as e:  # pragma: no cover - reported below
            error.append(e)

    t = threading.Thread(target=run)
    t.start()
    # wait until the first frame is complete, then kill a worker that is still busy
    deadline = time.time() + 120
    while time.time() < deadline and frame_done(job, 0) is None and not error:
        time.sleep(0.05)
    victim = sorted(pids.values())[0]
    os.kill(victim, signal.SIGKILL)
    done_at_kill = sum(frame_done(job, f) is not None for f in range(FRAMES))
    assert done_at_kill < FRAMES, "the run finished before the kill: make the frames heavier"
    t.join(timeout=300)
    assert not error, error
    stats = result["stats"]
    assert [s["frame"] for s in stats] == list(range(FRAMES))
    vir_ref = make_job(tmp_path, "vir_ref", technique="vir", cube_res=256)
    r = epr.Renderer(epr.load_scene(vir_ref.scene), size=vir_ref.size, config=vir_ref.config)
    for f in range(FRAMES):
        render_frame(r, vir_ref, f)
        assert np.array_equal(read_exr(job.image_path(f)), read_exr(vir_ref.image_path(f))), f"frame {f} differs"
