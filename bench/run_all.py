"""Regenerate bench/RESULTS.md: run every bench at its recorded full setting, then write the report.

    python bench/run_all.py            # everything (~25 min on the 2-core CPU machine)
    python bench/run_all.py --smoke    # seconds; writes bench/out-smoke/RESULTS.md instead
    python bench/run_all.py --only table,kernels   # rerun some; the others are read from bench/out

The report is assembled from each bench's outputs in bench/out (its Markdown table, command, date,
exit status, plots) and the hand-written method notes in bench/notes/<name>.md and
bench/notes/optimizations.md, so regenerating never loses a section. Run it on an otherwise idle
machine: the figures are only as quiet as the machine.
"""
import argparse
import datetime
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

# name -> (title, epr bench arguments at the recorded full setting); run in this order
BENCHES = {
    "table": ("Table 1 (the paper's, on the breakfast room)",
              ["table", "--size", "0.1", "--resolution", "512x288", "--frames", "6", "--warmup", "1"]),
    "table_hires": ("Table 1 at a 1024×576 eye (the shipped breakfast camera's resolution)",
                    ["table", "--size", "0.1", "--resolution", "1024x576", "--frames", "4", "--warmup", "1"]),
    # the paper's regime (issue #20): the close-up view at 1024x576 and the full-size room, Table 1's
    # frame beside them; the full-size row alone takes minutes
    "table_regime": ("Table 1 in the paper's regime: the close-up view and the full-size room",
                     ["table", "--size", "0.1", "--reflectors", "20", "--rows", "closeup,full", "--frames", "5",
                      "--warmup", "1"]),
    "ablation": ("What each optimization buys (options on and off in one run)",
                 ["ablation", "--size", "0.1", "--resolution", "512x288", "--frames", "8", "--warmup", "1"]),
    "kernels": ("Kernel microbenchmarks",
                ["kernels", "--scale", "1", "--size", "0.05", "--iters", "5", "--warmup", "1"]),
    "kernels_regime": ("Kernel microbenchmarks in the paper's regime (as it renders)",
                       ["kernels", "--cases", "closeup,full", "--iters", "3", "--warmup", "1"]),
    "tradeoff": ("Speed–accuracy trade",
                 ["tradeoff", "--size", "0.05", "--reflectors", "5", "--resolution", "320x180", "--frames", "3",
                  "--warmup", "1"]),
    # mirrors hundreds of pixels across: one cube-map setting (the close-up's adaptive maps are
    # 32²–64² whatever the maximum above 64)
    "tradeoff_closeup": ("Speed–accuracy trade at the close-up view",
                         ["tradeoff", "--view", "closeup", "--resolution", "1024x576", "--reflectors", "20", "--size",
                          "0.1", "--cube-res", "64", "--density-scale", "1", "--lod-tolerance", "0.1", "--ref-res",
                          "256", "--frames", "2", "--warmup", "1"]),
    "scaling": ("Scaling", ["scaling", "--size", "0.05", "--resolution", "320x180", "--frames", "6", "--warmup", "1"]),
    "peer": ("OpenGL peer", ["peer", "--size", "0.1", "--reflectors", "20", "--res", "256", "--frames", "4"]),
    "raypeer": ("Ray-tracer peer (Embree on the CPU)",
                ["peer", "--raytrace", "--size", "0.1", "--reflectors", "20", "--res", "256", "--frames", "4",
                 "--warmup", "1"]),
    "raypeer_hires": ("Ray-tracer peer on Table 1's frames at a 1024×576 eye",
                      ["peer", "--raytrace", "--resolution", "1024x576", "--size", "0.1", "--reflectors", "20", "--res",
                       "256", "--frames", "3", "--warmup", "1"]),
    "raypeer_closeup": ("Ray-tracer peer at the close-up view (1024×576)",
                        ["peer", "--raytrace", "--view", "closeup", "--resolution", "1024x576", "--size", "0.1",
                         "--reflectors", "20", "--res", "256", "--frames", "4", "--warmup", "1"]),
    "tradeoff_cluster": ("The speed–accuracy sweep on a Dask cluster",
                         ["tradeoff", "--size", "0.05", "--reflectors", "5", "--resolution", "320x180",
                          "--frames", "3", "--warmup", "1", "--cluster", "local:2"]),
}
# benches that rerun another bench's code at other settings write into their own folder
SUBDIR = {"tradeoff_cluster": "cluster", "table_hires": "hires", "table_regime": "regime", "raypeer": "raypeer",
          "raypeer_closeup": "raypeer-closeup", "kernels_regime": "kernels-regime", "raypeer_hires": "raypeer-hires", "tradeoff_closeup": "tradeoff-closeup"}
