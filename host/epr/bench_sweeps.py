"""`epr bench tradeoff` and `epr bench scaling`: sweeps over the knobs and the scene's size.

tradeoff: per technique, max cube-map resolution (adaptive on) or the fixed resolution (adaptive
off), EPR's density_scale and the point techniques' lod_tolerance; each final frame against a
high-quality reference (MVR with 1024^2 fixed cube maps) by FLIP, PSNR and SSIM; a table and a
time-vs-error plot with Pareto fronts.

scaling: device time per technique as triangles (0.25x to 2x the size knob), reflectors (1 to 20)
and the cube-map resolution (64 to 512, fixed) grow; a plot and the log-log slope of each.
All configurations of one scene are rendered interleaved frame by frame; medians; warm-up excluded.

tradeoff rows: "× vs MVR" is MVR's time at the same cube-map setting over the row's, same run.
With --cluster local[:N]|ADDRESS the settings become Dask tasks (bench_dask.py): one task renders
one cube-map setting for every technique (and EPR's density variants of it) plus the reference, on
one worker and one device, so every ratio and every error stays a same-device, same-run figure;
the rows say which worker (host:pid) and device produced them. Without it: in-process, no Dask.
"""

from __future__ import annotations

import argparse

import numpy as np

from . import bench_common as bc


def _interleaved(renderers: dict, frames: list[int], warmup: int, on_frame=None) -> dict:
    """Render every renderer on every frame (order rotated per frame); timed stats per key."""
    keys = list(renderers)
    out = {k: [] for k in keys}
    for i, fi in enumerate(frames):
        rot = keys[i % len(keys):] + keys[:i % len(keys)]
        got = {k: renderers[k].render(fi, read_cubemaps=False) for k in rot}
        if i < warmup:
            continue
        for k in keys:
            rec = dict(got[k].stats)
            if on_frame:
                rec.update(on_frame(k, fi, got[k]))
            out[k].append(rec)
    return out


def pareto(points):
    """Indices of the points (time, error) no other point beats on both."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], float("inf")
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


# --------------------------------------------------------------------------------------------
# tradeoff
# --------------------------------------------------------------------------------------------

def tradeoff_parser():
    p = argparse.ArgumentParser(prog="epr bench tradeoff", description=__doc__.split("\n")[2])
    bc.add_common(p, frames=3, warmup=1, size=0.05, res="320x180")
    p.add_argument("--reflectors", type=int, default=5, help="reflectors in the scene (default 5)")
    p.add_argument("--cube-res", default="64,128,256,512", help="max (adaptive) / fixed resolutions swept")
    p.add_argument("--density-scale", default="0.5,1,2,4", help="EPR density_scale values swept")
    p.add_argument("--lod-tolerance", default="0,0.5,1,2,4",
                   help="VIR/EPR lod_tolerance values swept (0: the full meshes)")
    p.add_argument("--ref-res", type=int, default=1024, help="reference: MVR with fixed cube maps this size")
    p.add_argument("--cluster", default=None, metavar="local[:N]|ADDRESS",
                   help="run the sweep's settings as Dask tasks: on a local cluster of N worker processes, or "
                        "on the scheduler at ADDRESS (needs the extra: pip install -e '.[cluster]'); each task "
                        "renders one cube-map setting for every technique, so each row's ratio and error come "
                        "from one worker and one device")
    return p


def tradeoff_configs(cres, dens, lods=()) -> dict:
    """{(technique, setting label): renderer knobs}, in table order."""
    configs = {}
    for t in bc.TECHS:
        for c in cres:
            configs[(t, f"adaptive max {c}")] = dict(adaptive=True, max_cube_res=c, min_cube_res=min(16, c))
            configs[(t, f"fixed {c}")] = dict(adaptive=False, cube_res=c)
    # density_scale spaces EPR's points: swept on its points path (direct_centers 64, as on GPUs), since
    # on CPUs the count writes every pair it can itself by default
    for d in dens:
        configs[("epr", f"adaptive max {max(cres)}, points, density {d:g}")] = dict(
            adaptive=True, max_cube_res=max(cres), min_cube_res=min(16, max(cres)), density_scale=d, **bc.POINTS_PATH)
        configs[("epr", f"fixed {max(cres)}, points, density {d:g}")] = dict(
            adaptive=False, cube_res=max(cres), density_scale=d, **bc.POINTS_PATH)
    for t in ("vir", "epr"):
        for tol in lods:
            configs[(t, f"adaptive max {max(cres)}, lod_tolerance {tol:g}")] = dict(
                adaptive=True, max_cube_res=max(cres), min_cube_res=min(16, max(cres)), lod_tolerance=tol)
    return configs


def base_setting(label: str) -> str:
    """The cube-map setting a row is compared with MVR at: 'fixed 512, density 2' -> 'fixed 512'."""
    return label.split(", ")[0]


def tradeoff_groups(configs: dict) -> dict:
    """{base setting: [config keys]}: what one cluster task renders, MVR's row (the ratio's
    denominator) always among them."""
    groups: dict = {}
    for key in configs:
        groups.setdefault(base_setting(key[1]), []).append(key)
    for label, keys in groups.items():
        assert ("mvr", label) in keys, label
    return groups


def worker_id() -> str:
    import os
    import socket
    return f"{socket.gethostname()}:{os.getpid()}"


def reference_images(scene, dev, res, frames, ref_res) -> dict:
    """The reference's final frames (MVR, fixed ref_res^2 cube maps), by frame index."""
    ref_r = bc.renderer(scene, "mvr", dev, res, adaptive=False, cube_res=ref_res)
    return {fi: ref_r.render(fi, read_cubemaps=False).image for fi in frames}


