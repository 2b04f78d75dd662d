"""`epr bench ablation`: what each optimization of the point techniques buys, on and off in one run.

Every option that changes how the point techniques work (RenderConfig fields; and the
rasterizer's view cull, whose MVR rows show what it does for the reference) is flipped one at a
time against the default configuration, on the breakfast room's dynamic sequence with adaptive
cube maps (as the table), all variants interleaved frame by frame on one device. Each row: the
technique's median total and per-stage device ms, points, and the final frame's FLIP and PSNR
against MVR's frame of the same run (MVR is rendered alongside as the reference and the ratio).
"""

from __future__ import annotations

import argparse

from . import bench_common as bc

# the knobs of EPR's points are read on its points path, against that path's own row ("direct_centers 64")
POINTS = bc.POINTS_PATH

# (technique, label, knobs that differ from the defaults, what it is expected to do)
VARIANTS = [
    ("epr", "default", {}, "all kept options on"),
    ("epr", "texel_clamp off", {"texel_clamp": False, **POINTS},
     "more points where cube maps are coarser than the eye's view (points path: read against direct_centers 64)"),
    ("epr", "early_z off", {"early_z": False}, "an atomic for every covered texel, even behind nearer ones"),
    ("epr", "occlusion_cull off", {"occlusion_cull": False}, "cube maps also for reflectors the eye does not see"),
    ("epr", "lod off", {"lod": False}, "every triangle of the full meshes sampled, however coarse the cube map"),
    ("epr", "lod_tolerance 0.025", {"lod_tolerance": 0.025}, "finer levels: a quarter of the default error, more triangles"),
    ("epr", "lod_tolerance 1", {"lod_tolerance": 1.0},
     "coarser levels (the default before 2026-12-18): ten times the error, fewer triangles, silhouettes move a texel"),
    ("epr", "lod_per_map off", {"lod_per_map": False}, "one level per object, the finest any of its cube maps needs"),
    ("epr", "reach_cull off", {"reach_cull": False, **POINTS},
     "points also go to (and are spaced for) maps in which no texel center sees their triangle (points path)"),
    ("epr", "direct_centers 0", {"direct_centers": 0},
     "points for every (triangle, map) pair: the count writes none itself"),
    ("epr", "direct_centers 64", POINTS,
     "points for the pairs of more than 64 texel centers (across face seams: in all their faces' boxes), as on "
     "GPUs; the count writes the rest itself (on CPUs it writes every pair it can)"),
    ("epr", "read_mask off", {"read_mask": False},
     "every texel of every cube map drawn, not only those the eye's mirror pixels read (the same image)"),
    ("epr", "fused on", {"fused": True, **POINTS},
     "generate and splat in one kernel: no point cloud in memory (points path)"),
    ("epr", "work_group 0", {"work_group": 0}, "the driver's work-group size instead of the per-device default"),
    ("epr", "splat_lanes 1", {"splat_lanes": 1, **POINTS},
     "one point a work item, a scalar loop over its cube maps, instead of runs of eight points in vector lanes "
     "(points path)"),
    ("epr", "raster_lanes 1", {"raster_lanes": 1}, "the eye pass's triangles one a work item, no vector cull"),
    ("epr", "view_cull off", {"view_cull": False}, "the eye pass tests every triangle, none skipped by its group's sphere"),
    ("epr", "inline_math off", {"inline_math": False}, "the driver's builtin dot, fabs, ceil, ... (out-of-line calls in PoCL)"),
    ("vir", "default", {}, "all kept options on"),
    ("vir", "lod off", {"lod": False}, "every triangle of the full meshes sampled, however coarse the cube map"),
    ("vir", "lod_per_map off", {"lod_per_map": False}, "one level per object, the finest any of its cube maps needs"),
    ("vir", "vir_edge_test off", {"vir_edge_test": False},
     "as published: a point writes the texel under it whatever the texel's center sees"),
    ("vir", "early_z off", {"early_z": False}, "an atomic for every point"),
    ("vir", "fused on", {"fused": True}, "generate and splat in one kernel: no point cloud in memory"),
    ("vir", "work_group 0", {"work_group": 0}, "the driver's work-group size instead of the per-device default"),
    ("vir", "splat_lanes 1", {"splat_lanes": 1}, "one point a work item, a scalar loop over its cube maps, instead of runs of eight points in vector lanes"),
    ("vir", "raster_lanes 1", {"raster_lanes": 1}, "the eye pass's triangles one a work item, no vector cull"),
    ("vir", "view_cull off", {"view_cull": False}, "the eye pass tests every triangle, none skipped by its group's sphere"),
    ("vir", "inline_math off", {"inline_math": False}, "the driver's builtin dot, fabs, ceil, ... (out-of-line calls in PoCL)"),
    ("mvr", "default", {}, "the reference's own configuration"),
    ("mvr", "view_cull off", {"view_cull": False},
     "every cube face tests every triangle, none skipped by its group's sphere"),
]


