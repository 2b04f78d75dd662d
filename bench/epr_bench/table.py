"""`epr bench table`: the paper's Table 1 on the breakfast room, measured here.

Rows: reflector counts. Per row: one scene, the three techniques with the paper's setting
(adaptive cube maps, max 512), verified on the first frame, then the dynamic sequence (reflectors
spin twice, the eye orbits twice over `--frames` frames) rendered with the techniques interleaved
frame by frame (order rotated each frame), warm-up excluded, medians of device time. Quality per
timed frame against MVR's: FLIP mean, PSNR, cube-map holes (texels MVR covers that the technique
leaves empty or farther than the tolerance), eye-view empty lookups.
"""

from __future__ import annotations

import argparse

from epr.device import default_device

from epr_bench import common as bc


def parser():
    p = argparse.ArgumentParser(prog="epr bench table", description=__doc__.split("\n")[0])
    bc.add_common(p, frames=8, warmup=2, size=0.1, res="512x288")
    p.add_argument("--reflectors", default="1,5,10,20", help="rows: reflector counts (default 1,5,10,20)")
    p.add_argument("--max-cube-res", type=int, default=512, help="adaptive upper clamp (default 512, the paper's)")
    return p


def run(argv) -> int:
    args = parser().parse_args(argv)
    if args.smoke:
        args.frames, args.warmup, args.size, args.resolution = 2, 0, 0.01, "64x36"
        if args.reflectors == "1,5,10,20":
            args.reflectors = "1,2"
    bc.check_counts(args)
    res = bc.resolution(args.resolution)
    rows_r = bc.int_list(args.reflectors, "--reflectors")
    dev = default_device(args.device)
    env = bc.environment(dev)
    bc.stderr(f"table: {env['device']}")
    knobs = {**bc.paper_knobs(), "max_cube_res": args.max_cube_res}
    rows, csv_rows = [], []
    for n_refl in rows_r:
        row = measure_row(n_refl, args, res, dev, knobs)
        rows.append(row)
        csv_rows.append({k: v for k, v in row.items() if not isinstance(v, (dict, list))})
    header, md_rows = format_rows(rows)
    md = bc.markdown_table(header, md_rows)
    doc = {"bench": "table", "env": env, "args": vars(args), "knobs": knobs, "rows": rows}
    paths = bc.write_outputs(args.out_dir, "table", doc, csv_rows)
    print(f"Table 1 on {env['device_name']} (breakfast room, size {args.size}, eye {res[0]}x{res[1]}, "
          f"adaptive cube maps max {args.max_cube_res}; medians of {args.frames} frames after {args.warmup} "
          f"warm-up, techniques interleaved; device ms from profiling events)\n")
    print(md)
    bc.stderr(f"wrote {paths['json']} and {paths['csv']}")
    return 0