# what a smoke run keeps of a bench's arguments: the ones that choose what it measures (with values)
SMOKE_KEEPS = {"--raytrace": 0, "--view": 1, "--rows": 1, "--cluster": 1, "--cases": 1}
SOAK = ["--frames", "1000", "--size", "160x120", "--cube-res", "64"]
BACKEND = ["--scene", "default", "--size", "320x240", "--cube-res", "128", "--techniques", "mvr,epr",
           "--frames", "30", "--warmup", "3"]
FPS_RENDER = ["render", "-t", "epr", "--frames", "48", "--size", "320x240", "--cube-res", "64", "--quiet"]


def now():
    return datetime.datetime.now().astimezone().isoformat(timespec="seconds")


def record(out, name, command, rc, seconds, stdout, stderr):
    with open(os.path.join(out, f"{name}.md"), "w") as f:
        f.write(stdout)
    with open(os.path.join(out, f"{name}.log"), "w") as f:
        f.write(stderr)
    with open(os.path.join(out, f"{name}.cmd"), "w") as f:
        json.dump({"command": command, "rc": rc, "seconds": seconds, "date": now()}, f)


def smoke_args(args):
    """A bench's arguments for a smoke run: its command, --smoke, and what chooses what it measures."""
    kept = [a for i, a in enumerate(args) if a in SMOKE_KEEPS or (i and SMOKE_KEEPS.get(args[i - 1]) == 1)]
    return [args[0], "--smoke", *kept]


def run_bench(out, name, smoke):
    args = smoke_args(BENCHES[name][1]) if smoke else BENCHES[name][1]
    bench_out = os.path.join(out, SUBDIR[name]) if name in SUBDIR else out
    os.makedirs(bench_out, exist_ok=True)
    cmd = [sys.executable, "-m", "epr_bench", *args, "--out-dir", bench_out]
    shown = "epr bench " + " ".join([*args, "--out-dir", os.path.relpath(bench_out, ROOT)])
    print("running:", shown, file=sys.stderr, flush=True)
    t0 = time.time()
    r = subprocess.run(cmd, capture_output=True, text=True)
    record(out, name, shown, r.returncode, time.time() - t0, r.stdout, r.stderr)
    if r.returncode:
        print(r.stderr[-2000:], file=sys.stderr)


def run_soak(out, smoke):
    rows, logs, t0 = [], [], time.time()
    args = ["--frames", "12", "--warmup", "4", "--size", "48x36", "--cube-res", "16"] if smoke else SOAK
    rc = 0
    for tech in ("mvr", "vir", "epr"):
        path = os.path.join(out, f"soak_{tech}.json")
        cmd = [sys.executable, os.path.join(HERE, "soak.py"), "--technique", tech, *args, "--json", path]
        print("running: python bench/soak.py --technique", tech, " ".join(args), file=sys.stderr, flush=True)
        r = subprocess.run(cmd, capture_output=True, text=True)
        rc |= r.returncode
        logs.append(r.stdout + r.stderr)
        if os.path.exists(path):
            with open(path) as f:
                d = json.load(f)
            rows.append(f"| {tech} | {d['rss_start_mib']:.1f} / {d['rss_end_mib']:.1f} / {d['rss_max_mib']:.1f} | "
                        f"{100 * d['rss_growth']:+.2f}% | {d['device_ms_median_first10']:.2f} → "
                        f"{d['device_ms_median_last10']:.2f} | {100 * d['device_ms_drift']:+.1f}% | "
                        f"{d['device_ms_median']:.2f} / {d['device_ms_p95']:.2f} | {'pass' if d['pass'] else 'FAIL'} |")
    md = ["| technique | RSS start / end / max MiB | RSS growth after warm-up | device ms, median first 10% → "
          "last 10% | drift | device ms median / p95 | limits |", "|---|---|---|---|---|---|---|", *rows]
    record(out, "soak", "python bench/soak.py --technique mvr|vir|epr " + " ".join(args), rc, time.time() - t0,
           "\n".join(md) + "\n", "\n".join(logs))


