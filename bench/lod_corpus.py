"""Levels of detail and cube maps on meshes as real files arrive (run_all.py's 'corpus').

    python bench/lod_corpus.py [--frames 6] [--json out.json]

1. Per corpus mesh (tests/mesh_corpus.py: STL soup, UV-split OBJ, PLY/GLB, fins, twins, thin sheet,
   genus 3, tiny and huge units): each level's faces, area ratio, the error epr measures and the
   true one (trimesh: closest points of 20,000 random samples and every vertex of each surface
   to the other), as fractions of the mesh's radius.
2. Per object of the corpus room (every corpus mesh around a mirror ball), against Embree casting
   every texel center: the share of the texels the ray cast shows it on that epr shows it on, and
   the texels left empty, for VIR and EPR at 64² and 256², at LOD tolerances 1 and 0.1 (the default).
3. A mirror 6e-4 from a wall (1e-4 of the room), every technique at 64² against the float64 ray
   cast: holes, the largest relative distance error beside the wall, and the share within the
   stated bound.
4. What the LOD tolerance costs: Table 1's frame (breakfast, 20 reflectors, size 0.1, 512x288,
   adaptive up to 512²) for VIR and EPR at tolerances 1, 0.25, 0.1 and LOD off, interleaved frame
   by frame, medians of device ms.

Prints Markdown; the tests hold the same cases to their targets (tests/test_lod_corpus.py,
tests/test_coverage_embree.py, tests/test_near_wall.py).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # the corpus and the references live with the tests

import trimesh  # noqa: E402

import epr  # noqa: E402
from epr import lod  # noqa: E402
from epr.scene import load_mesh_file  # noqa: E402

TRUE_SAMPLES = 20000


def true_error(full, level) -> float:
    a = np.concatenate([trimesh.sample.sample_surface(full, TRUE_SAMPLES, seed=1)[0], full.vertices])
    b = np.concatenate([trimesh.sample.sample_surface(level, TRUE_SAMPLES, seed=2)[0], level.vertices])
    return max(float(trimesh.proximity.closest_point(level, a)[1].max()),
               float(trimesh.proximity.closest_point(full, b)[1].max()))


def levels_table(folder, dev):
    from mesh_corpus import write_corpus
    rows = []
    for name, path in write_corpus(folder).items():
        t0 = time.perf_counter()
        mesh = load_mesh_file(path, "corpus", "mesh")
        levels = lod.build_levels(mesh.vertices, mesh.faces, dev)
        build_s = time.perf_counter() - t0
        full = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        r = mesh.bounding_radius
        rows.append({"mesh": name, "level": 0, "faces": len(mesh.faces), "area": 1.0, "measured": 0.0, "true": 0.0,
                     "build_s": build_s})
        for k, lv in enumerate(levels, start=1):
            coarse = trimesh.Trimesh(lv.vertices, lv.faces, process=False)
            rows.append({"mesh": name, "level": k, "faces": len(lv.faces), "area": coarse.area / full.area,
                         "measured": lv.error / r, "true": true_error(full, coarse) / r})
    md = ["| mesh | level | faces | area ratio | measured error | true error |", "|---|---|---|---|---|---|"]
    md += [f"| {x['mesh']} | {x['level']} | {x['faces']} | {x['area']:.4f} | {x['measured']:.2e} | {x['true']:.2e} |"
           for x in rows]
    return rows, md


def coverage_tables(folder, dev):
    from embree_reference import embree_cubemap
    from mesh_corpus import ID_STEP, write_corpus_room
    scene = epr.load_scene(write_corpus_room(folder))
    mirror = [o.name for o in scene.objects].index("mirror")
    cases = [(tech, {"lod_tolerance": tol}) for tol in (1.0, 0.1) for tech in ("vir", "epr")]
    default_tol = epr.RenderConfig().lod_tolerance
    labels = [f"{t.upper()} tol {k['lod_tolerance']:g}" + (" (default)" if k["lod_tolerance"] == default_tol else "")
              for t, k in cases]
    out, md = {}, []
    for res in (64, 256):
        ref = embree_cubemap(scene, 0, mirror, res)
        per = {}
        for (tech, knobs), label in zip(cases, labels):
            frame = epr.Renderer(scene, technique=tech, cube_res=res, adaptive=False, device=dev, **knobs).render(0)
            dist, rgba = epr.decode(frame.cubemaps[0])
            ident = np.where(np.isfinite(dist), rgba[..., 0].astype(np.int64) // ID_STEP, -1)
            for i in np.unique(ref.obj[ref.obj >= 0]):
                sel = ref.obj == i
                name = scene.objects[i].name
                per.setdefault(name, {"texels": int(sel.sum())})[label] = (
                    float((ident[sel] == i).mean()), int((~np.isfinite(dist[sel])).sum()))
        out[res] = per
        md += [f"Cube map {res}² (fixed), per object: share of its ray-cast texels epr shows it on (holes)", "",
               "| object | texels | " + " | ".join(labels) + " |", "|---|---|" + "---|" * len(labels)]
        for name, row in per.items():
            md.append(f"| {name} | {row['texels']} | "
                      + " | ".join(f"{row[lb][0] * 100:.2f}% ({row[lb][1]})" for lb in labels) + " |")
        worst = {lb: min(row[lb][0] for row in per.values()) for lb in labels}
        md += ["| **worst** | | " + " | ".join(f"**{worst[lb] * 100:.2f}%**" for lb in labels) + " |", ""]
    return out, md


def near_wall_table(dev):
    import reference as R
    from test_near_wall import GAP, RES, SCENE
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "near_wall.toml"
        path.write_text(SCENE)
        scene = epr.load_scene(path)
        ref = R.reference_cubemap(scene, 0, 1, RES)
        tol = R.distance_tolerance(ref, RES)
        rows, md = [], ["| technique | holes | largest rel. error beside the wall | within the MVR bound | "
                        "triangles rasterized instead of points |", "|---|---|---|---|---|"]
        for tech in ("mvr", "vir", "epr"):
            f = epr.Renderer(scene, technique=tech, cube_res=RES, adaptive=False, device=dev).render(0)
            dist = epr.decode(f.cubemaps[0])[0].astype(np.float64)
            rh = ref.front_hit
            rel = np.abs(dist[rh] - ref.front_dist[rh]) / ref.front_dist[rh]
            near = ref.front_dist[rh] < 10 * GAP
            row = {"technique": tech, "holes": int((rh & ~np.isfinite(dist)).sum()), "near_max": float(rel[near].max()),
                   "within": float((rel <= tol[rh]).mean()), "capped": f.stats.get("capped_triangles", 0)}
            rows.append(row)
            md.append(f"| {tech} | {row['holes']} | {row['near_max']:.2e} | {row['within'] * 100:.2f}% | "
                      f"{row['capped']} |")
    return rows, md


def tolerance_cost(dev, frames, warmup):
    from epr_bench import common as bc
    res = (512, 288)
    scene = bc.breakfast(20, 0.1, res, frames=frames + warmup + 2)
    tols = [1.0, 0.25, 0.1, None]
    rs = {(t, tech): bc.renderer(scene, tech, dev, res, adaptive=True, max_cube_res=512,
                                 **({"lod": False} if t is None else {"lod_tolerance": t}))
          for t in tols for tech in ("vir", "epr")}
    ms = {k: [] for k in rs}
    tri = {}
    keys = list(rs)
    for i in range(warmup + frames):
        order = keys[i % len(keys):] + keys[:i % len(keys)]
        for k in order:
            f = rs[k].render(i, read_cubemaps=False)
            if i >= warmup:
                ms[k].append(f.stats["total_ms"])
                tri[k] = f.stats["triangles_sampled"]
    rows = [{"tolerance": "off" if t is None else t, "technique": tech, "ms": statistics.median(ms[(t, tech)]),
             "triangles_sampled": tri[(t, tech)]} for t in tols for tech in ("vir", "epr")]
    base = {r["technique"]: r["ms"] for r in rows if r["tolerance"] == 1.0}
    md = ["| LOD tolerance | technique | triangles sampled | device ms (median) | vs tolerance 1 |",
          "|---|---|---|---|---|"]
    md += [f"| {r['tolerance']} | {r['technique']} | {r['triangles_sampled']} | {r['ms']:.1f} | "
           f"{r['ms'] / base[r['technique']]:.2f}x |" for r in rows]
    return rows, md


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--frames", type=int, default=6)
    p.add_argument("--warmup", type=int, default=1)
    p.add_argument("--device", default=None)
    p.add_argument("--json", default=None)
    p.add_argument("--skip-cost", action="store_true", help="leave out part 4 (the timed one)")
    a = p.parse_args(argv)
    dev = epr.device.default_device(a.device)
    doc = {"device": dev.caps.name, "date": time.strftime("%Y-%m-%d")}
    md = [f"Device: {dev.caps.name}; {doc['date']}.", ""]
    with tempfile.TemporaryDirectory() as d:
        doc["levels"], t = levels_table(Path(d) / "corpus", dev)
        md += ["### Levels of each corpus mesh (errors as fractions of the mesh's radius)", "", *t, ""]
        doc["coverage"], t = coverage_tables(Path(d) / "room", dev)
        md += ["### Per object against Embree, the corpus room", "", *t]
    doc["near_wall"], t = near_wall_table(dev)
    md += ["### A mirror 6e-4 from a wall (64², float64 ray cast)", "", *t, ""]
    if not a.skip_cost:
        doc["cost"], t = tolerance_cost(dev, a.frames, a.warmup)
        md += [f"### What the tolerance costs: Table 1's frame (20 reflectors, size 0.1, 512x288), medians of "
               f"{a.frames} frames after {a.warmup} warm-up, interleaved", "", *t, ""]
    print("\n".join(md))
    if a.json:
        Path(a.json).write_text(json.dumps(doc, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
