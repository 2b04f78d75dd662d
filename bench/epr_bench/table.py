"""`epr bench table`: the paper's Table 1 on the breakfast room, measured here.

Rows: reflector counts. Per row: one scene, the three techniques with the paper's setting
(adaptive cube maps, max 512), verified on the first frame, then the dynamic sequence (reflectors
spin twice, the eye orbits twice over `--frames` frames) rendered with the techniques interleaved
frame by frame (order rotated each frame), warm-up excluded, medians of device time. Quality per
timed frame against MVR's: FLIP mean, PSNR, cube-map holes (texels MVR covers that the technique
leaves empty or farther than the tolerance), eye-view empty lookups. Beside device time, each
technique's wall clock of `render()` (what a user waits for) and EPR's wall/device ratio.

Rows beyond the shipped view (`--rows`): `closeup`, the paper's regime — the eye close to the
table (orbit radius 1.2, height 1.9, target (0, 1.9, -1)) at 1024x576, where mirrors cover
hundreds of pixels and the adaptive maps reach 128²-512² — and `full`, the full-size room
(size 1.0, ~1.5M triangles). Each is a row of `--closeup-reflectors` reflectors.
"""

from __future__ import annotations

import argparse
import time

from epr import load_scene
from epr.device import default_device
from epr.errors import InputError

from epr_bench import common as bc


def parser():
    p = argparse.ArgumentParser(prog="epr bench table", description=__doc__.split("\n")[0])
    bc.add_common(p, frames=8, warmup=2, size=0.1, res="512x288")
    p.add_argument("--reflectors", default="1,5,10,20", help="rows: reflector counts (default 1,5,10,20)")
    p.add_argument("--max-cube-res", type=int, default=512, help="adaptive upper clamp (default 512, the paper's)")
    p.add_argument("--rows", default="", help="extra rows, comma-separated: closeup (eye close to the table, "
                                                "1024x576), full (size 1.0); default none")
    p.add_argument("--closeup-reflectors", type=int, default=20, help="reflectors of the extra rows (default 20)")
    return p


# the extra rows: (camera overrides, eye size or None for --resolution, size knob or None for --size)
CLOSEUP_CAMERA = {"orbit": {"radius": 1.2, "height": 1.9, "target": [0.0, 1.9, -1.0]}}
EXTRA_ROWS = {"closeup": (CLOSEUP_CAMERA, (1024, 576), None), "full": ({}, None, 1.0)}


def run(argv) -> int:
    args = parser().parse_args(argv)
    if args.smoke:
        args.frames, args.warmup, args.size, args.resolution = 2, 0, 0.01, "64x36"
        if args.reflectors == "1,5,10,20":
            args.reflectors = "1,2"
        args.closeup_reflectors = min(args.closeup_reflectors, 2)
    bc.check_counts(args)
    res = bc.resolution(args.resolution)
    rows_r = bc.int_list(args.reflectors, "--reflectors")
    extras = [x for x in args.rows.split(",") if x]
    unknown = [x for x in extras if x not in EXTRA_ROWS]
    if unknown:
        raise InputError("--rows", f"unknown row {unknown[0]!r} (known: {', '.join(EXTRA_ROWS)})")
    if args.closeup_reflectors < 1:
        raise InputError("--closeup-reflectors", f"expected a positive count, got {args.closeup_reflectors}")
    dev = default_device(args.device)
    env = bc.environment(dev)
    bc.stderr(f"table: {env['device']}")
    knobs = {**bc.paper_knobs(), "max_cube_res": args.max_cube_res}
    plan = [("table1", n, res, args.size, {}) for n in rows_r]
    for x in extras:
        cam, eye_size, size = EXTRA_ROWS[x]
        if args.smoke:  # the smoke run's tiny scene and image, only the camera of the row
            eye_size, size = None, None
        plan.append((x, args.closeup_reflectors, eye_size or res, size or args.size, cam))
    rows, csv_rows = [], []
    for view, n_refl, row_res, size, cam in plan:
        row = measure_row(n_refl, args, row_res, dev, knobs, view=view, size=size, camera=cam)
        rows.append(row)
        csv_rows.append({k: v for k, v in row.items() if not isinstance(v, (dict, list))})
    header, md_rows = format_rows(rows)
    md = bc.markdown_table(header, md_rows)
    doc = {"bench": "table", "env": env, "args": vars(args), "knobs": knobs, "rows": rows}
    paths = bc.write_outputs(args.out_dir, "table", doc, csv_rows)
    print(f"Table 1 on {env['device_name']} (breakfast room, size {args.size}, eye {res[0]}x{res[1]} unless the "
          f"row says, adaptive cube maps max {args.max_cube_res}; medians of {args.frames} frames after {args.warmup} "
          f"warm-up, techniques interleaved; device ms from profiling events, wall ms of render())\n")
    print(md)
    bc.stderr(f"wrote {paths['json']} and {paths['csv']}")
    return 0


