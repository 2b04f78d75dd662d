"""`epr bench tradeoff`: time against error over the knobs, with Pareto fronts.

Per technique: max cube-map resolution (adaptive on) or the fixed resolution (adaptive off), EPR's
density_scale and the point techniques' lod_tolerance; each final frame against a high-quality
reference (MVR with 1024^2 fixed cube maps) by FLIP, PSNR and SSIM; a table and a time-vs-error
plot with Pareto fronts. "× vs MVR" is MVR's time at the same cube-map setting over the row's.

With --cluster local[:N]|ADDRESS the settings become Dask tasks (epr_bench.tradeoff_cluster): one
task renders one cube-map setting for every technique (and EPR's density variants of it) plus the
reference, on one worker and one device, so every ratio and every error stays a same-device,
same-run figure; the rows say which worker (host:pid) and device produced them. Without it:
in-process, no Dask.
"""

from __future__ import annotations

import argparse

from epr.device import default_device

from epr_bench import common as bc
from epr_bench.sweep import (COLORS, measure_tradeoff, pareto, reference_images, tradeoff_configs,
                             tradeoff_groups)
from epr_bench.tradeoff_cluster import run_tradeoff_on_cluster  # loads Dask only when it runs


def parser():
    p = argparse.ArgumentParser(prog="epr bench tradeoff", description=__doc__.split("\n")[0])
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


def smoke_tradeoff(args):
    args.frames, args.warmup, args.size, args.resolution = 2, 0, 0.01, "64x36"
    args.cube_res, args.density_scale, args.ref_res, args.reflectors = "16,32", "1,2", 64, 2
    args.lod_tolerance = "0,1"


def run(argv) -> int:
    args = parser().parse_args(argv)
    if args.smoke:
        smoke_tradeoff(args)
    bc.check_counts(args)
    res = bc.resolution(args.resolution)
    cres = bc.int_list(args.cube_res, "--cube-res")
    dens = bc.float_list(args.density_scale, "--density-scale")
    lods = bc.float_list(args.lod_tolerance, "--lod-tolerance", allow_zero=True)
    configs = tradeoff_configs(cres, dens, lods)
    if args.cluster is not None:
        rows, env = run_tradeoff_on_cluster(args, res, configs, tradeoff_groups(configs))
    else:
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
