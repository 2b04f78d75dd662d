"""epr driven the way a game or simulation drives its renderer backend.

The program owns the world: it builds the scene from meshes it holds (trimesh objects), moves
its own camera along a path of its own, and simulates a mirror ball bouncing on the floor. Each
frame it hands epr the camera and the ball's pose and gets the frame and the cube maps back on
the device (`Frame.device_cubemaps`: the atlas buffer, no copy, and each map's offset and
resolution in it). Only the frames it saves are read back to the host: the image as PNG, the
ball's cube map as KTX2 (colour and distance) and as an OpenEXR cube-face map.

    python examples/engine_loop.py --frames 120 --out out/engine
    python examples/engine_loop.py --frames 240 --video out/engine.mp4   # also a video of every frame
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np
import trimesh

import epr
from epr import export, output

GRAVITY = 9.81        # m/s^2
RESTITUTION = 0.85    # the ball keeps this much of its speed at each bounce
BALL_RADIUS = 0.35
DT = 1.0 / 30.0       # seconds a frame


def build_scene(size):
    """A room with a floor, a few crates and a pillar, and the mirror ball (meshes from trimesh)."""
    b = epr.SceneBuilder(source="engine_loop")
    room = trimesh.creation.box((10.0, 4.0, 10.0))
    room.invert()  # seen from inside
    b.add(room, name="room", color=(0.80, 0.77, 0.70), smooth=False, translate=(0, 2.0, 0))
    b.add(trimesh.creation.box((9.9, 0.02, 9.9)), name="floor", color=(0.40, 0.30, 0.22), smooth=False)
    crate = trimesh.creation.box((0.8, 0.8, 0.8))
    for i, (x, z, c) in enumerate([(-2.0, -1.5, (0.8, 0.2, 0.1)), (2.2, -0.8, (0.1, 0.3, 0.8)),
                                   (0.5, 2.4, (0.2, 0.7, 0.25))]):
        b.add(crate, name=f"crate{i}", color=c, smooth=False, translate=(x, 0.4, z), rotate=(0, 20 * i, 0))
    b.add(trimesh.creation.cylinder(radius=0.25, height=3.0, sections=24), name="pillar",
          color=(0.9, 0.9, 0.85), translate=(-1.2, 1.5, 1.8), rotate=(90, 0, 0))
    b.add(trimesh.creation.icosphere(subdivisions=3, radius=BALL_RADIUS), name="ball", reflective=True,
          color=(0.95, 0.95, 1.0))
    b.camera(eye=(0, 1.6, 4), target=(0, 0.8, 0), fov=55, resolution=size)
    b.light(position=(1.5, 3.6, 1.0), ambient=0.25)
    return b.build()


class Ball:
    """A ball bouncing on the floor and drifting across the room (explicit Euler, one step a frame)."""

    def __init__(self):
        self.p = np.array([-1.5, 2.2, 0.0])
        self.v = np.array([0.9, 0.0, 0.35])

    def step(self, dt):
        self.v[1] -= GRAVITY * dt
        self.p += self.v * dt
        if self.p[1] < BALL_RADIUS:  # bounce off the floor
            self.p[1] = BALL_RADIUS + (BALL_RADIUS - self.p[1])
            self.v[1] = -self.v[1] * RESTITUTION
        for axis in (0, 2):  # and off the walls
            if abs(self.p[axis]) > 4.5:
                self.v[axis] = -self.v[axis]

    def pose(self):
        m = np.eye(4)
        m[:3, 3] = self.p
        return m


def camera_at(t, size):
    """The program's own camera path: a slow dolly around the room, looking at its middle."""
    a = 0.35 * t
    eye = (3.6 * math.sin(a), 1.5 + 0.3 * math.sin(0.7 * t), 3.6 * math.cos(a))
    return epr.Camera(eye=eye, target=(0.0, 0.7, 0.0), fov=55, size=size)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--size", default="480x270", help="WxH")
    ap.add_argument("--technique", default="epr", choices=("mvr", "vir", "epr"))
    ap.add_argument("--cube-res", type=int, default=128)
    ap.add_argument("--save-every", type=int, default=30, help="read back and save every Nth frame")
    ap.add_argument("--out", default="out/engine")
    ap.add_argument("--video", default=None, help="also stream every frame to this .mp4")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.lower().split("x"))
    scene = build_scene((w, h))
    renderer = epr.Renderer(scene, technique=args.technique, cube_res=args.cube_res)
    ball = Ball()
    os.makedirs(args.out, exist_ok=True)
    video = export.VideoWriter(args.video, fps=1.0 / DT) if args.video else None
    saved, read_back, ms = [], 0, []
    try:
        for i in range(args.frames):
            t = i * DT
            save = args.save_every > 0 and i % args.save_every == 0
            t0 = time.perf_counter()
            # whole cube maps: the engine samples them itself (epr's own read mask would draw only
            # the texels epr's image reads)
            frame = renderer.render(i, camera=camera_at(t, (w, h)), poses={"ball": ball.pose()},
                                    whole_cubemaps=True)
            ms.append((time.perf_counter() - t0) * 1e3)
            maps = frame.device_cubemaps      # on the device: maps.words (pyopencl), maps.slots
            if video is not None:
                video.write(frame.image)
            if save:
                base = os.path.join(args.out, f"frame_{i:04d}")
                output.write_image(base + ".png", frame.image)
                k = [s.name for s in maps.slots].index("ball")
                words = maps.read(k)          # the one readback of this frame
                read_back += 1
                files = export.write_cubemap_ktx2(base + "_ball", words)
                files.append(export.write_cubemap_exr(base + "_ball.exr", words))
                saved.append({"frame": i, "image": base + ".png", "cubemap": files,
                              "ball": ball.p.tolist(), "cube_res": maps.slots[k].res})
            ball.step(DT)
    except BaseException:
        if video is not None:
            video.abort()
        raise
    if video is not None:
        video.close()
    summary = {"frames": args.frames, "saved": saved, "cube_maps_read_back": read_back,
               "median_ms_per_frame": float(np.median(ms)) if ms else None, "technique": args.technique,
               "device": renderer.device.caps.name}
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    return summary


if __name__ == "__main__":
    s = main()
    print(f"{s['frames']} frames, {len(s['saved'])} saved, median {s['median_ms_per_frame']:.1f} ms/frame "
          f"({s['technique']}, {s['device']})", file=sys.stderr)
