"""Why cube maps stop short of exact reflections: the ideal cube map's error decomposed.

    python bench/accuracy_floor.py --json bench/out/accuracy_floor.json

Views as bench/accuracy.py (Table 1's frame at 512x288, the close-up at 1024x576). Each mirror
pixel (the eye pass's, as accuracy.py) gets one class from its exact one-bounce reflection
(`epr.raytrace.mirror_reflections`, Embree, float64 geometry) and the cube map's center c of its
mirror, first that applies:

- edge: a mirror pixel with a 4-neighbour that is not on the same mirror (its silhouette);
- self: the reflected ray hits the mirror itself (its own cube map leaves it out);
- miss: the reflected ray hits nothing;
- other mirror: it hits another reflector (seen in its diffuse color, as one bounce has it);
- hidden: the point hit is not seen from c (a ray from c toward it hits something else first,
  the mirror left out): no cube map centered at c holds it;
- parallax: seen from c, but the ray from c in the reflected direction hits another triangle
  than the reflected ray (what nearest lookups get wrong; the distance search can fix it);
- same: the ray from c in the reflected direction hits the same triangle.

Rows: the ideal cube map (a ray per texel, epr's lookups and composite) at --scales times each
mirror's adaptive resolution (the renderer's per-mirror choice multiplied; the bench replaces its
`cube_resolutions` on its own renderer), with each of --lookups (accuracy.py's LOOKUP[:STEPS][+bilinear]). Per row: FLIP
(flip-evaluator, LDR, sRGB) and MAE (linear) against exact over the mirror pixels, and per class
its pixel share, its mean FLIP and `fixed`: the mirror pixels' mean FLIP with that class's pixels
replaced by exact ones (FLIP is spatial, so a class's pixels also raise their neighbours'); the
same for the groups of classes no cube map centered at c can get right (GROUPS).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

import epr
from epr.inputs import resolve
from epr.raytrace import WorldGeometry, _Caster, eye_directions, mirror_reflections, trace_image
from epr_bench import common as bc

from accuracy import flip_map, lookup_name, parse_lookup, view_setup

CLASSES = ("edge", "self", "miss", "other mirror", "hidden", "parallax", "same")
# what no cube map centered at c can show (self, hidden; miss is the background either way), and that with the
# silhouette pixels too
GROUPS = {"self+hidden": ("self", "hidden", "miss"), "self+hidden+edge": ("self", "hidden", "miss", "edge")}
NO_LOOKUP = 0xFFFFFFFF


def pixel_classes(scene, inp, eye, exact_image, mirror_mask, centers):
    """(H, W) class index (into CLASSES; -1 off the mirror pixels) of every pixel."""
    width, height = inp.size
    geo = WorldGeometry(scene, np.asarray(inp.models, np.float64), {}, eye)
    basis = inp.camera.basis()
    traced, _ = trace_image(scene, np.asarray(inp.models, np.float64), {}, eye, basis, inp.fov, inp.size)
    assert np.array_equal(traced, exact_image), "the classes' rays are not the reference's"
    dirs = eye_directions(basis, inp.fov, width, height).reshape(-1, 3)
    _, refl = mirror_reflections(geo, dirs)
    obj_of_pixel = np.full(width * height, -1, np.int64)
    obj_of_pixel[refl["pixels"]] = geo.obj[refl["mirror"]]
    cls = np.full(width * height, -1, np.int64)
    hit = refl["hit"]
    hit_obj = np.where(hit >= 0, geo.obj[np.maximum(hit, 0)], -1)
    mobj = geo.obj[refl["mirror"]]
    label = np.full(len(hit), CLASSES.index("same"))
    label[(hit >= 0) & geo.reflective[np.maximum(hit_obj, 0)]] = CLASSES.index("other mirror")
    label[hit < 0] = CLASSES.index("miss")
    label[hit_obj == mobj] = CLASSES.index("self")
    # the rest: seen from the cube's center, or hidden; and the center's ray in the same direction
    refl_index = {int(o): k for k, o in enumerate(scene.reflectors)}
    todo = np.nonzero(label == CLASSES.index("same"))[0]
    for o in np.unique(mobj[todo]):
        sel = todo[mobj[todo] == o]
        c = np.asarray(centers[refl_index[int(o)]], np.float64) - eye
        keep = geo.facing(c)
        keep = keep[geo.obj[keep] != o]
        caster = _Caster(geo, keep, about=c)
        b = np.stack([1.0 - refl["u"][sel] - refl["v"][sel], refl["u"][sel], refl["v"][sel]], axis=1)
        p = (b[:, :, None] * geo.pos[hit[sel]]).sum(axis=1)
        to_p = p - c
        dist = np.linalg.norm(to_p, axis=1)
        seen_tri, seen_t, _, _ = caster.cast(np.broadcast_to(c, to_p.shape), to_p / dist[:, None])
        # seen: the ray toward p stops at p's triangle, or no nearer than p (Embree's float32 t)
        visible = (seen_tri == hit[sel]) | (seen_t >= dist * (1.0 - 1e-5))
        along, _, _, _ = caster.cast(np.broadcast_to(c, to_p.shape), refl["dir"][sel])
        label[sel[~visible]] = CLASSES.index("hidden")
        label[sel[visible & (along != hit[sel])]] = CLASSES.index("parallax")
    cls[refl["pixels"]] = label
    cls = cls.reshape(height, width)
    cls[~mirror_mask] = -1
    obj = obj_of_pixel.reshape(height, width)
    edge = np.zeros_like(mirror_mask)
    pad = np.pad(obj, 1, constant_values=-2)
    for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2)):
        edge |= pad[dy:dy + height, dx:dx + width] != obj
    cls[mirror_mask & edge] = CLASSES.index("edge")
    return cls


def scaled_renderer(scene, scale, **kw):
    """An ideal-cube-map renderer whose adaptive resolutions are `scale` times the renderer's."""
    r = epr.Renderer(scene, "ideal", **kw)
    if scale != 1:
        choose = r.cube_resolutions
        r.cube_resolutions = lambda *a, **k: choose(*a, **k) * scale
    return r


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--views", default="table1,closeup")
    ap.add_argument("--scales", default="1,2,4")
    ap.add_argument("--lookups", default="nearest,distance:16,nearest+bilinear,distance:16+bilinear")
    ap.add_argument("--reflectors", type=int, default=20)
    ap.add_argument("--size-knob", type=float, default=0.1)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    scales = [int(s) for s in a.scales.split(",")]
    lookups = [parse_lookup(s) for s in a.lookups.split(",")]
    rows, env = [], None
    for view in a.views.split(","):
        scene, camera, kw = view_setup(view, a.reflectors, a.size_knob)
        exact = epr.Renderer(scene, "raytrace", **kw).render(camera=camera).image
        base = epr.Renderer(scene, "ideal", **kw)
        base_frame = base.render(camera=camera)
        env = env or bc.environment(base.device)
        mirror = base.eye.read_lookups() != NO_LOOKUP
        inp = resolve(scene, scene.frame_input(0), camera, None, None, scene.camera.fov, kw["size"])
        cls = pixel_classes(scene, inp, np.asarray(camera.eye, np.float64), exact, mirror, base_frame.cube_centers)
        res = [r for r in base_frame.stats["cube_res"] if r]
        print(f"{view}: {int(mirror.sum())} mirror px, adaptive cube res {sorted(res)}", flush=True)
        for scale in scales:
            for lk, steps, filt in lookups:
                t0 = time.perf_counter()
                img = scaled_renderer(scene, scale, lookup=lk, lookup_steps=steps, lookup_filter=filt,
                                      **kw).render(camera=camera).image
                fm = flip_map(exact, img)
                row = {"view": view, "scale": scale, "lookup": lk, "steps": steps, "filter": filt,
                       "mirror_pixels": int(mirror.sum()), "flip": float(fm[mirror].mean()),
                       "mae": float(np.abs(exact - img)[mirror].mean()), "classes": {}}
                for i, name in enumerate(CLASSES):
                    m = cls == i
                    fixed = img.copy()
                    fixed[m] = exact[m]
                    row["classes"][name] = {
                        "share": float(m.sum() / mirror.sum()),
                        "flip": float(fm[m].mean()) if m.any() else 0.0,
                        "fixed": float(flip_map(exact, fixed)[mirror].mean())}
                for gname, members in GROUPS.items():
                    m = np.isin(cls, [CLASSES.index(c) for c in members])
                    fixed = img.copy()
                    fixed[m] = exact[m]
                    row["classes"][gname] = {"share": float(m.sum() / mirror.sum()), "flip": float(fm[m].mean()),
                                             "fixed": float(flip_map(exact, fixed)[mirror].mean())}
                rows.append(row)
                print(f"  x{scale} {lookup_name(lk, steps, filt)}: FLIP {row['flip']:.4f} MAE {row['mae']:.4f} "
                      f"({time.perf_counter() - t0:.0f} s)", flush=True)
    print(f"\nDevice: {env['device_name']}; {env['date']}; one frame per row (images are deterministic).\n")
    names = CLASSES + tuple(GROUPS)
    print("| view | cube res | lookup | FLIP | MAE | " + " | ".join(names) + " |")
    print("|---|---|---|---|---|" + "---|" * len(names))
    for r in rows:
        lk = lookup_name(r["lookup"], r["steps"], r["filter"])
        cells = [f"{100 * c['share']:.1f}% · {c['flip']:.3f} · {c['fixed']:.3f}" for c in r["classes"].values()]
        print(f"| {r['view']} | {r['scale']}x | {lk} | {r['flip']:.4f} | {r['mae']:.4f} | " + " | ".join(cells) + " |")
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w") as fh:
            json.dump({"env": env, "classes": CLASSES, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