def run_script(out, name, script, args):
    """A bench that is its own script in bench/ (not an `epr bench` command): run it, keep its
    Markdown (stdout), log (stderr) and JSON (--json) under `name`."""
    cmd = [sys.executable, os.path.join(HERE, script), *args, "--json", os.path.join(out, f"{name}.json")]
    print(f"running: python bench/{script}", " ".join(args), file=sys.stderr, flush=True)
    t0 = time.time()
    r = subprocess.run(cmd, capture_output=True, text=True)
    record(out, name, f"python bench/{script} " + " ".join(args), r.returncode, time.time() - t0, r.stdout, r.stderr)


def run_backend(out, smoke):
    """bench/backend.py: the caller's camera and poses vs the animation; cube maps handed over vs read back."""
    run_script(out, "backend", "backend.py",
               ["--size", "64x48", "--cube-res", "16", "--frames", "2", "--warmup", "1"] if smoke else BACKEND)


def run_accuracy(out, smoke):
    """bench/accuracy.py: technique x lookup x view against exact (raytrace) and ideal cube maps."""
    run_script(out, "accuracy", "accuracy.py",
               ["--runs", "1", "--views", "table1", "--reflectors", "2", "--size-knob", "0.02",
                "--lookups", "nearest,distance:8"] if smoke else ["--runs", "3"])


def run_corpus(out, smoke):
    """bench/lod_corpus.py: levels of detail and per-object cube-map coverage on the mesh corpus."""
    run_script(out, "corpus", "lod_corpus.py", ["--skip-cost"] if smoke else ["--frames", "6", "--warmup", "1"])


def run_cluster_fps(out, smoke):
    """Wall time of one sequence in-process and on a local 2-worker cluster, interleaved."""
    epr_cmd = [os.path.join(os.path.dirname(sys.executable), "epr")]
    frames = "4" if smoke else "48"
    base = [*FPS_RENDER]
    base[base.index("--frames") + 1] = frames
    one = [*base]
    one[one.index("--frames") + 1] = "1"
    # (label, frames, command args): the 1-frame runs give each mode's fixed cost
    modes = [("in-process", int(frames), base), ("--cluster local:2", int(frames), base + ["--cluster", "local:2"]),
             ("in-process, 1 frame", 1, one), ("--cluster local:2, 1 frame", 1, one + ["--cluster", "local:2"])]
    times = {m[0]: [] for m in modes}
    t0 = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(1 if smoke else 3):  # interleaved, so machine drift hits every mode alike
            for i, (label, _, args) in enumerate(modes):
                outp = os.path.join(tmp, f"{rep}_{i}", "f_%04d.png")
                s = time.perf_counter()
                r = subprocess.run(epr_cmd + args + ["--out", outp], capture_output=True, text=True)
                times[label].append(time.perf_counter() - s if r.returncode == 0 else float("nan"))
    md = ["| mode | frames | wall s per run | median s | frames/s |", "|---|---|---|---|---|"]
    for label, n, _ in modes:
        ts = times[label]
        med = statistics.median(ts)
        md.append(f"| {label} | {n} | {', '.join(f'{t:.2f}' for t in ts)} | {med:.2f} | {n / med:.1f} |")
    record(out, "cluster_fps", "epr " + " ".join(base) + " --out DIR/f_%04d.png [--cluster local:2]", 0,
           time.time() - t0, "\n".join(md) + "\n", "")


def _load(out, n, ext):
    path = os.path.join(out, f"{n}.{ext}")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f) if ext in ("json", "cmd") else f.read()


def _note(name):
    path = os.path.join(HERE, "notes", f"{name}.md")
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [f.read().strip(), ""]


def mark(ok):
    return "**met**" if ok else "**not met**"


def targets(out):
    lines = []
    for folder, eye in ((out, "512×288 eye"), (os.path.join(out, "hires"), "1024×576 eye")):
        lines += _table_targets(_load(folder, "table", "json"), eye)
    lines += _regime_targets(_load(os.path.join(out, "regime"), "table", "json"))
    lines += _raypeer_targets(out)
    return "\n".join(lines + _other_targets(out))


WALL_MAX = 1.25  # EPR render()'s wall clock over its device time (issue #20)


def _row_label(r):
    view = r.get("view", "table1")
    name = {"table1": "Table 1's frame", "full": "the full-size room"}.get(view, f"the {view} view")
    return f"{name}, size {r.get('size', 0.1):g}, {r.get('resolution', '')} eye"


