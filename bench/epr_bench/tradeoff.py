"""`epr bench tradeoff`: time against error over the knobs, with Pareto fronts.

Per technique: max cube-map resolution (adaptive on) or the fixed resolution (adaptive off), EPR's
density_scale and the point techniques' lod_tolerance, and the mirror lookups (--lookups, at the
largest adaptive setting); each final frame against a high-quality reference (MVR with 1024^2
fixed cube maps) by FLIP, PSNR and SSIM, and against the exact one-bounce reflections
(`raytrace`, Embree) by FLIP and MAE over the mirror pixels and over the image; a table and a
time-vs-error plot with Pareto fronts (against exact; with --no-exact, against MVR 1024^2).
"× vs MVR" is MVR's time at the same cube-map setting (and lookup) over the row's. --view closeup: a close-up
whose mirrors cover hundreds of pixels (bench/accuracy.py's: orbit radius 1.2, height 1.9, target
(0, 1.9, -1)).

With --cluster local[:N]|ADDRESS the settings become Dask tasks (epr_bench.tradeoff_cluster): one
task renders one cube-map setting for every technique (and EPR's density variants of it) plus the
reference, on one worker and one device, so every ratio and every error stays a same-device,
same-run figure; the rows say which worker (host:pid) and device produced them. Without it:
in-process, no Dask.
"""

from __future__ import annotations

import argparse

from epr import load_scene
from epr.device import default_device
from epr.errors import InputError