def measure_tradeoff(scene, dev, res, configs: dict, frames, warmup, refs: dict) -> list[dict]:
    """Render `configs` interleaved frame by frame on `dev`; one row per configuration with its
    median device time, its speed-up over MVR at the same cube-map setting (same run, same device)
    and its error against `refs` (the reference frames, rendered on the same device)."""
    rs = {k: bc.renderer(scene, k[0], dev, res, **kn) for k, kn in configs.items()}

    def quality(k, fi, f):
        ref = refs[fi]
        return {"flip": bc.flip_mean(ref, f.image), "psnr": bc.psnr(ref, f.image), "ssim": bc.ssim(ref, f.image)}
    per = _interleaved(rs, frames, warmup, quality)
    who = worker_id()
    rows = []
    for (t, label), recs in per.items():
        rows.append({"technique": t, "setting": label, **{k: v for k, v in configs[(t, label)].items()},
                     "total_ms": bc.median([r["total_ms"] for r in recs]),
                     "points": bc.median([r.get("points", 0) for r in recs]),
                     "flip": float(np.mean([r["flip"] for r in recs])),
                     "psnr": float(np.mean([r["psnr"] for r in recs])),
                     "ssim": float(np.mean([r["ssim"] for r in recs])),
                     "empty_lookups": int(sum(r["empty_lookups"] for r in recs)),
                     "worker": who, "device": dev.caps.name})
    mvr = {r["setting"]: r["total_ms"] for r in rows if r["technique"] == "mvr"}
    for r in rows:
        base = mvr.get(base_setting(r["setting"]))
        r["x_mvr"] = base / r["total_ms"] if base is not None and r["total_ms"] > 0 else float("nan")
    return rows


def smoke_tradeoff(args):
    args.frames, args.warmup, args.size, args.resolution = 2, 0, 0.01, "64x36"
    args.cube_res, args.density_scale, args.ref_res, args.reflectors = "16,32", "1,2", 64, 2
    args.lod_tolerance = "0,1"