def parser():
    p = argparse.ArgumentParser(prog="epr bench ablation", description=__doc__.split("\n")[0])
    bc.add_common(p, frames=6, warmup=1, size=0.1, res="512x288")
    p.add_argument("--reflectors", type=int, default=20, help="reflective objects (default 20)")
    return p


def run(argv) -> int:
    args = parser().parse_args(argv)
    if args.smoke:
        args.frames, args.warmup, args.size, args.resolution, args.reflectors = 2, 0, 0.01, "96x54", 3
    bc.check_counts(args)
    res = bc.resolution(args.resolution)
    from .device import open_device
    dev = open_device(args.device)
    env = bc.environment(dev)
    n_total = args.warmup + args.frames
    scene = bc.breakfast(args.reflectors, args.size, res, max(n_total, 2))
    knobs = bc.paper_knobs()
    if not args.no_verify:
        bc.verify(scene, dev, res, raycast=False, log=bc.stderr)
    mvr = bc.renderer(scene, "mvr", dev, res, **knobs)
    runs = [(tech, label, bc.renderer(scene, tech, dev, res, **knobs, **extra), extra, why)
            for tech, label, extra, why in VARIANTS]
    frames = bc.frame_indices(scene.animation.frames, args.warmup, args.frames)
    stats = {i: [] for i in range(len(runs))}
    quality = {i: [] for i in range(len(runs))}
    mvr_ms = []
    for n, frame in enumerate(frames):
        ref = mvr.render(frame, read_cubemaps=False)
        timed = n >= args.warmup
        if timed:
            mvr_ms.append(ref.stats["total_ms"])
        # rotate the order each frame so drift and cache effects hit every variant alike
        order = list(range(len(runs)))
        order = order[n % len(order):] + order[:n % len(order)]
        for i in order:
            f = runs[i][2].render(frame, read_cubemaps=False)
            if timed:
                stats[i].append(f.stats)
                quality[i].append((bc.flip_mean(ref.image, f.image), bc.psnr(ref.image, f.image)))
    rows, csv_rows = [], []
    mvr_med = bc.median(mvr_ms)
    for i, (tech, label, _, extra, why) in enumerate(runs):
        st = stats[i]
        total = bc.median(s["total_ms"] for s in st)
        row = {"technique": tech, "variant": label, "knobs": extra, "expected": why,
               "points": bc.median(s["points"] for s in st),
               "pointgen_ms": bc.median(s.get("pointgen_ms", 0.0) for s in st),  # MVR has neither
               "splat_ms": bc.median(s.get("splat_ms", 0.0) for s in st), "total_ms": total,
               "x_faster_than_mvr": mvr_med / total if total else float("nan"),
               "cube_maps": bc.median(sum(1 for x in s["cube_res"] if x) for s in st),
               "flip_mean": bc.median(q[0] for q in quality[i]), "psnr": bc.median(q[1] for q in quality[i]),
               "empty_lookups": max(s["empty_lookups"] for s in st)}
        csv_rows.append(row)
        rows.append([tech, label, int(row["points"]), row["pointgen_ms"], row["splat_ms"], total,
                     row["x_faster_than_mvr"], int(row["cube_maps"]), row["flip_mean"], row["psnr"],
                     row["empty_lookups"]])
    header = ["technique", "variant", "points", "pointgen ms", "splat ms", "total ms", "x faster than MVR",
              "cube maps", "FLIP vs MVR", "PSNR dB", "empty lookups"]
    table = bc.markdown_table(header, rows)
    print(f"ablation: {env['device']}, breakfast size {args.size}, {args.reflectors} reflectors, eye "
          f"{res[0]}x{res[1]}, adaptive <= 512, median of {args.frames} frames after {args.warmup} warm-up; "
          f"MVR {mvr_med:.1f} ms\n")
    print(table)
    bc.write_outputs(args.out_dir, "ablation", {"bench": "ablation", "env": env, "args": vars(args), "mvr_total_ms": mvr_med,
                                                 "rows": csv_rows}, csv_rows)
    return 0