from epr_bench import common as bc
from epr_bench.sweep import (COLORS, exact_references, measure_tradeoff, pareto, reference_images, tradeoff_configs,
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
    p.add_argument("--lookups", default="distance:16,nearest+bilinear,distance:16+bilinear",
                   help="mirror lookups measured beside nearest at the largest adaptive setting: "
                        "LOOKUP[:STEPS][+bilinear], comma-separated ('' for none)")
    p.add_argument("--view", choices=tuple(VIEWS), default="table",
                   help="table: the orbit of Table 1's sequence; closeup: a close-up of mirrors hundreds of pixels across")
    p.add_argument("--no-exact", action="store_true",
                   help="no exact reference (it needs Embree: the 'embreex' extra); errors against MVR only")
    p.add_argument("--cluster", default=None, metavar="local[:N]|ADDRESS",
                   help="run the sweep's settings as Dask tasks: on a local cluster of N worker processes, or "
                        "on the scheduler at ADDRESS (needs the extra: pip install -e '.[cluster]'); each task "
                        "renders one cube-map setting for every technique, so each row's ratio and error come "
                        "from one worker and one device")
    return p


# camera overrides of the views (the close-up: bench/accuracy.py's)
VIEWS = {"table": {}, "closeup": {"orbit": {"radius": 1.2, "height": 1.9, "target": [0.0, 1.9, -1.0]}}}


def smoke_tradeoff(args):
    args.frames, args.warmup, args.size, args.resolution = 2, 0, 0.01, "64x36"
    args.cube_res, args.density_scale, args.ref_res, args.reflectors = "16,32", "1,2", 64, 2
    args.lod_tolerance, args.lookups = "0,1", "distance:4+bilinear"


def lookup_configs(specs: str, max_res: int) -> dict:
    """{(technique, label): knobs} of each lookup in `specs` (LOOKUP[:STEPS][+bilinear]) at adaptive max_res."""
    out = {}
    for spec in filter(None, (s.strip() for s in specs.split(","))):
        head, _, filt = spec.partition("+")
        lookup, _, steps = head.partition(":")
        knobs = dict(adaptive=True, max_cube_res=max_res, min_cube_res=min(16, max_res), lookup=lookup,
                     lookup_steps=int(steps) if steps else 16, lookup_filter=filt or "nearest")
        for t in bc.TECHS:
            out[(t, f"adaptive max {max_res}, lookup {spec}")] = knobs
    return out


def view_scene(args, res):
    """bc.breakfast's scene, with the camera of --view."""
    frames = max(args.warmup + args.frames, 2)
    camera = {"resolution": [int(res[0]), int(res[1])], **VIEWS[args.view]}
    return load_scene("breakfast", generator={"reflectors": int(args.reflectors), "size": float(args.size), "seed": 1},
                      camera=camera, animation={"frames": frames})


def run(argv) -> int:
    args = parser().parse_args(argv)
    if args.smoke:
        smoke_tradeoff(args)
    bc.check_counts(args)
    res = bc.resolution(args.resolution)
    cres = bc.int_list(args.cube_res, "--cube-res")
    dens = bc.float_list(args.density_scale, "--density-scale")
    lods = bc.float_list(args.lod_tolerance, "--lod-tolerance", allow_zero=True)
    configs = {**tradeoff_configs(cres, dens, lods), **lookup_configs(args.lookups, max(cres))}
    exact = not args.no_exact and args.cluster is None
    if args.cluster is not None:
        if args.view != "table":
            raise InputError("--view", "the cluster sweep renders the table view only")
        rows, env = run_tradeoff_on_cluster(args, res, configs, tradeoff_groups(configs))
    else:
        dev = default_device(args.device)
        env = bc.environment(dev)
        bc.stderr(f"tradeoff: {env['device']}")
        scene = view_scene(args, res)
        if not args.no_verify:
            bc.verify(scene, dev, res, log=bc.stderr)
        frames = bc.frame_indices(scene.animation.frames, args.warmup, args.frames)
        refs = reference_images(scene, dev, res, frames[args.warmup:], args.ref_res)
        exact_refs = exact_references(scene, dev, res, frames[args.warmup:]) if exact else None
        rows = measure_tradeoff(scene, dev, res, configs, frames, args.warmup, refs, exact_refs)
    error_key = "flip_exact_mirror" if exact else "flip"
    for t in bc.TECHS:
        idx = [i for i, r in enumerate(rows) if r["technique"] == t]
        front = pareto([(rows[i]["total_ms"], rows[i][error_key]) for i in idx])
        for j, i in enumerate(idx):
            rows[i]["pareto"] = j in front
    exact_cols = ["FLIP exact mirror", "MAE exact mirror", "FLIP exact image", "MAE exact image"] if exact else []
    header = ["technique", "setting", "total ms", "× vs MVR", "points", "FLIP vs MVR", "PSNR dB", "SSIM",
              *exact_cols, "eye empty lookups", "Pareto", "worker", "device"]
    md = bc.markdown_table(header, [[r["technique"], r["setting"], r["total_ms"], f"{r['x_mvr']:.2f}×",
                                     int(r["points"]), f"{r['flip']:.4f}", f"{r['psnr']:.1f}", f"{r['ssim']:.4f}",
                                     *([f"{r[k]:.4f}" for k in ("flip_exact_mirror", "mae_exact_mirror", "flip_exact",
                                                                "mae_exact")] if exact else []),
                                     r["empty_lookups"], "★" if r["pareto"] else "", r["worker"], r["device"]]
                                    for r in rows])
    where = (f"on a Dask cluster ({args.cluster}: {env['n_workers']} workers; each setting's techniques and its "
             f"reference in one task on one worker)" if args.cluster is not None else "in-process")
    against = ("errors vs the exact one-bounce reflections (raytrace, Embree; FLIP and MAE over the mirror pixels "
               "and over the image) and vs MVR with fixed " if exact else "error vs MVR with fixed ")
    pareto_of = "FLIP exact mirror" if exact else "FLIP vs MVR"
    print(f"Speed–accuracy trade on {env['device_name']} {where} (breakfast room, view {args.view}, size {args.size}, "
          f"{args.reflectors} reflectors, eye {res[0]}x{res[1]}; {against}{args.ref_res}^2 cube maps; "
          f"Pareto fronts of total ms against {pareto_of}; "
          f"median ms of {args.frames} frames after {args.warmup} warm-up, errors averaged over them; × vs MVR: "
          f"MVR's time at the same cube-map setting (and lookup) over the row's, same run and device)\n")
    print(md)
    doc = {"bench": "tradeoff", "env": env, "args": vars(args), "rows": rows}
    paths = bc.write_outputs(args.out_dir, "tradeoff", doc, rows)
    png = plot_tradeoff(rows, f"{args.out_dir}/tradeoff.png",
                        f"{env['device_name']}: breakfast size {args.size}, {args.reflectors} reflectors, "
                        f"view {args.view}", error_key)
    bc.stderr(f"wrote {paths['json']}, {paths['csv']} and {png}")
    return 0


def plot_tradeoff(rows, path, title, error_key="flip") -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for t in bc.TECHS:
        rr = [r for r in rows if r["technique"] == t]
        ax.scatter([r["total_ms"] for r in rr], [max(r[error_key], 1e-5) for r in rr], color=COLORS[t],
                   label=t.upper(), alpha=0.6)
        fr = sorted([r for r in rr if r["pareto"]], key=lambda r: r["total_ms"])
        ax.step([r["total_ms"] for r in fr], [max(r[error_key], 1e-5) for r in fr], where="post", color=COLORS[t])
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("device time per frame (ms, median)")
    ax.set_ylabel("FLIP mean of the mirror pixels vs exact (lower is better)" if error_key == "flip_exact_mirror"
                  else "FLIP mean vs MVR 1024² (lower is better)")
    ax.set_title(title, fontsize=9)
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
