"""`epr bench scaling`: device time as the triangles, the reflectors and the cube maps grow.

Per technique: device time as triangles (0.25x to 2x the size knob), reflectors (1 to 20) and the
cube-map resolution (64 to 512, fixed) grow; a plot and the log-log slope of each. All
configurations of one scene are rendered interleaved frame by frame; medians; warm-up excluded.
"""

from __future__ import annotations

import argparse

import numpy as np

from epr.device import default_device

from epr_bench import common as bc
from epr_bench.sweep import COLORS, interleaved


def parser():
    p = argparse.ArgumentParser(prog="epr bench scaling", description=__doc__.split("\n")[0])
    bc.add_common(p, frames=3, warmup=1, size=0.05, res="320x180")
    p.add_argument("--reflectors", type=int, default=5, help="reflectors on the triangle and resolution axes")
    p.add_argument("--size-factors", default="0.25,0.5,1,2", help="triangle axis: multiples of --size")
    p.add_argument("--reflector-counts", default="1,5,10,20", help="reflector axis")
    p.add_argument("--cube-res", default="64,128,256,512", help="resolution axis (fixed cube maps)")
    return p


def run(argv) -> int:
    args = parser().parse_args(argv)
    if args.smoke:
        args.frames, args.warmup, args.size, args.resolution = 2, 0, 0.01, "64x36"
        args.size_factors, args.reflector_counts, args.cube_res, args.reflectors = "0.5,1", "1,2", "16,32", 2
    bc.check_counts(args)
    res = bc.resolution(args.resolution)
    factors = bc.float_list(args.size_factors, "--size-factors")
    counts = bc.int_list(args.reflector_counts, "--reflector-counts")
    cres = bc.int_list(args.cube_res, "--cube-res")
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
        per = interleaved(rs, bc.frame_indices(scene.animation.frames, args.warmup, args.frames), args.warmup)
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
