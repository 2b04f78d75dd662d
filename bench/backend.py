"""Backend use, per frame: the caller's camera and poses vs the scene's own animation, and cube
maps handed over on the device vs read back to the host.

    python bench/backend.py --scene default --size 320x240 --cube-res 128 --frames 24 --warmup 3

One renderer per technique; every frame index runs every variant, in an order rotated frame by
frame (so machine drift hits all alike), after `--warmup` frames that are not timed:

- animation: `render(t, read_cubemaps=False)`, the scene's own camera and poses;
- caller: `render(camera=Camera(eye, target, fov), poses=Poses(matrices))`, both built and
  checked inside the timed call (the same camera and matrices as the animation's; verified to
  give the same image bits before timing);
- handed over: `render(camera, poses, whole_cubemaps=True)`: whole cube maps, left on the device
  (`Frame.device_cubemaps`, no copy);
- read back: `render(camera, poses, read_cubemaps=True)`: whole cube maps and the eye buffer read
  back into numpy (what `render(t)` did for every frame before).

Wall ms is the call's own (`time.perf_counter`, the image readback included); device ms the sum of
the frame's OpenCL profiling events (`stats["total_ms"]`). Prints a Markdown table; --json writes
the raw per-frame figures.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

import epr

VARIANTS = ("animation", "caller", "handed over", "read back")


def run(args) -> dict:
    w, h = (int(x) for x in args.size.lower().split("x"))
    scene = epr.load_scene(args.scene, **({"generator": {"reflectors": args.reflectors, "size": args.gen_size}}
                                          if args.scene == "breakfast" else {}))
    out = {"env": {"device": None, "host": platform.node(), "python": platform.python_version(),
                   "cpu_count": os.cpu_count()},
           "args": vars(args), "techniques": {}}
    for tech in args.techniques.split(","):
        r = epr.Renderer(scene, tech, args.cube_res, size=(w, h))
        out["env"]["device"] = r.device.caps.describe()

        def inputs(f):
            eye, target = scene.eye(f)
            return eye.tolist(), target.tolist(), scene.model_matrices(f)

        def call(variant, f, pre):
            eye, target, mats = pre
            t0 = time.perf_counter()
            if variant == "animation":
                fr = r.render(f, read_cubemaps=False)
            else:
                cam = epr.Camera(eye=eye, target=target, fov=scene.camera.fov)
                poses = epr.Poses(mats, origin="center")
                if variant == "caller":
                    fr = r.render(f, camera=cam, poses=poses)
                elif variant == "handed over":
                    fr = r.render(f, camera=cam, poses=poses, whole_cubemaps=True)
                    _ = fr.device_cubemaps.words  # what a caller takes: the atlas, on the device
                else:
                    fr = r.render(f, camera=cam, poses=poses, read_cubemaps=True)
            return (time.perf_counter() - t0) * 1e3, fr

        # verify before timing: the caller's inputs give the animation's bits, and the handed-over
        # maps are the read-back ones
        pre = inputs(1)
        a, b = call("animation", 1, pre)[1], call("caller", 1, pre)[1]
        assert np.array_equal(a.image.view(np.uint32), b.image.view(np.uint32)), "caller != animation"
        c, d = call("handed over", 1, pre)[1], None
        handed = c.device_cubemaps.read_all()
        d = call("read back", 1, pre)[1]
        assert all(np.array_equal(x, y) for x, y in zip(handed, d.cubemaps)), "handed over != read back"
        rows = {v: {"wall_ms": [], "device_ms": []} for v in VARIANTS}
        readback_ms, readback_bytes = [], 0
        for i in range(args.warmup + args.frames):
            f = i % scene.animation.frames
            pre = inputs(f)
            order = VARIANTS[i % 4:] + VARIANTS[:i % 4]
            for v in order:
                ms, fr = call(v, f, pre)
                if i >= args.warmup:
                    rows[v]["wall_ms"].append(ms)
                    rows[v]["device_ms"].append(fr.stats["total_ms"])
                if v == "handed over" and i >= args.warmup:
                    t0 = time.perf_counter()
                    maps = fr.device_cubemaps.read_all()  # what reading them back costs on its own
                    readback_ms.append((time.perf_counter() - t0) * 1e3)
                    readback_bytes = sum(m.nbytes for m in maps)
        build_ms = []
        for f in range(args.frames):  # the caller's inputs alone: a Camera and checked Poses
            eye, target, mats = inputs(f)
            t0 = time.perf_counter()
            epr.Camera(eye=eye, target=target, fov=scene.camera.fov)
            epr.Poses(mats, origin="center")
            build_ms.append((time.perf_counter() - t0) * 1e3)
        out["techniques"][tech] = {"rows": rows, "readback_ms": readback_ms, "readback_bytes": readback_bytes,
                                   "build_ms": build_ms,
                                   "triangles": r.geometry.n_triangles, "reflectors": len(scene.reflectors)}
    return out


def table(out) -> str:
    a = out["args"]
    lines = [f"Scene `{a['scene']}`, eye {a['size']}, fixed cube maps {a['cube_res']}², median of "
             f"{a['frames']} frames per variant (after {a['warmup']} warm-up frames), variants interleaved "
             "frame by frame in one process.", "",
             "| technique | variant | wall ms/frame (median) | device ms/frame (median) | vs animation (wall) |",
             "|---|---|---|---|---|"]
    for tech, d in out["techniques"].items():
        med = {v: statistics.median(d["rows"][v]["wall_ms"]) for v in VARIANTS}
        for v in VARIANTS:
            dev = statistics.median(d["rows"][v]["device_ms"])
            lines.append(f"| {tech} | {v} | {med[v]:.2f} | {dev:.2f} | {med[v] / med['animation']:.3f}× |")
        lines.append(f"| {tech} | building and checking Camera + Poses alone | "
                     f"{statistics.median(d['build_ms']):.3f} | — | — |")
        rb = statistics.median(d["readback_ms"])
        lines.append(f"| {tech} | reading every cube map back alone ({d['readback_bytes'] / 2**20:.2f} MiB) | "
                     f"{rb:.2f} | — | — |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="default")
    p.add_argument("--reflectors", type=int, default=5, help="breakfast only")
    p.add_argument("--gen-size", type=float, default=0.05, help="breakfast only")
    p.add_argument("--size", default="320x240")
    p.add_argument("--cube-res", type=int, default=128)
    p.add_argument("--techniques", default="mvr,epr")
    p.add_argument("--frames", type=int, default=24)
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    out = run(args)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    sys.stdout.write(table(out))


if __name__ == "__main__":
    main()