def _wall_target(r, label):
    x = r.get("epr_wall_x_device")
    if x is None:
        return []
    return [f"- ({label}) EPR `render()` wall ≤ {WALL_MAX}× its device time (median of per-frame ratios): {x:.2f}× — "
            f"{mark(x <= WALL_MAX)}" + ("" if x <= WALL_MAX else f" (gap {x / WALL_MAX:.2f}×)")]


def _regime_targets(t):
    """The paper's regime rows (issue #20): EPR >= 3x MVR and >= 2x VIR at the close-up view and at
    full size, and every row's wall over device time."""
    lines = []
    for r in (t or {}).get("rows", []):
        label = _row_label(r)
        if r.get("view", "table1") != "table1" or r.get("size", 0.1) != 0.1:
            for want, other in ((3, "mvr"), (2, "vir")):
                x = r[f"epr_x_{other}"]
                lines.append(f"- ({label}) EPR ≥ {want}× faster than {other.upper()}: {x:.2f}× — {mark(x >= want)}"
                             f"{_gap(want, x)}")
        lines += _wall_target(r, label)
    return lines


def _raypeer_targets(out):
    """Issue #20's ray-tracer targets: EPR's frame <= 1/2 of Embree's ray-traced one of the same
    pixels, EPR's whole cube maps >= 5x faster than Embree casting them (wall clock, same run)."""
    lines = []
    for name in ("raypeer", "raypeer_hires", "raypeer_closeup"):
        d = _load(os.path.join(out, SUBDIR[name]), "peer_raytrace", "json")
        for row in (d or {}).get("rows", []):
            label = f"{row['view']} view, {row['resolution']} eye, {row['reflectors']} reflectors"
            x, w = row["embree_rt_x_epr_wall"], row["embree_cubes_x_eprw_wall"]
            lines.append(f"- ({label}) EPR's frame ≤ ½ of Embree's ray-traced frame (wall; embreex casts ray by ray, "
                         f"an upper bound on EPR's lead): {x:.2f}× — {mark(x >= 2)}{_gap(2, x)}")
            lines.append(f"- ({label}) EPR's whole cube maps ≥ 5× faster than Embree casting them (wall): {w:.2f}× — "
                         f"{mark(w >= 5)}{_gap(5, w)}")
    return lines


def _table_targets(t, eye):
    lines = []
    if t:
        rows = {r["reflectors"]: r for r in t["rows"]}
        r = rows.get(max(rows))
        n = r["reflectors"]
        lines.append(f"- ({eye}) EPR ≥ 3× faster than MVR at {n} reflectors: {r['epr_x_mvr']:.2f}× — "
                     f"{mark(r['epr_x_mvr'] >= 3)}" + ("" if r['epr_x_mvr'] >= 3 else f" (gap {3 / r['epr_x_mvr']:.2f}×)"))
        lines.append(f"- ({eye}) EPR ≥ 2× faster than VIR at {n} reflectors: {r['epr_x_vir']:.2f}× — "
                     f"{mark(r['epr_x_vir'] >= 2)}" + ("" if r['epr_x_vir'] >= 2 else f" (gap {2 / r['epr_x_vir']:.2f}×)"))
        lines.append(f"- ({eye}) FLIP mean < 0.05 (EPR vs MVR, median over frames): {r['epr_flip']:.4f} (worst frame "
                     f"{r['epr_flip_max']:.4f}) — {mark(r['epr_flip'] < 0.05)}")
        lines.append(f"- ({eye}) no eye-visible holes (EPR empty lookups over all timed frames): "
                     f"{r['epr_empty_lookups_total']} — {mark(r['epr_empty_lookups_total'] == 0)}")
        ratio = r["epr_points"] / max(r["vir_points"], 1)
        lines.append(f"- ({eye}) EPR points ≤ 1/3 of VIR's at {n} reflectors: {r['epr_points']:,.0f} vs {r['vir_points']:,.0f} "
                     f"= {ratio:.2f} — {mark(ratio <= 1 / 3)}")
        lines += _wall_target(r, eye)
    return lines


def _gap(want, got) -> str:
    """' (gap 2.5×)' when got falls short of want (both larger-is-better), else ''."""
    return "" if got >= want else f" (gap {want / got:.2f}×)" if got > 0 else " (gap: none measured)"