def run_tradeoff(argv) -> int:
    args = tradeoff_parser().parse_args(argv)
    if args.smoke:
        smoke_tradeoff(args)
    bc.check_counts(args)
    res = bc.resolution(args.resolution)
    cres = bc.int_list(args.cube_res, "--cube-res")
    dens = bc.float_list(args.density_scale, "--density-scale")
    lods = bc.float_list(args.lod_tolerance, "--lod-tolerance", allow_zero=True)
    configs = tradeoff_configs(cres, dens, lods)
    if args.cluster is not None:
        from .bench_dask import run_tradeoff_on_cluster  # Dask is imported only here
        rows, env = run_tradeoff_on_cluster(args, res, configs, tradeoff_groups(configs))
    else:
        from .device import default_device
        dev = default_device(args.device)
        env = bc.environment(dev)
        bc.stderr(f"tradeoff: {env['device']}")
        scene = bc.breakfast(args.reflectors, args.size, res, args.warmup + args.frames)
        if not args.no_verify:
            bc.verify(scene, dev, res, log=bc.stderr)
        frames = bc.frame_indices(scene.animation.frames, args.warmup, args.frames)
        refs = reference_images(scene, dev, res, frames[args.warmup:], args.ref_res)
        rows = measure_tradeoff(scene, dev, res, configs, frames, args.warmup, refs)
    for t in bc.TECHS:
        idx = [i for i, r in enumerate(rows) if r["technique"] == t]
        front = pareto([(rows[i]["total_ms"], rows[i]["flip"]) for i in idx])
        for j, i in enumerate(idx):
            rows[i]["pareto"] = j in front
    header = ["technique", "setting", "total ms", "× vs MVR", "points", "FLIP mean", "PSNR dB", "SSIM",
              "eye empty lookups", "Pareto", "worker", "device"]
    md = bc.markdown_table(header, [[r["technique"], r["setting"], r["total_ms"], f"{r['x_mvr']:.2f}×",
                                     int(r["points"]), f"{r['flip']:.4f}", f"{r['psnr']:.1f}", f"{r['ssim']:.4f}",
                                     r["empty_lookups"], "★" if r["pareto"] else "", r["worker"], r["device"]]
                                    for r in rows])
    where = (f"on a Dask cluster ({args.cluster}: {env['n_workers']} workers; each setting's techniques and its "
             f"reference in one task on one worker)" if args.cluster is not None else "in-process")
    print(f"Speed–accuracy trade on {env['device_name']} {where} (breakfast room, size {args.size}, "
          f"{args.reflectors} reflectors, eye {res[0]}x{res[1]}; error vs MVR with fixed {args.ref_res}^2 cube maps; "
          f"median ms of {args.frames} frames after {args.warmup} warm-up, errors averaged over them; × vs MVR: "
          f"MVR's time at the same cube-map setting over the row's, same run and device)\n")
    print(md)
    doc = {"bench": "tradeoff", "env": env, "args": vars(args), "rows": rows}
    paths = bc.write_outputs(args.out_dir, "tradeoff", doc, rows)
    png = plot_tradeoff(rows, f"{args.out_dir}/tradeoff.png",
                        f"{env['device_name']}: breakfast size {args.size}, {args.reflectors} reflectors")
    bc.stderr(f"wrote {paths['json']}, {paths['csv']} and {png}")
    return 0


COLORS = {"mvr": "tab:blue", "vir": "tab:orange", "epr": "tab:green"}


def plot_tradeoff(rows, path, title) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for t in bc.TECHS:
        rr = [r for r in rows if r["technique"] == t]
        ax.scatter([r["total_ms"] for r in rr], [max(r["flip"], 1e-5) for r in rr], color=COLORS[t],
                   label=t.upper(), alpha=0.6)
        fr = sorted([r for r in rr if r["pareto"]], key=lambda r: r["total_ms"])
        ax.step([r["total_ms"] for r in fr], [max(r["flip"], 1e-5) for r in fr], where="post", color=COLORS[t])
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("device time per frame (ms, median)")
    ax.set_ylabel("FLIP mean vs MVR 1024² (lower is better)")
    ax.set_title(title, fontsize=9)
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------
# scaling
# --------------------------------------------------------------------------------------------

def scaling_parser():
    p = argparse.ArgumentParser(prog="epr bench scaling", description=__doc__.split("\n")[6])
    bc.add_common(p, frames=3, warmup=1, size=0.05, res="320x180")
    p.add_argument("--reflectors", type=int, default=5, help="reflectors on the triangle and resolution axes")
    p.add_argument("--size-factors", default="0.25,0.5,1,2", help="triangle axis: multiples of --size")
    p.add_argument("--reflector-counts", default="1,5,10,20", help="reflector axis")
    p.add_argument("--cube-res", default="64,128,256,512", help="resolution axis (fixed cube maps)")
    return p


