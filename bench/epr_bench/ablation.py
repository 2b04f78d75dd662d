"""`epr bench ablation`: what each optimization of the point techniques buys, on and off in one run.

Every option that changes how the point techniques work (and the rasterizer's view cull, whose
MVR row shows what it does for the reference) is flipped one at a time against the default
configuration, on the breakfast room's dynamic sequence with adaptive cube maps (as the table),
all variants interleaved frame by frame on one device. The rows (`variants`): per technique its
default, a row per value in each tuning knob's `ablation` (the registry, `epr.tuning.KNOBS`), and
the written rows (`WRITTEN_ROWS`) of the settings the registry does not hold.

Each row: the technique's median total and per-stage device ms, points, and the final frame's
FLIP and PSNR against MVR's frame of the same run (MVR is rendered alongside as the reference and
the ratio).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from epr.device import open_device
from epr.tuning import KNOBS

from epr_bench import common as bc

# On CPUs EPR's count writes every (triangle, map) pair it can itself, leaving its points idle: the
# settings only EPR's emit and splat read are measured on its points path (as GPUs run it), each
# row read against that path's own row ("direct_centers 64")
POINTS = bc.POINTS_PATH
READ_BY_EPR_POINTS = frozenset({"texel_clamp", "reach_cull", "fused", "splat_lanes"})
DEFAULT_ROW = {"epr": "all kept options on", "vir": "all kept options on", "mvr": "the reference's own configuration"}


@dataclass(frozen=True)
class Variant:
    """One row: `technique` rendered with `setting` = `value` (and the points path where EPR's
    points are what it changes), against the default configuration."""

    technique: str
    setting: str          # the Renderer keyword it flips ("" for the default row)
    value: object
    expected: str         # what it should do (the CSV/JSON's "expected")

    @property
    def knobs(self) -> dict:
        if not self.setting:
            return {}
        points = POINTS if self.technique == "epr" and self.setting in READ_BY_EPR_POINTS else {}
        return {**points, self.setting: self.value}

    @property
    def label(self) -> str:
        if not self.setting:
            return "default"
        v = self.value
        shown = ("on" if v else "off") if isinstance(v, bool) else f"{v:g}" if isinstance(v, float) else str(v)
        return f"{self.setting} {shown}"


# Rows written out: the settings outside the tuning registry (the user's intent: the levels of
# detail); a setting the registry holds is generated from it (`variants`).
WRITTEN_ROWS = [
    Variant("epr", "lod", False, "every triangle of the full meshes sampled, however coarse the cube map"),
    Variant("epr", "lod_tolerance", 0.025, "finer levels: a quarter of the default error, more triangles"),
    Variant("epr", "lod_tolerance", 1.0,
            "coarser levels (the default before 2026-12-18): ten times the error, fewer triangles, silhouettes "
            "move a texel"),
    Variant("vir", "lod", False, "every triangle of the full meshes sampled, however coarse the cube map"),
]


def variants(registry) -> list[Variant]:
    """Every row in table order: per technique (EPR, VIR, MVR) its default, then one row per value
    in each registered knob's `ablation` (for the techniques that read it; its `doc` says what it
    does), then the written rows whose setting the registry does not hold.

    `registry`: name -> knob with `techniques`, `ablation` and `doc` (`epr.tuning.KNOBS`)."""
    rows = []
    for tech in ("epr", "vir", "mvr"):  # EPR first: the rows this bench is for
        rows.append(Variant(tech, "", None, DEFAULT_ROW[tech]))
        rows += [Variant(tech, name, value, knob.doc) for name, knob in registry.items()
                 if tech in knob.techniques for value in knob.ablation]
        rows += [v for v in WRITTEN_ROWS if v.technique == tech and v.setting not in registry]
    return rows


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
    dev = open_device(args.device)
    env = bc.environment(dev)
    n_total = args.warmup + args.frames
    scene = bc.breakfast(args.reflectors, args.size, res, max(n_total, 2))
    knobs = bc.paper_knobs()
    if not args.no_verify:
        bc.verify(scene, dev, res, against_reference=False, log=bc.stderr)
    mvr = bc.renderer(scene, "mvr", dev, res, **knobs)
    runs = [(v.technique, v.label, bc.renderer(scene, v.technique, dev, res, **{**knobs, **v.knobs}), v.knobs,
             v.expected) for v in variants(KNOBS)]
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
