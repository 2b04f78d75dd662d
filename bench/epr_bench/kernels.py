"""`epr bench kernels`: every kernel of the pipeline timed alone, against the device's ceilings.

Each kernel launch is timed by its OpenCL profiling event: the bench wraps the device's kernel
lookup so every launch the renderer makes is recorded by name (and pyopencl's scan by the events
it leaves on its array); the clear (enqueue_fill_buffer) comes from the renderer's clear_ms.
Median over --iters frames after --warmup. Named cases, including skewed ones (whole fixed cube maps:
the kernels' rates on the full job), and, asked for by name, the paper's regime as it renders
(adaptive maps up to 512², the read mask): `closeup` (the eye close to the table, 1024×576) and
`full` (the full-size room, 2.4M triangles, 512×288); each line gives
the kernel's throughput and its fraction of the device's own ceilings measured in the same run
(kernels/bench.cl: a streaming copy for bandwidth, a random-address 64-bit atom_min for atomics).
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile
from collections import defaultdict

import numpy as np
import pyopencl as cl

from epr.device import event_ms, open_device
from epr.errors import InputError
from epr.scene import load_scene

from epr_bench import common as bc

MF = cl.mem_flags


# --------------------------------------------------------------------------------------------
# ceilings
# --------------------------------------------------------------------------------------------

def ceilings(dev, scale: float, iters: int, warmup: int) -> dict:
    """Streaming-copy GB/s and random 64-bit atom_min atomics/s: the best of `iters` launches (a
    peak, as STREAM reports it; on a shared VM the same launch varies up to 1.6x)."""
    q = dev.queue
    n4 = max(int(16_000_000 * scale), 1 << 16)          # float4s: 256 MB each way at scale 1
    src = cl.Buffer(dev.ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=np.ones(n4 * 4, np.float32))
    dst = cl.Buffer(dev.ctx, MF.WRITE_ONLY, n4 * 16)
    copy = dev.kernel("bench.cl", "stream_copy")
    t = []
    for i in range(warmup + iters):
        ev = copy(q, (_up(n4, 64),), None, src, dst, np.uint32(n4))
        ms = event_ms([ev])
        if i >= warmup:
            t.append(ms)
    copy_ms = min(t)
    n_tex = 6 * 512 * 512
    n_items = max(int(10_000_000 * scale), 1 << 16)
    buf = cl.Buffer(dev.ctx, MF.READ_WRITE, n_tex * 8)
    amin = dev.kernel("bench.cl", "random_atom_min")
    t = []
    for i in range(warmup + iters):
        cl.enqueue_fill_buffer(q, buf, np.uint64(0xFFFFFFFFFFFFFFFF), 0, n_tex * 8)
        ev = amin(q, (_up(n_items, 64),), None, buf, np.uint32(n_tex), np.uint32(n_items), np.uint32(i))
        ms = event_ms([ev])
        if i >= warmup:
            t.append(ms)
    atom_ms = min(t)
    return {"copy_bytes": 32 * n4, "copy_ms": copy_ms, "copy_GBps": 32 * n4 / copy_ms * 1e-6,
            "atomic_items": n_items, "atomic_texels": n_tex, "atomic_ms": atom_ms,
            "atomics_per_s": n_items / atom_ms * 1e3}


def _up(n, m):
    return max(m, (n + m - 1) // m * m)


# --------------------------------------------------------------------------------------------
# recording every launch by kernel name
# --------------------------------------------------------------------------------------------

class _Span:
    """Two markers as one event: from the first's start to the second's end."""

    class _P:
        pass

    def __init__(self, a, b):
        self.a, self.b = a, b

    def wait(self):
        self.b.wait()

    @property
    def profile(self):
        p = self._P()
        p.start, p.end = self.a.profile.start, self.b.profile.end
        return p


class Recorder:
    def __init__(self, dev):
        self.events = defaultdict(list)
        orig = dev.kernel

        def kernel(filename, name, options=()):
            k = orig(filename, name, options)
            rec = self

            class Timed:
                def __call__(self, *a, **kw):
                    ev = k(*a, **kw)
                    rec.events[name].append(ev)
                    return ev

                def __getattr__(self, attr):
                    return getattr(k, attr)
            return Timed()
        dev.kernel = kernel  # instance attribute: shadows the method for this device only

    def wrap_scan(self, technique):
        scan = technique.scan
        rec = self

        # pyopencl's scan leaves no events on its array here (so the renderer's pointgen_ms leaves
        # it out): bracket it with markers on the in-order queue instead
        def timed(ary, *a, **kw):
            q = kw.get("queue") or ary.queue
            m0 = cl.enqueue_marker(q)
            out = scan(ary, *a, **kw)
            rec.events["scan"].append(_Span(m0, cl.enqueue_marker(q)))
            return out
        technique.scan = timed

    def take(self) -> dict:
        out = {name: event_ms(evs) for name, evs in self.events.items()}
        self.events.clear()
        return out


# --------------------------------------------------------------------------------------------
# cases
# --------------------------------------------------------------------------------------------

def _scene_toml(objects: str, frames: int) -> str:
    return f"""background = [0.05, 0.05, 0.08]