def run_scaling(argv) -> int:
    args = scaling_parser().parse_args(argv)
    if args.smoke:
        args.frames, args.warmup, args.size, args.resolution = 2, 0, 0.01, "64x36"
        args.size_factors, args.reflector_counts, args.cube_res, args.reflectors = "0.5,1", "1,2", "16,32", 2
    bc.check_counts(args)
    res = bc.resolution(args.resolution)
    factors = bc.float_list(args.size_factors, "--size-factors")
    counts = bc.int_list(args.reflector_counts, "--reflector-counts")
    cres = bc.int_list(args.cube_res, "--cube-res")
    from .device import default_device
    dev = default_device(args.device)
    env = bc.environment(dev)
    bc.stderr(f"scaling: {env['device']}")
    knobs = bc.paper_knobs()
    rows = []
    verified = set()

    def point(axis, x, n_refl, size, kn):
        scene = bc.breakfast(n_refl, size, res, args.warmup + args.frames)
        if not args.no_verify and (n_refl, size) not in verified:
            bc.verify(scene, dev, res, log=bc.stderr)
            verified.add((n_refl, size))
        rs = {t: bc.renderer(scene, t, dev, res, **kn) for t in bc.TECHS}
        per = _interleaved(rs, bc.frame_indices(scene.animation.frames, args.warmup, args.frames), args.warmup)
        tris = rs["mvr"].geometry.n_triangles
        for t in bc.TECHS:
            rows.append({"axis": axis, "x": x, "technique": t, "triangles": tris, "reflectors": n_refl,
                         "total_ms": bc.median([r["total_ms"] for r in per[t]]),
                         "cubemap_ms": bc.median([r["cubemap_ms"] for r in per[t]]),
                         "points": bc.median([r.get("points", 0) for r in per[t]])})
        bc.stderr(f"scaling: {axis} = {x}: " + ", ".join(f"{t} {rows[-3 + i]['total_ms']:.1f} ms"
                                                        for i, t in enumerate(bc.TECHS)))

    for f in factors:
        scene_size = args.size * f
        point("triangles", None, args.reflectors, scene_size, knobs)
        for r in rows[-3:]:
            r["x"] = r["triangles"]
    for n in counts:
        point("reflectors", n, n, args.size, knobs)
    for c in cres:
        point("cube_res", c, args.reflectors, args.size, dict(adaptive=False, cube_res=c))
    slopes, rates = {}, {}
    for axis in ("triangles", "reflectors", "cube_res"):
        for t in bc.TECHS:
            pts = [(r["x"], r["total_ms"]) for r in rows if r["axis"] == axis and r["technique"] == t]
            if len(pts) >= 2 and all(x > 0 and y > 0 for x, y in pts):
                slopes[f"{axis}/{t}"] = float(np.polyfit(np.log([p[0] for p in pts]), np.log([p[1] for p in pts]), 1)[0])
                # and the absolute rate: device ms added per unit of the axis (least-squares line)
                rates[f"{axis}/{t}"] = float(np.polyfit([p[0] for p in pts], [p[1] for p in pts], 1)[0])
    md = bc.markdown_table(["axis", "x", "triangles", "reflectors", "technique", "total ms", "cube-map ms", "points"],
                           [[r["axis"], r["x"], f"{r['triangles']:,}", r["reflectors"], r["technique"], r["total_ms"],
                             r["cubemap_ms"], int(r["points"])] for r in rows])
    sl = bc.markdown_table(["axis"] + [t.upper() for t in bc.TECHS],
                           [[a] + [f"{slopes.get(f'{a}/{t}', float('nan')):.2f}" for t in bc.TECHS]
                            for a in ("triangles", "reflectors", "cube_res")])
    print(f"Scaling on {env['device_name']} (breakfast room, base size {args.size}, eye {res[0]}x{res[1]}; "
          f"median device ms of {args.frames} frames after {args.warmup} warm-up; triangle and reflector axes "
          f"adaptive max 512, resolution axis fixed cube maps)\n")
    print(md)
    print("\nFitted growth rate (log-log slope of total ms against the axis):\n")
    print(sl)
    print(f"\nms added per reflector (least-squares line): " +
          ", ".join(f"{t.upper()} {rates[f'reflectors/{t}']:.2f}" for t in bc.TECHS if f"reflectors/{t}" in rates))
    doc = {"bench": "scaling", "env": env, "args": vars(args), "rows": rows, "slopes": slopes, "rates": rates}
    paths = bc.write_outputs(args.out_dir, "scaling", doc, rows)
    png = plot_scaling(rows, slopes, f"{args.out_dir}/scaling.png", env["device_name"])
    bc.stderr(f"wrote {paths['json']}, {paths['csv']} and {png}")
    return 0


def plot_scaling(rows, slopes, path, title) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    for ax, axis, xl in zip(axes, ("triangles", "reflectors", "cube_res"),
                            ("triangles", "reflectors", "cube-map resolution (fixed)")):
        for t in bc.TECHS:
            pts = sorted((r["x"], r["total_ms"]) for r in rows if r["axis"] == axis and r["technique"] == t)
            if not pts:
                continue
            s = slopes.get(f"{axis}/{t}")
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", color=COLORS[t],
                    label=f"{t.upper()} (slope {s:.2f})" if s is not None else t.upper())
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xl)
        ax.set_ylabel("device ms per frame")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"epr scaling on {title}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