def _other_targets(out):
    lines = []
    k = _load(out, "kernels", "json")
    if k:
        for ln in k["lines"]:
            stage = ln.get("stage", ln["kernel"])  # (runs before the entry points were named per technique)
            if stage == "emit_points" and ln.get("frac_copy") and ln["case"] == "breakfast":
                lines.append(f"- point generation ≥ half its bandwidth floor ({ln['technique'].upper()}, breakfast case: "
                             f"emit_points' bytes written and read per second over the streaming-copy ceiling): "
                             f"{100 * ln['frac_copy']:.0f}% of {k['ceilings']['copy_GBps']:.1f} GB/s"
                             f" — {mark(ln['frac_copy'] >= 0.5)}{_gap(0.5, ln['frac_copy'])}")
            if stage == "splat_points" and ln["frac_atomic"] and ln["case"] == "breakfast":
                lines.append(f"- splat kernel ≥ half the atomic ceiling ({ln['technique'].upper()}, breakfast case): "
                             f"{100 * ln['frac_atomic']:.0f}% of {k['ceilings']['atomics_per_s'] / 1e9:.3f} G atomics/s"
                             f" — {mark(ln['frac_atomic'] >= 0.5)}{_gap(0.5, ln['frac_atomic'])}")
        # EPR's count writes pairs' texels itself (on CPUs by default every pair it can, so its splat
        # has nothing to do): the same target read over every texel write, the count's and the splat's
        for c in k["lines"]:
            if c.get("stage", c["kernel"]) != "count_points" or c["case"] != "breakfast" or not c.get("atomics_per_s"):
                continue
            splat = [x for x in k["lines"] if x.get("stage", x["kernel"]) == "splat_points" and x["case"] == "breakfast"
                     and x["technique"] == c["technique"] and x.get("atomics_per_s")]
            # writes per second over both kernels' time: (rate x ms) summed, over the ms summed
            parts = [c, *splat]
            rate = sum(x["atomics_per_s"] * x["ms"] for x in parts) / sum(x["ms"] for x in parts)
            frac = rate / k["ceilings"]["atomics_per_s"]
            kernels = "count_points' own and the splat's, over both kernels' time" if splat else \
                "count_points' own, over its time: it writes every texel"
            lines.append(f"- the same over all its texel writes ({kernels}; {c['technique'].upper()}, "
                         f"breakfast case): {100 * frac:.0f}% — {mark(frac >= 0.5)}{_gap(0.5, frac)}")
    s = _load(out, "scaling", "json")
    if s and "slopes" in s:
        e, m = s["slopes"].get("reflectors/epr"), s["slopes"].get("reflectors/mvr")
        if e is not None and m is not None:
            lines.append(f"- EPR's time grows with reflectors at ≤ 1/3 of MVR's rate, read as relative growth "
                         f"(log-log slope): EPR {e:.2f} vs MVR {m:.2f} — {mark(e <= m / 3)}"
                         + ("" if e <= m / 3 else f" (EPR's is {3 * e / m:.2f}× the allowed)"))
        re_, rm = s.get("rates", {}).get("reflectors/epr"), s.get("rates", {}).get("reflectors/mvr")
        if re_ is not None and rm is not None:
            lines.append(f"- the same, read as absolute growth (device ms added per reflector, least-squares "
                         f"line): EPR {re_:.2f} vs MVR {rm:.2f} ms — {mark(re_ <= rm / 3)}")
    p = _load(out, "peer", "json")
    if p and p.get("rows"):
        row = p["rows"][0]
        for setting in ("adaptive", "fixed"):
            x = row.get(f"epr_{setting}_x_peer_gl")
            if x is not None:
                w = row.get(f"eprw_{setting}_x_peer_gl")
                whole = f"; drawing whole cube maps (read mask off) {w:.2f}×" if w is not None else ""
                lines.append(f"- EPR ≥ 5× faster than the OpenGL peer on the same CPU ({setting} cube maps, "
                             f"{row['reflectors']} reflectors, cube-map device ms vs GL timer queries): {x:.2f}× — "
                             f"{mark(x >= 5)}{_gap(5, x)}{whole}")
    return lines


def section(out, name, title, path):
    c = _load(out, name, "cmd")
    md = _load(out, name, "md")
    parts = [f"## {title}", ""]
    if not c:
        return parts + ["(not run)", ""] + _note(name)
    parts += [f"Command: `{c['command']}` — {c['date']}, {c['seconds']:.0f} s wall, exit {c['rc']}.", ""]
    if c["rc"]:
        log = _load(out, name, "log") or ""
        parts += ["It failed:", "", "```", log.strip()[-1500:], "```", ""]
    parts += [md.strip() if md else "", ""]
    stem = f"{SUBDIR[name]}/{BENCHES[name][1][0]}" if name in SUBDIR else name
    png = os.path.join(out, f"{stem}.png")
    if os.path.exists(png):
        parts += [f"![{name}]({os.path.relpath(png, os.path.dirname(path))})", ""]
    return parts + _note(name)