def measure_row(n_refl, args, res, dev, knobs) -> dict:
    sw = bc.Stopwatch()
    total_frames = args.warmup + args.frames
    scene = bc.breakfast(n_refl, args.size, res, frames=max(total_frames, 2))
    rs = {t: bc.renderer(scene, t, dev, res, **knobs) for t in bc.TECHS}
    ver = None
    if not args.no_verify:
        ver = bc.verify(scene, dev, res, knobs=knobs, log=bc.stderr)
    frames = bc.frame_indices(scene.animation.frames, args.warmup, args.frames)
    per = {t: [] for t in bc.TECHS}
    for i, fi in enumerate(frames):
        order = bc.TECHS[i % 3:] + bc.TECHS[:i % 3]  # rotate the order: no technique always goes first
        # EPR is timed as it renders when nobody reads its cube maps back (with the read mask: only
        # the texels the eye reads; the same image); the holes column needs them whole, from an
        # untimed render of the same frame
        got = {t: rs[t].render(fi, read_cubemaps=t != "epr") for t in order}
        if i < args.warmup:
            continue
        whole = {**got, "epr": rs["epr"].render(fi, read_cubemaps=True)}
        ref = got["mvr"]
        for t in bc.TECHS:
            f = got[t]
            rec = {"frame": fi, **{k: f.stats[k] for k in ("total_ms", "cubemap_ms", "wall_ms", "points")},
                   "pointgen_ms": f.stats.get("pointgen_ms", 0.0), "splat_ms": f.stats.get("splat_ms", 0.0),
                   "raster_ms": f.stats.get("raster_ms", 0.0), "empty_lookups": f.stats["empty_lookups"],
                   "reflective_pixels": f.stats["reflective_pixels"], "cube_res": f.stats["cube_res"]}
            if t != "mvr":
                rec["flip"] = bc.flip_mean(ref.image, f.image)
                rec["psnr"] = bc.psnr(ref.image, f.image)
                c = bc.cube_compare(ref.cubemaps, whole[t].cubemaps)
                rec["holes"] = c["holes"] + c["farther"]
                rec["holes_empty"] = c["holes"]
                rec["covered"] = c["covered"]
            per[t].append(rec)
    med = {t: {k: bc.median([r[k] for r in per[t]]) for k in per[t][0]
               if k not in ("frame", "cube_res")} for t in bc.TECHS}
    row = {"reflectors": n_refl, "triangles": rs["mvr"].geometry.n_triangles,
           "median_cube_res": bc.median([max(r["cube_res"] or [0]) for r in per["mvr"]]),
           "seconds": 0.0}
    for t in bc.TECHS:
        for k, v in med[t].items():
            row[f"{t}_{k}"] = v
    row["epr_x_mvr"] = row["mvr_total_ms"] / row["epr_total_ms"]
    row["epr_x_vir"] = row["vir_total_ms"] / row["epr_total_ms"]
    row["vir_x_mvr"] = row["mvr_total_ms"] / row["vir_total_ms"]
    for t in ("vir", "epr"):
        row[f"{t}_flip_max"] = max(r["flip"] for r in per[t])
        row[f"{t}_holes_total"] = sum(r["holes"] for r in per[t])
        row[f"{t}_empty_lookups_total"] = sum(r["empty_lookups"] for r in per[t])
    row["verification"] = ver
    row["frames"] = per
    row["seconds"] = sw.s()
    bc.stderr(f"table: {n_refl} reflectors, {row['triangles']} triangles: MVR {row['mvr_total_ms']:.1f} ms, "
              f"VIR {row['vir_total_ms']:.1f} ms, EPR {row['epr_total_ms']:.1f} ms ({row['seconds']:.0f} s)")
    return row


def format_rows(rows):
    header = ["reflectors", "triangles", "EPR points (pointgen ms)", "EPR total ms (× vs MVR)",
              "VIR points (pointgen ms)", "VIR total ms", "MVR total ms", "EPR ×VIR",
              "FLIP EPR / VIR", "PSNR dB EPR / VIR", "cube holes EPR / VIR", "eye empty lookups EPR / VIR"]
    out = []
    for r in rows:
        out.append([
            r["reflectors"], f"{r['triangles']:,}",
            f"{r['epr_points'] / 1e6:.3f}M ({r['epr_pointgen_ms']:.1f})",
            f"{r['epr_total_ms']:.1f} ({r['epr_x_mvr']:.2f}×)",
            f"{r['vir_points'] / 1e6:.3f}M ({r['vir_pointgen_ms']:.1f})",
            f"{r['vir_total_ms']:.1f}", f"{r['mvr_total_ms']:.1f}", f"{r['epr_x_vir']:.2f}×",
            f"{r['epr_flip']:.4f} / {r['vir_flip']:.4f}", f"{r['epr_psnr']:.1f} / {r['vir_psnr']:.1f}",
            f"{r['epr_holes']:.0f} / {r['vir_holes']:.0f}",
            f"{r['epr_empty_lookups_total']} / {r['vir_empty_lookups_total']}"])
    return header, out