def scene_of(n_refl, size, res, frames, camera):
    """The breakfast room's shipped sequence, with `camera` overrides (a close-up orbit)."""
    if not camera:
        return bc.breakfast(n_refl, size, res, frames=frames)
    return load_scene("breakfast", generator={"reflectors": int(n_refl), "size": float(size), "seed": 1},
                      camera={**camera, "resolution": [int(res[0]), int(res[1])]}, animation={"frames": int(frames)})


def measure_row(n_refl, args, res, dev, knobs, view="table1", size=None, camera=None) -> dict:
    sw = bc.Stopwatch()
    total_frames = args.warmup + args.frames
    size = args.size if size is None else size
    scene = scene_of(n_refl, size, res, max(total_frames, 2), camera)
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
        got, host_cpu = {}, {}
        for t in order:
            # the host thread's own CPU time: what of the wall clock is the host's work, not waiting
            c0 = time.thread_time()
            got[t] = rs[t].render(fi, read_cubemaps=t != "epr")
            host_cpu[t] = (time.thread_time() - c0) * 1e3
        if i < args.warmup:
            continue
        whole = {**got, "epr": rs["epr"].render(fi, read_cubemaps=True)}
        ref = got["mvr"]
        for t in bc.TECHS:
            f = got[t]
            rec = {"frame": fi, **{k: f.stats[k] for k in ("total_ms", "cubemap_ms", "wall_ms", "points")},
                   "host_cpu_ms": host_cpu[t],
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
    row = {"view": view, "size": size, "resolution": f"{res[0]}x{res[1]}",
           "reflectors": n_refl, "triangles": rs["mvr"].geometry.n_triangles,
           "median_cube_res": bc.median([max(r["cube_res"] or [0]) for r in per["mvr"]]),
           "seconds": 0.0}
    for t in bc.TECHS:
        for k, v in med[t].items():
            row[f"{t}_{k}"] = v
    row["epr_x_mvr"] = row["mvr_total_ms"] / row["epr_total_ms"]
    row["epr_x_vir"] = row["vir_total_ms"] / row["epr_total_ms"]
    row["vir_x_mvr"] = row["mvr_total_ms"] / row["vir_total_ms"]
    for t in bc.TECHS:  # per frame, then the median: what the host adds to the device's time
        row[f"{t}_wall_x_device"] = bc.median([r["wall_ms"] / r["total_ms"] for r in per[t]])
    for t in ("vir", "epr"):
        row[f"{t}_flip_max"] = max(r["flip"] for r in per[t])
        row[f"{t}_holes_total"] = sum(r["holes"] for r in per[t])
        row[f"{t}_empty_lookups_total"] = sum(r["empty_lookups"] for r in per[t])
    row["verification"] = ver
    row["frames"] = per
    row["seconds"] = sw.s()
    bc.stderr(f"table: {view}, {n_refl} reflectors, {row['triangles']} triangles: MVR {row['mvr_total_ms']:.1f} ms, "
              f"VIR {row['vir_total_ms']:.1f} ms, EPR {row['epr_total_ms']:.1f} ms ({row['seconds']:.0f} s)")
    return row


def format_rows(rows):
    header = ["view", "reflectors", "triangles", "EPR points (pointgen ms)", "EPR total ms (× vs MVR)",
              "VIR points (pointgen ms)", "VIR total ms", "MVR total ms", "EPR ×VIR",
              "EPR wall ms (÷ device; the host thread's CPU ms)",
              "FLIP EPR / VIR", "PSNR dB EPR / VIR", "cube holes EPR / VIR", "eye empty lookups EPR / VIR"]
    out = []
    for r in rows:
        view = r.get("view", "table1")
        label = "Table 1" if view == "table1" else f"{view}, size {r['size']:g}, {r['resolution']}"
        out.append([
            label, r["reflectors"], f"{r['triangles']:,}",
            f"{r['epr_points'] / 1e6:.3f}M ({r['epr_pointgen_ms']:.1f})",
            f"{r['epr_total_ms']:.1f} ({r['epr_x_mvr']:.2f}×)",
            f"{r['vir_points'] / 1e6:.3f}M ({r['vir_pointgen_ms']:.1f})",
            f"{r['vir_total_ms']:.1f}", f"{r['mvr_total_ms']:.1f}", f"{r['epr_x_vir']:.2f}×",
            f"{r['epr_wall_ms']:.1f} ({r['epr_wall_x_device']:.2f}×; host CPU {r['epr_host_cpu_ms']:.1f})"
            if "epr_host_cpu_ms" in r else f"{r['epr_wall_ms']:.1f} ({r['epr_wall_x_device']:.2f}×)",
            f"{r['epr_flip']:.4f} / {r['vir_flip']:.4f}", f"{r['epr_psnr']:.1f} / {r['vir_psnr']:.1f}",
            f"{r['epr_holes']:.0f} / {r['vir_holes']:.0f}",
            f"{r['epr_empty_lookups_total']} / {r['vir_empty_lookups_total']}"])
    return header, out
