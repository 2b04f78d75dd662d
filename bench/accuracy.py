"""Accuracy against exact reflections: technique x lookup x view.

    python bench/accuracy.py --runs 3 --json bench/out/accuracy.json

Views: Table 1's frame (breakfast, 20 reflectors, size 0.1, 512x288, adaptive <= 512, frame 0), the
same at 1024x576 (table1-1024), and a close-up (camera orbit radius 1.2, height 1.9, target
(0, 1.9, -1), 1024x576, same settings). Lookups: LOOKUP[:STEPS][+bilinear] (the search's steps;
the seamless bilinear filter, else the nearest texel).
References per view: `raytrace` (exact one-bounce reflections with epr's shading, Embree) and
`ideal` (a ray per cube-map texel through epr's composite, with the row's lookup). Errors are over
the mirror pixels (the eye pass's pixels on reflectors, the same for every technique): FLIP
(flip-evaluator, LDR, on the sRGB image; the map's mean over those pixels) and MAE (linear RGB).
Frame time: wall ms of `render(camera=...)` (the caller path: EPR's read mask on, no readback),
median of --runs frames per row, rows interleaved run by run after one warm-up frame each.
Prints a Markdown table; --json writes the rows.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

import epr
from epr_bench import common as bc

VIEWS = {
    "table1": ({}, (512, 288)),
    "table1-1024": ({}, (1024, 576)),
    "closeup": ({"orbit": {"radius": 1.2, "height": 1.9, "target": [0.0, 1.9, -1.0]}}, (1024, 576)),
}
TECHNIQUES = ("mvr", "vir", "epr")


def flip_map(ref, img):
    import flip_evaluator
    fmap, _, _ = flip_evaluator.evaluate(bc.to_srgb(ref), bc.to_srgb(img), "LDR", applyMagma=False)
    return fmap


def parse_lookup(spec):
    """LOOKUP[:STEPS][+bilinear] -> (lookup, steps, filter)."""
    spec, _, filt = spec.partition("+")
    lk, _, steps = spec.partition(":")
    return lk, int(steps) if steps else 16, filt or "nearest"


def lookup_name(lk, steps, filt):
    return lk + (f":{steps}" if lk == "distance" else "") + ("+bilinear" if filt == "bilinear" else "")


def view_setup(view, reflectors, size_knob):
    """View `view` of VIEWS on the breakfast room: (scene, its frame-0 camera, the renderers' common
    keywords: adaptive maps up to 512², the view's eye size)."""
    cam_over, size = VIEWS[view]
    scene = epr.load_scene("breakfast", generator={"reflectors": reflectors, "size": size_knob},
                           **({"camera": cam_over} if cam_over else {}))
    camera = epr.Camera(*scene.eye(0), fov=scene.camera.fov)
    return scene, camera, dict(adaptive=True, max_cube_res=512, size=size)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--views", default="table1,closeup")
    ap.add_argument("--lookups", default="nearest,distance:8,distance:16,nearest+bilinear,distance:16+bilinear")
    ap.add_argument("--reflectors", type=int, default=20)
    ap.add_argument("--size-knob", type=float, default=0.1)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    lookups = [parse_lookup(s) for s in a.lookups.split(",")]
    rows, dev_name = [], None
    for view in a.views.split(","):
        scene, camera, kw = view_setup(view, a.reflectors, a.size_knob)
        exact = epr.Renderer(scene, "raytrace", **kw)
        t0 = time.perf_counter()
        ref = exact.render(camera=camera)
        exact_ms = (time.perf_counter() - t0) * 1e3
        renderers = {}
        for tech in TECHNIQUES:
            for lk, steps, filt in lookups:
                renderers[(tech, lk, steps, filt)] = epr.Renderer(scene, tech, lookup=lk, lookup_steps=steps,
                                                                  lookup_filter=filt, **kw)
        ideal = {(lk, steps, filt): epr.Renderer(scene, "ideal", lookup=lk, lookup_steps=steps, lookup_filter=filt,
                                                 **kw).render(camera=camera)
                 for lk, steps, filt in lookups}
        first = next(iter(renderers.values()))
        dev_name = first.device.caps.name
        images, times = {}, {k: [] for k in renderers}
        for k, r in renderers.items():  # warm-up (program builds, first launches), and the image
            images[k] = r.render(camera=camera).image
        mirror = first.eye.read_lookups() != 0xFFFFFFFF
        for run in range(a.runs):  # interleaved, order rotated run by run
            keys = list(renderers)
            keys = keys[run % len(keys):] + keys[:run % len(keys)]
            for k in keys:
                t0 = time.perf_counter()
                f = renderers[k].render(camera=camera)
                times[k].append((time.perf_counter() - t0) * 1e3)
                assert np.array_equal(f.image, images[k])
        fm_ideal = {}
        for (lk, steps, filt), f in ideal.items():
            fm_ideal[(lk, steps, filt)] = f.image
            rows.append({"view": view, "technique": "ideal", "lookup": lk, "steps": steps, "filter": filt,
                         "mirror_pixels": int(mirror.sum()),
                         "flip_exact": float(flip_map(ref.image, f.image)[mirror].mean()),
                         "mae_exact": float(np.abs(ref.image - f.image)[mirror].mean()),
                         "flip_ideal": 0.0, "mae_ideal": 0.0, "wall_ms": None})
        for (tech, lk, steps, filt), img in images.items():
            ide = fm_ideal[(lk, steps, filt)]
            rows.append({"view": view, "technique": tech, "lookup": lk, "steps": steps, "filter": filt,
                         "mirror_pixels": int(mirror.sum()),
                         "flip_exact": float(flip_map(ref.image, img)[mirror].mean()),
                         "mae_exact": float(np.abs(ref.image - img)[mirror].mean()),
                         "flip_ideal": float(flip_map(ide, img)[mirror].mean()),
                         "mae_ideal": float(np.abs(ide - img)[mirror].mean()),
                         "wall_ms": statistics.median(times[(tech, lk, steps, filt)])})
        rows.append({"view": view, "technique": "raytrace", "lookup": "-", "steps": 0, "filter": "-",
                     "mirror_pixels": int(mirror.sum()), "flip_exact": 0.0, "mae_exact": 0.0,
                     "flip_ideal": None, "mae_ideal": None, "wall_ms": exact_ms})
    env = bc.environment(first.device)
    print(f"Device: {dev_name}; {env['date']}; median of {a.runs} interleaved frames per row (wall ms, "
          "render(camera=...)); raytrace: one frame, Embree on the host.\n")
    print("| view | technique | lookup | mirror px | FLIP vs exact | MAE vs exact | FLIP vs ideal | MAE vs ideal "
          "| wall ms |")
    print("|---|---|---|---|---|---|---|---|---|")
    f4 = lambda v: "—" if v is None else f"{v:.4f}"
    for r in rows:
        lk = lookup_name(r["lookup"], r["steps"], r["filter"]) if r["technique"] != "raytrace" else "-"
        ms = "—" if r["wall_ms"] is None else f"{r['wall_ms']:.1f}"
        print(f"| {r['view']} | {r['technique']} | {lk} | {r['mirror_pixels']} | {f4(r['flip_exact'])} | "
              f"{f4(r['mae_exact'])} | {f4(r['flip_ideal'])} | {f4(r['mae_ideal'])} | {ms} |")
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w") as fh:
            json.dump({"env": env, "runs": a.runs, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