def floor_section(out):
    """`bench/accuracy_floor.py`'s table (run by hand: about 45 minutes), under the accuracy section."""
    c, md = _load(out, "accuracy_floor", "cmd"), _load(out, "accuracy_floor", "md")
    parts = ["### Why the error floor: the ideal cube map decomposed", ""]
    if not c or not md:
        return parts + ["(not run: `python bench/accuracy_floor.py --scales 1,2,4,8 --json bench/out/accuracy_floor.json`)",
                        ""] + _note("accuracy_floor")
    table = [ln for ln in md.splitlines() if ln.startswith("|")]  # its progress lines come first
    parts += [f"Command: `{c['command']}` — {c['date']}, {c['seconds']:.0f} s wall, exit {c['rc']}.", "",
              *_note("accuracy_floor_method"), *table, ""]
    return parts + _note("accuracy_floor")


def write_report(out, path):
    parts = ["# epr benchmark results", "",
             "Regenerate with `python bench/run_all.py` (every bench at the settings below; `--only NAME,...` "
             "reruns some). Raw JSON/CSV/logs in `bench/out/`; method notes in `bench/notes/`. Device time is the "
             "sum of the OpenCL profiling events of a frame's kernels (`total_ms`); medians over the timed frames, "
             "warm-up excluded, techniques interleaved frame by frame in one process on one device, so ratios are "
             "same-run. Full runs are sized to finish in about 25 minutes together on this 2-core CPU machine, so "
             "the scenes are scaled down from the paper's (size knob 1.0 = 1.5M diffuse triangles + 45K per "
             "reflector).", ""]
    env = None
    for n in BENCHES:
        d = _load(out, n, "json")
        if d and "env" in d:
            env = d["env"]
            break
    if env:
        parts += [f"Device: {env['device']}; host {env['host']} ({env['cpu_count']} CPUs), Python {env['python']}.",
                  ""]
    parts += ["## Where the targets stand", "", targets(out), ""]
    parts += _note("optimizations")
    for n, (title, _) in BENCHES.items():
        parts += section(out, n, title, path)
    parts += section(out, "soak", "Soak: 1000 frames of the default scene", path)
    parts += section(out, "cluster_fps", "Rendering on a cluster: frames per second", path)
    parts += section(out, "backend", "Backend use: the caller's inputs, cube maps handed over", path)
    parts += section(out, "corpus", "Real meshes: levels of detail and per-object coverage against Embree", path)
    parts += section(out, "accuracy", "Accuracy against exact reflections: technique x lookup x view", path)
    parts += floor_section(out)
    parts += ["## Portability: PoCL, Intel's CPU runtime, Oclgrind", ""] + _note("portability")
    with open(path, "w") as f:
        f.write("\n".join(parts))
    print(f"wrote {path}", file=sys.stderr)


def parser():
    p = argparse.ArgumentParser(prog="python bench/run_all.py", description=__doc__.split("\n")[0])
    p.add_argument("--smoke", action="store_true")
    p.add_argument("--only", default=None,
                   help=f"comma-separated: {', '.join([*BENCHES, 'soak', 'cluster_fps', 'backend', 'corpus', 'accuracy'])}")
    p.add_argument("--report-only", action="store_true", help="rewrite RESULTS.md from bench/out without running")
    return p


def main():
    a = parser().parse_args()
    out = os.path.join(HERE, "out-smoke" if a.smoke else "out")
    os.makedirs(out, exist_ok=True)
    names = a.only.split(",") if a.only else [*BENCHES, "soak", "cluster_fps", "backend", "corpus", "accuracy"]
    for n in ([] if a.report_only else names):
        if n == "soak":
            run_soak(out, a.smoke)
        elif n == "backend":
            run_backend(out, a.smoke)
        elif n == "corpus":
            run_corpus(out, a.smoke)
        elif n == "accuracy":
            run_accuracy(out, a.smoke)
        elif n == "cluster_fps":
            run_cluster_fps(out, a.smoke)
        else:
            run_bench(out, n, a.smoke)
    write_report(out, os.path.join(out if a.smoke else HERE, "RESULTS.md"))


if __name__ == "__main__":
    main()
