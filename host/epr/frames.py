"""Rendering sequences: one frame to its files, the same way in-process and on a cluster.

A frame's image is written atomically (temporary name, then rename) and then its stats as a
sidecar `DIR/.epr/<image name>.json`, also atomically; a frame is complete when both exist and
agree, which is what `--resume` checks. Workers of a cluster call the same `render_frame`.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass

from . import output


@dataclass(frozen=True)
class FrameJob:
    """Everything needed to render frames of one sequence (picklable, for cluster workers)."""

    scene: str                  # the scene file (resolved path)
    config: object              # RenderConfig
    size: tuple | None          # (W, H) or None: the scene's camera resolution
    device: str | None          # device spec (None: PYOPENCL_CTX, else GPU, else PoCL)
    out_pattern: str            # output image path, with a %04d field for sequences
    cube_dir: str | None = None  # also write cube-map cross images here

    def image_path(self, frame: int) -> str:
        return output.frame_path(self.out_pattern, frame)


def sidecar_path(image_path: str) -> str:
    d, name = os.path.split(os.fspath(image_path))
    return os.path.join(d, ".epr", name + ".json")


def frame_done(job: FrameJob, frame: int) -> dict | None:
    """The stats of `frame` if its image and stats sidecar both exist and agree, else None."""
    path = job.image_path(frame)
    side = sidecar_path(path)
    if not (os.path.isfile(path) and os.path.isfile(side)):
        return None
    try:
        with open(side, encoding="utf-8") as f:
            st = json.load(f)
    except (OSError, ValueError):
        return None
    if not isinstance(st, dict) or st.get("frame") != frame or st.get("output") != path:
        return None
    if os.path.getsize(path) != st.get("output_bytes"):
        return None
    return st


def stale_temp_files(job: FrameJob) -> list[str]:
    """Temporary files an interrupted run of `job` left (an image, a sidecar or a cube cross
    under its `.<name>.tmp-<pid><ext>` name), for --resume to remove: only names this job's
    outputs can have."""
    image_dir = os.path.dirname(os.path.abspath(job.out_pattern))
    images = output.frame_regex(job.out_pattern)
    found = output.stale_temp_files(image_dir, images.fullmatch)
    found += output.stale_temp_files(os.path.join(image_dir, ".epr"),
                                     lambda n: n.endswith(".json") and images.fullmatch(n[:-5]) is not None)
    if job.cube_dir is not None:
        found += output.stale_temp_files(job.cube_dir, _CUBE_NAME.fullmatch)
    return found


_CUBE_NAME = re.compile(r"cube_\d{4,}_\d+_[A-Za-z0-9._-]+\.png")


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._") or "reflector"


def cube_paths(cube_dir: str, frame: int, scene) -> list[str]:
    """The cross image of each reflector at `frame`: DIR/cube_<frame>_<slot>_<name>.png."""
    return [os.path.join(cube_dir, f"cube_{frame:04d}_{k}_{_safe_name(scene.objects[i].name)}.png")
            for k, i in enumerate(scene.reflectors)]


def render_frame(renderer, job: FrameJob, frame: int, video=None, extra: dict | None = None) -> dict:
    """Render `frame`, write its image (and cube crosses), then its stats sidecar (with `extra`'s
    fields added); its stats. With `video` (an epr.export.VideoWriter) the image goes to the
    video instead (no sidecar: a video is one file, written whole or not at all)."""
    f = renderer.render(frame, read_cubemaps=job.cube_dir is not None)
    return write_frame(renderer.scene, job, frame, f, video, extra)


def write_frame(scene, job: FrameJob, frame: int, f, video=None, extra: dict | None = None) -> dict:
    """render_frame's writing half: the rendered Frame `f`'s files, then its stats."""
    want_cubes = job.cube_dir is not None
    path = job.image_path(frame)
    if video is not None:
        video.write(f.image)
    else:
        output.write_image(path, f.image)
    st = dict(f.stats)
    st["output"] = path
    if extra:
        st.update(extra)
    if want_cubes:
        written = []
        for cpath, words in zip(cube_paths(job.cube_dir, frame, scene), f.cubemaps):
            if words.shape[-1] == 0:  # no cube map this frame (adaptive: off screen)
                continue
            output.write_cubemap_cross(cpath, words)
            written.append(cpath)
        st["cubemap_files"] = written
    if video is not None:
        st["video_frame"] = video.frames - 1
        return st
    st["output_bytes"] = os.path.getsize(path)
    output.write_json(sidecar_path(path), st, indent=None)  # read by frame_done, not by people
    return st


class BackgroundWriter:
    """Runs a sequence's writes on one thread while the next frames render, in order.

    `submit(fn, *args)` queues a write (it waits while `depth` writes are already waiting: a
    slow disk holds the renderer back rather than frames piling up in memory); `completed()`
    hands back the results of the writes finished so far, in submission order, and `finish()`
    waits for the rest. The first write that fails stops the rest (nothing queued after it is
    written) and its exception is raised in the caller's thread by the next submit, completed
    or finish, so it reaches the user as any error does. Each write is atomic on its own
    (output.write_image, write_json), so a failure or an interrupt leaves no half-written file.
    Leaving the `with` block early (an exception) drops the queued writes and waits only for
    the one being written."""

    def __init__(self, depth: int = 2):
        import queue
        import threading
        self._queue = queue.Queue(maxsize=max(int(depth), 1))
        self._done = queue.Queue()
        self._error = None
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="epr-frame-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            if self._error is not None or self._stop:
                continue  # after a failure (or an abandoned run) nothing more is written
            fn, args = item
            try:
                self._done.put(fn(*args))
            except BaseException as e:  # handed to the caller's thread
                self._error = e

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    def submit(self, fn, *args) -> None:
        self._raise()
        self._queue.put((fn, args))

    def completed(self) -> list:
        self._raise()
        out = []
        while not self._done.empty():
            out.append(self._done.get())
        return out

    def finish(self) -> list:
        """Wait for every queued write; their results (those completed() has not handed back)."""
        self._queue.put(None)
        self._thread.join()
        self._raise()
        return self.completed()

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if self._thread.is_alive():
            self._stop = True  # drop what is queued; the write in progress completes (atomic)
            self._queue.put(None)
            self._thread.join()
        return False