[camera]
fov = 60.0
resolution = [64, 48]
[camera.orbit]
center = [0.0, 1.0, 0.0]
radius = 2.5
height = 1.5
start = 20.0
target = [0.0, 0.8, 0.0]
[light]
position = [0.5, 3.0, 0.5]
[animation]
frames = {frames}
orbit = 0.1
{objects}
[[object]]
name = "mirror"
generator = "sphere"
params = {{ radius = 0.3, subdivisions = 3 }}
translate = [0.0, 1.0, 0.0]
reflective = true
"""


def _plane(name, extents, segments, y=0.0, at=(0.0, 0.0)):
    return (f'[[object]]\nname = "{name}"\ngenerator = "plane"\n'
            f'params = {{ extents = [{extents}, {extents}], segments = {segments} }}\n'
            f'translate = [{at[0]}, {y}, {at[1]}]\ncolor = [0.7, 0.6, 0.5]\n')


# The paper's regime, as a user renders it: each case's own eye size and knobs (not --resolution's
# whole fixed maps). Slow (the full-size room alone takes minutes), so only run when named.
REGIME_CASES = ("closeup", "full")


def regime_case(name: str, frames: int, smoke: bool = False):
    """(scene, knobs, eye size, what) of a REGIME_CASES row: 20 reflectors, adaptive maps up to 512²,
    the read mask on (the renderer's defaults)."""
    from epr_bench.table import CLOSEUP_CAMERA, scene_of

    n_refl = 2 if smoke else 20
    if name == "closeup":
        eye, size, cam = ((64, 36) if smoke else (1024, 576)), (0.01 if smoke else 0.1), CLOSEUP_CAMERA
        what = f"the close-up view, breakfast size {size}, {n_refl} reflectors, eye {eye[0]}x{eye[1]}, adaptive <= 512, read mask"
    else:
        eye, size, cam = ((64, 36) if smoke else (512, 288)), (0.01 if smoke else 1.0), {}
        what = f"the full-size room (size {size}), {n_refl} reflectors, eye {eye[0]}x{eye[1]}, adaptive <= 512, read mask"
    return scene_of(n_refl, size, eye, frames, cam), {**bc.paper_knobs()}, eye, what


WHOLE_MAP_CASES = ("breakfast", "one_huge_triangle", "million_tiny", "all_on_one_texel")


def cases(scale: float, size: float, tmp: str, frames: int) -> dict:
    """name -> (scene, cube_res, what it stresses): whole fixed maps at --resolution (WHOLE_MAP_CASES)."""
    out = {}
    out["breakfast"] = (bc.breakfast(5, size, (320, 180), frames), 256,
                        f"the breakfast room at size {size}, 5 reflectors")

    def make(name, objects, what, cube_res=256):
        path = os.path.join(tmp, f"{name}.toml")
        with open(path, "w", encoding="utf-8") as f:
            f.write(_scene_toml(objects, frames))
        out[name] = (load_scene(path), cube_res, what)
    ext = round(6.0 * min(1.0, float(np.sqrt(scale * 50))), 3)
    make("one_huge_triangle", _plane("huge", ext, 1),
         f"one {ext}x{ext} quad (2 triangles) 1 unit under the reflector: ~1M VIR points per triangle at 256^2")
    seg = max(int(np.sqrt(scale * 1_000_000 / 2)), 4)
    make("million_tiny", _plane("tiny", 2.0, seg),
         f"{2 * seg * seg:,} tiny triangles in a 2x2 floor under the reflector")
    seg1 = max(int(np.sqrt(scale * 200_000 / 2)), 4)
    make("all_on_one_texel", _plane("speck", 0.002, seg1, y=-4.0),
         f"{2 * seg1 * seg1:,} triangles in a 2 mm speck 5 units below the reflector: every point on one texel")
    return out


# --------------------------------------------------------------------------------------------
# the bench
# --------------------------------------------------------------------------------------------

# (label, technique, knobs): each technique as configured by default on the device, and EPR's points
# path (direct_centers 64, the default off CPUs), whose emit and splat a CPU's default leaves idle
RUNS = [*((t, t, {}) for t in bc.TECHS), ("epr-points", "epr", bc.POINTS_PATH)]

def parser():
    p = argparse.ArgumentParser(prog="epr bench kernels", description=__doc__.split("\n")[0])
    p.add_argument("--iters", type=int, default=5, help="timed iterations (default 5)")
    p.add_argument("--warmup", type=int, default=2, help="untimed iterations first (default 2)")
    p.add_argument("--scale", type=float, default=1.0,
                   help="size of the synthetic cases and the ceiling kernels, 1 = a million tiny triangles")
    p.add_argument("--size", type=float, default=0.05, help="breakfast-room size knob (default 0.05)")
    p.add_argument("--resolution", default="320x180", help="eye image WxH (default 320x180)")
    p.add_argument("--cases", default=None,
                   help="comma-separated case names (default: every whole-map case; closeup and full, the paper's "
                        "regime as it renders, only when named)")
    p.add_argument("--out-dir", default=None, help="default bench/out; with --smoke bench/out-smoke")
    p.add_argument("--device", default=None)
    p.add_argument("--smoke", action="store_true", help="tiny cases, two iterations")
    p.add_argument("--no-verify", action="store_true")
    return p


def run(argv) -> int:
    args = parser().parse_args(argv)
    if args.out_dir is None:
        args.out_dir = bc.default_out_dir(args.smoke)
    if args.smoke:
        args.iters, args.warmup, args.scale, args.size, args.resolution = 2, 0, 0.002, 0.01, "64x36"
    if args.iters < 1 or args.warmup < 0 or not 0 < args.scale <= 4:
        raise InputError("--iters/--warmup/--scale", "need --iters >= 1, --warmup >= 0, 0 < --scale <= 4")
    res = bc.resolution(args.resolution)
    wanted = None if args.cases is None else case_names(args.cases, WHOLE_MAP_CASES)  # before any work
    dev = open_device(args.device)  # its own device: the recorder wraps this one only
    rec = Recorder(dev)
    env = bc.environment(dev)
    bc.stderr(f"kernels: {env['device']}")
    ceil_scale = args.scale if not args.smoke else 0.02
    ceil = ceilings(dev, ceil_scale, args.iters, args.warmup)
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        frames = args.warmup + args.iters + 1
        all_cases = cases(args.scale, args.size, tmp, frames)
        names = list(all_cases) if wanted is None else wanted
        for cname in names:
            if cname in REGIME_CASES:
                scene, case_knobs, eye, what = regime_case(cname, max(frames, 2), args.smoke)
            else:
                # whole cube maps (no read mask): the kernels' rates are read on the full job, the
                # mask's savings are the ablation's and the tables' business
                scene, cube_res, what = all_cases[cname]
                case_knobs = {"cube_res": 64 if args.smoke else cube_res, "adaptive": False, "read_mask": False}
                eye = res
            if not args.no_verify:
                bc.verify(scene, dev, eye, against_reference=cname == "breakfast", log=bc.stderr)
            for label, tech, knobs in RUNS:
                r = bc.renderer(scene, tech, dev, eye, **case_knobs, **knobs)
                if hasattr(r.technique, "scan"):
                    rec.wrap_scan(r.technique)
                per = defaultdict(list)
                stats = []
                for i in range(args.warmup + args.iters):
                    rec.take()
                    f = r.render(i, read_cubemaps=False)
                    got = rec.take()
                    got["clear (fill_buffer)"] = f.stats["clear_ms"]
                    if i >= args.warmup:
                        for k, v in got.items():
                            per[k].append(v)
                        stats.append(f.stats)
                lines += kernel_lines(cname, what, label, r, per, stats)
    # the ceilings again after the cases; each the better of the two (so fractions are not read
    # against a ceiling measured in a slow spell of a shared machine), and the fractions against them
    late = ceilings(dev, ceil_scale, args.iters, args.warmup)
    ceil_runs = [dict(ceil), late]
    if late["copy_GBps"] > ceil["copy_GBps"]:
        ceil.update({k: late[k] for k in ("copy_bytes", "copy_ms", "copy_GBps")})
    if late["atomics_per_s"] > ceil["atomics_per_s"]:
        ceil.update({k: late[k] for k in ("atomic_items", "atomic_texels", "atomic_ms", "atomics_per_s")})
    bc.stderr("ceilings (before / after the cases): copy " +
              " / ".join(f"{c['copy_GBps']:.1f}" for c in ceil_runs) + " GB/s, random 64-bit atom_min " +
              " / ".join(f"{c['atomics_per_s'] / 1e9:.3f}" for c in ceil_runs) + " G/s")
    for line in lines:
        line["frac_copy"] = line["GBps"] / ceil["copy_GBps"] if line["GBps"] else None
        line["frac_atomic"] = line["atomics_per_s"] / ceil["atomics_per_s"] if line["atomics_per_s"] else None
    header = ["case", "technique", "kernel", "median ms", "items", "throughput", "GB/s", "% copy ceiling",
              "% atomic ceiling"]
    md_rows = [[ln["case"], ln["technique"], ln["kernel"], f"{ln['ms']:.3f}", ln["items_text"], ln["throughput_text"],
                "" if ln["GBps"] is None else f"{ln['GBps']:.2f}",
                "" if ln["frac_copy"] is None else f"{100 * ln['frac_copy']:.1f}%",
                "" if ln["frac_atomic"] is None else f"{100 * ln['frac_atomic']:.1f}%"] for ln in lines]
    print(f"Kernels on {env['device_name']} (median of {args.iters} after {args.warmup} warm-up; "
          f"ceilings this run, the best of {args.iters} launches before and after the cases: streaming copy "
          f"{ceil['copy_GBps']:.1f} GB/s, random 64-bit atom_min {ceil['atomics_per_s'] / 1e9:.3f} G atomics/s)\n")
    print(bc.markdown_table(header, md_rows))
    doc = {"bench": "kernels", "env": env, "args": vars(args), "ceilings": ceil, "ceiling_runs": ceil_runs,
           "lines": lines}
    paths = bc.write_outputs(args.out_dir, "kernels", doc, lines)
    bc.stderr(f"wrote {paths['json']} and {paths['csv']}")
    return 0


def case_names(text, all_cases):
    names = [n.strip() for n in text.split(",") if n.strip()]
    known = [*all_cases, *REGIME_CASES]
    bad = [n for n in names if n not in known]
    if bad:
        raise InputError("--cases", f"unknown case(s) {', '.join(bad)}; known: {', '.join(known)}")
    return names


def kernel_stage(name: str) -> str:
    """The pipeline stage of a kernel entry point: the point programs name theirs per technique and
    lane width (`epr_count_points`, `vir_splat_points8`), the stage is what they share."""
    return re.sub(r"^(?:vir|epr)_(.*?)(?:8)?$", r"\1", name)


def kernel_lines(cname, what, tech, r, per, stats) -> list[dict]:
    """One line per kernel; its fractions of the ceilings are filled in by run()."""
    g = r.geometry
    med = {k: bc.median(v) for k, v in per.items()}
    st = {k: bc.median([s.get(k, 0) for s in stats])
          for k in ("points", "texels_written", "texels_direct", "texels", "views", "triangles_sampled",
                    "level_vertices")}
    n_px = r.width * r.height
    out = []
    for kname, ms in sorted(med.items()):
        stage = kernel_stage(kname)
        items, unit, nbytes, atomics = None, "", None, None
        if stage == "transform_shade":
            items, unit, nbytes = g.n_full_vertices, "vertices/s", g.n_full_vertices * 84
        elif stage == "transform_shade_list":
            items, unit, nbytes = st["level_vertices"], "vertices/s", st["level_vertices"] * 88
        elif stage == "raster_color":
            items, unit = g.n_triangles * st["views"], "triangle-views/s"
        elif stage == "raster_id":
            items, unit = g.n_triangles, "triangles/s"
        elif stage == "count_points":  # EPR: also the texels of the pairs it writes itself
            items, unit, atomics = st["triangles_sampled"], "triangles/s", st["texels_direct"]
        elif stage == "scan":
            items, unit, nbytes = st["triangles_sampled"] + 1, "elements/s", (st["triangles_sampled"] + 1) * 8
        elif stage == "emit_points":
            items, unit, nbytes = st["points"], "points/s", st["points"] * 64
        elif stage == "splat_points":
            items, unit, atomics = st["points"], "points/s", st["texels_written"] - st["texels_direct"]
        elif stage == "composite":
            items, unit = n_px, "pixels/s"
        elif stage == "clear (fill_buffer)":
            items, unit, nbytes = st["texels"], "texels/s", st["texels"] * 8
        rate = items / ms * 1e3 if items and ms > 0 else None
        gbps = nbytes / ms * 1e-6 if nbytes and ms > 0 else None
        aps = atomics / ms * 1e3 if atomics and ms > 0 else None
        tp = f"{rate / 1e6:.2f} M {unit}" if rate else ""
        if aps:
            tp += f"; {aps / 1e6:.1f} M texel atomics/s"
        out.append({"case": cname, "what": what, "technique": tech, "kernel": kname, "stage": stage, "ms": ms,
                    "items": items, "items_text": f"{int(items):,}" if items else "", "unit": unit,
                    "per_s": rate, "throughput_text": tp, "GBps": gbps,
                    "frac_copy": None, "atomics_per_s": aps, "frac_atomic": None,
                    "texels_written": st["texels_written"]})
    return out
