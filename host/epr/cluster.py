"""Rendering a sequence on a Dask cluster (the optional `cluster` extra).

The frames are split into chunks, each a Dask task. A worker keeps one Renderer per job for
its whole life (its own OpenCL context, programs built once) and writes each frame's image and
stats sidecar itself, atomically; the driver merges the stats in frame order. A failed chunk is
retried; the chunks of a worker that dies are rerun elsewhere by the scheduler; frames already
complete are never rendered twice with --resume. A GPU device is a Dask resource ("GPU"), so
one task at a time uses it.
"""

from __future__ import annotations

import logging
import math
import os
import re
import uuid

from .errors import InputError
from .frames import FrameJob, frame_done, render_frame

RETRIES = 3  # a chunk that raises is tried again this many times
CONNECT_TIMEOUT = "10s"  # how long to wait for a scheduler at an address

_worker_renderers: dict = {}  # per worker process: job -> Renderer, for the worker's life


def _renderer(job: FrameJob):
    r = _worker_renderers.get(job)
    if r is None:
        from .renderer import Renderer
        from .scene import load_scene
        scene = load_scene(job.scene)
        r = _worker_renderers[job] = Renderer(scene, device=job.device, size=job.size, config=job.config)
    return r


def render_chunk(job: FrameJob, frames: list[int], run: str | None = None) -> list[dict]:
    """Worker side: render `frames`, skipping any that a previous attempt of this chunk in the
    same run (`run`: the driver's id, kept in each frame's stats) completed. Frames complete from
    an earlier run are rendered again: the driver leaves them out itself with --resume."""
    import socket
    r = _renderer(job)
    out = []
    for frame in frames:
        st = frame_done(job, frame)
        if st is None or run is None or st.get("run") != run:
            st = render_frame(r, job, frame, extra={"run": run} if run is not None else None)
        st = dict(st, worker=f"{socket.gethostname()}:{os.getpid()}")
        out.append(st)
    return out


MAX_WORKERS = 256       # local:N: worker processes on this machine
MAX_CHUNK = 1_000_000   # --chunk-size: frames a task
# a scheduler address: [scheme://]host[:port] (Dask's default port is 8786)
_ADDRESS = re.compile(r"(?:(?P<scheme>[a-z][a-z0-9+.-]*)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+)"
                      r"(?::(?P<port>[0-9]+))?/?")
_SCHEMES = ("tcp", "tls", "ucx", "ws", "wss")
_ADDRESS_HELP = "expected local, local:N (N worker processes here) or a scheduler address like tcp://host:8786"


def parse_cluster(spec: str):
    """'local' / 'local:N' -> ('local', N or None); '[scheme://]host[:port]' -> ('address', spec).
    Anything else is an InputError naming --cluster (checked without importing Dask)."""
    if not isinstance(spec, str) or not spec.strip():
        raise InputError("--cluster", f"{_ADDRESS_HELP}, got {spec!r}")
    if spec == "local" or spec.startswith("local:"):
        n = spec.partition(":")[2]
        if n and (not n.isdigit() or not 1 <= int(n[:6]) <= MAX_WORKERS or len(n) > 6):
            raise InputError("--cluster", f"expected local or local:N with 1 <= N <= {MAX_WORKERS} worker "
                                          f"processes, got {spec!r}")
        return "local", (int(n) if n else None)
    m = _ADDRESS.fullmatch(spec)
    if m is None:
        raise InputError("--cluster", f"{_ADDRESS_HELP}, got {spec!r}")
    if m.group("scheme") is not None and m.group("scheme") not in _SCHEMES:
        raise InputError("--cluster", f"{spec!r}: unknown protocol {m.group('scheme')!r} "
                                      f"(Dask speaks {', '.join(_SCHEMES)})")
    port = m.group("port")
    if port is not None and not (len(port) <= 5 and 1 <= int(port) <= 65535):
        raise InputError("--cluster", f"{spec!r}: the port must be in [1, 65535], got {port}")
    return "address", spec


def check_chunk_size(chunk_size, source: str = "--chunk-size"):
    """None (chosen from the frames and workers) or an integer in [1, MAX_CHUNK]."""
    if chunk_size is None:
        return None
    if not isinstance(chunk_size, int) or isinstance(chunk_size, bool) or not 1 <= chunk_size <= MAX_CHUNK:
        raise InputError(source, f"frames per cluster task must be an integer in [1, {MAX_CHUNK}], "
                                 f"got {chunk_size!r}")
    return chunk_size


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
        # silence_logs: Dask's start-up chatter (ports taken, dashboards) is nothing a user acts on
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           dashboard_address=None, silence_logs=logging.ERROR,
                                           resources={"GPU": 1} if uses_gpu else None)
        return distributed.Client(cluster), cluster
    try:
        return distributed.Client(arg, timeout=CONNECT_TIMEOUT), None
    except (OSError, TimeoutError, ValueError) as e:
        reason = " ".join(str(e).split()) or type(e).__name__
        raise InputError("--cluster", f"cannot reach a Dask scheduler at {arg!r}: {reason}") from None


def render_on_cluster(job: FrameJob, frames, client, *, resume: bool = False, chunk_size: int | None = None,
                      uses_gpu: bool = False, progress=None) -> list[dict]:
    """Render `frames` of `job` on `client`'s cluster; stats per frame, in frame order."""
    from distributed import as_completed

    check_chunk_size(chunk_size, "chunk_size")
    frames = list(frames)
    done = {f: st for f in frames if resume and (st := frame_done(job, f)) is not None}
    todo = [f for f in frames if f not in done]
    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    size = chunk_size or max(1, math.ceil(len(todo) / (4 * n_workers)))
    chunks = [todo[i:i + size] for i in range(0, len(todo), size)]
    resources = {"GPU": 1} if uses_gpu else None
    run = uuid.uuid4().hex  # this call's frames, told apart on the workers from earlier runs'
    futures = [client.submit(render_chunk, job, c, run, key=f"epr-render-{c[0]}-{c[-1]}-{run[:12]}",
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
