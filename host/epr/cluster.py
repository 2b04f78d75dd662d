"""Rendering a sequence on a Dask cluster (the optional `cluster` extra).

The frames are split into chunks, each a Dask task. A worker keeps one Renderer per job for
its whole life (its own OpenCL context, programs built once) and writes each frame's image and
stats sidecar itself, atomically; the driver merges the stats in frame order. A failed chunk is
retried; the chunks of a worker that dies are rerun elsewhere by the scheduler; frames already
complete are never rendered twice with --resume. A GPU device is a Dask resource ("GPU"), so
one task at a time uses it.
"""

from __future__ import annotations

import math
import os

from .errors import InputError
from .frames import FrameJob, frame_done, render_frame

RETRIES = 3  # a chunk that raises is tried again this many times

_worker_renderers: dict = {}  # per worker process: job -> Renderer, for the worker's life


def _renderer(job: FrameJob):
    r = _worker_renderers.get(job)
    if r is None:
        from .renderer import Renderer
        from .scene import load_scene
        scene = load_scene(job.scene)
        r = _worker_renderers[job] = Renderer(scene, device=job.device, size=job.size, config=job.config)
    return r


def render_chunk(job: FrameJob, frames: list[int]) -> list[dict]:
    """Worker side: render `frames`, skipping any a previous attempt completed."""
    import socket
    r = _renderer(job)
    out = []
    for frame in frames:
        st = frame_done(job, frame) or render_frame(r, job, frame)
        st = dict(st, worker=f"{socket.gethostname()}:{os.getpid()}")
        out.append(st)
    return out


def parse_cluster(spec: str):
    """'local' / 'local:N' -> ('local', N or None); anything else is a scheduler address."""
    if spec == "local" or spec.startswith("local:"):
        n = spec.partition(":")[2]
        if n and (not n.isdigit() or int(n) < 1):
            raise InputError("--cluster", f"expected local or local:N with N >= 1 workers, got {spec!r}")
        return "local", (int(n) if n else None)
    if not spec or spec.startswith("-"):
        raise InputError("--cluster", f"expected local[:N] or a scheduler address, got {spec!r}")
    return "address", spec


def _import_dask():
    try:
        import distributed  # noqa: F401
    except ModuleNotFoundError:
        raise InputError("--cluster", "Dask is not installed; install the extra: pip install -e '.[cluster]'") \
            from None
    return distributed


def open_client(spec: str, uses_gpu: bool):
    """A Dask client for `spec` (starting a LocalCluster of worker processes for local[:N])."""
    distributed = _import_dask()
    kind, arg = parse_cluster(spec)
    if kind == "local":
        n = arg or max(1, os.cpu_count() or 1)
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           dashboard_address=None,
                                           resources={"GPU": 1} if uses_gpu else None)
        return distributed.Client(cluster), cluster
    try:
        return distributed.Client(arg, timeout="10s"), None
    except (OSError, TimeoutError) as e:
        raise InputError("--cluster", f"cannot reach a Dask scheduler at {arg!r}: {e}") from None


def render_on_cluster(job: FrameJob, frames, client, *, resume: bool = False, chunk_size: int | None = None,
                      uses_gpu: bool = False, progress=None) -> list[dict]:
    """Render `frames` of `job` on `client`'s cluster; stats per frame, in frame order."""
    from distributed import as_completed

    frames = list(frames)
    done = {f: st for f in frames if resume and (st := frame_done(job, f)) is not None}
    todo = [f for f in frames if f not in done]
    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    size = chunk_size or max(1, math.ceil(len(todo) / (4 * n_workers)))
    chunks = [todo[i:i + size] for i in range(0, len(todo), size)]
    resources = {"GPU": 1} if uses_gpu else None
    futures = [client.submit(render_chunk, job, c, key=f"epr-render-{c[0]}-{c[-1]}-{os.getpid()}",
                             retries=RETRIES, pure=False, resources=resources) for c in chunks]
    results = dict(done)
    if progress is not None:
        progress.update(len(done))
    try:
        for fut in as_completed(futures):
            for st in fut.result():
                results[st["frame"]] = st
            if progress is not None:
                progress.update(len(fut.result()))
    finally:
        for fut in futures:
            fut.cancel()
    return [results[f] for f in frames]
