"""Regenerate bench/RESULTS.md: run every bench at its recorded full setting, then write the report.

    python bench/run_all.py            # all benches (~10 min on the 2-core CPU machine)
    python bench/run_all.py --smoke    # seconds; writes bench/out-smoke/RESULTS.md instead
    python bench/run_all.py --only table,kernels   # rerun some; the others are read from bench/out
"""
import argparse
import datetime
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
FULL = {  # the settings RESULTS.md records (sized for <= 15 min of wall time on 2 CPU cores)
    "table": ["--size", "0.1", "--resolution", "512x288", "--frames", "6", "--warmup", "1"],
    "kernels": ["--scale", "1", "--size", "0.05", "--iters", "5", "--warmup", "1"],
    "tradeoff": ["--size", "0.05", "--reflectors", "5", "--resolution", "320x180", "--frames", "3", "--warmup", "1"],
    "scaling": ["--size", "0.05", "--resolution", "320x180", "--frames", "3", "--warmup", "1"],
}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--smoke", action="store_true")
    p.add_argument("--only", default=None)
    a = p.parse_args()
    out = os.path.join(HERE, "out-smoke" if a.smoke else "out")
    os.makedirs(out, exist_ok=True)
    names = a.only.split(",") if a.only else list(FULL)
    for n in names:
        args = ["--smoke"] if a.smoke else FULL[n]
        cmd = [sys.executable, "-m", "epr.bench_cli", n, *args, "--out-dir", out]
        t0 = time.time()
        print("running: epr bench", n, " ".join(args), file=sys.stderr, flush=True)
        r = subprocess.run(cmd, capture_output=True, text=True)
        with open(os.path.join(out, f"{n}.md"), "w") as f:
            f.write(r.stdout)
        with open(os.path.join(out, f"{n}.log"), "w") as f:
            f.write(r.stderr)
        with open(os.path.join(out, f"{n}.cmd"), "w") as f:
            json.dump({"command": "epr bench " + " ".join([n, *args, "--out-dir", os.path.relpath(out, os.path.dirname(HERE))]),
                       "rc": r.returncode, "seconds": time.time() - t0,
                       "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds")}, f)
        if r.returncode:
            print(r.stderr[-2000:], file=sys.stderr)
    write_report(out, os.path.join(out if a.smoke else HERE, "RESULTS.md"))


def _load(out, n, ext):
    path = os.path.join(out, f"{n}.{ext}")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f) if ext in ("json", "cmd") else f.read()


def targets(out):
    lines = []
    t = _load(out, "table", "json")
    if t:
        rows = {r["reflectors"]: r for r in t["rows"]}
        r = rows.get(max(rows))
        n = r["reflectors"]
        def mark(ok):
            return "**met**" if ok else "**not met**"
        lines.append(f"- EPR ≥ 3× faster than MVR at {n} reflectors: {r['epr_x_mvr']:.2f}× — {mark(r['epr_x_mvr'] >= 3)}")
        lines.append(f"- EPR ≥ 2× faster than VIR at {n} reflectors: {r['epr_x_vir']:.2f}× — {mark(r['epr_x_vir'] >= 2)}")
        lines.append(f"- FLIP mean < 0.05 (EPR vs MVR, median over frames): {r['epr_flip']:.4f} (worst frame "
                     f"{r['epr_flip_max']:.4f}) — {mark(r['epr_flip'] < 0.05)}")
        lines.append(f"- no eye-visible holes (EPR empty lookups over all timed frames): "
                     f"{r['epr_empty_lookups_total']} — {mark(r['epr_empty_lookups_total'] == 0)}")
        ratio = r["epr_points"] / max(r["vir_points"], 1)
        lines.append(f"- EPR points ≤ 1/3 of VIR's at {n} reflectors: {r['epr_points']:,.0f} vs {r['vir_points']:,.0f} "
                     f"= {ratio:.2f} — {mark(ratio <= 1 / 3)}")
    k = _load(out, "kernels", "json")
    if k:
        sp = [ln for ln in k["lines"] if ln["kernel"] == "splat_points" and ln["frac_atomic"]]
        for ln in sp:
            if ln["case"] == "breakfast":
                lines.append(f"- splat kernel ≥ half the atomic ceiling ({ln['technique'].upper()}, breakfast case): "
                             f"{100 * ln['frac_atomic']:.0f}% of {k['ceilings']['atomics_per_s'] / 1e9:.3f} G atomics/s — "
                             f"{'**met**' if ln['frac_atomic'] >= 0.5 else '**not met**'}")
    lines.append("- EPR ≥ 5× faster than the OpenGL peer: **not measured** (item 5, bench/peers/, not built yet)")
    return "\n".join(lines)


def write_report(out, path):
    parts = ["# epr benchmark results", "",
             "Regenerate with `python bench/run_all.py` (all benches at the settings below; "
             "`--only NAME,...` reruns some). Raw JSON/CSV/logs in `bench/out/`. Device time is the sum of "
             "the OpenCL profiling events of a frame's kernels (`total_ms`); medians over the timed frames, "
             "warm-up excluded, techniques interleaved frame by frame. Full runs are sized to finish within "
             "about 15 minutes of wall time together on this 2-core CPU machine, so the scenes are scaled down "
             "from the paper's (size knob 1.0 = 1.5M diffuse triangles + 45K per reflector).", ""]
    env = None
    for n in FULL:
        d = _load(out, n, "json")
        if d:
            env = d["env"]
            break
    if env:
        parts += [f"Device: {env['device']}; host {env['host']} ({env['cpu_count']} CPUs), Python {env['python']}.", ""]
    parts += ["## Where the targets stand", "", targets(out), ""]
    titles = {"table": "Table 1 (the paper's, on the breakfast room)", "kernels": "Kernel microbenchmarks",
              "tradeoff": "Speed–accuracy trade", "scaling": "Scaling"}
    for n in FULL:
        c = _load(out, n, "cmd")
        md = _load(out, n, "md")
        parts += [f"## {titles[n]}", ""]
        if not c:
            parts += ["(not run)", ""]
            continue
        parts += [f"Command: `{c['command']}` — {c['date']}, {c['seconds']:.0f} s wall, exit {c['rc']}.", ""]
        if c["rc"]:
            log = _load(out, n, "log") or ""
            parts += ["It failed:", "", "```", log.strip()[-1500:], "```", ""]
        parts += [md.strip() if md else "", ""]
        png = os.path.join(out, f"{n}.png")
        if os.path.exists(png):
            parts += [f"![{n}]({os.path.relpath(png, os.path.dirname(path))})", ""]
    parts += ["## OpenGL peer", "",
              "Not built yet (issue item 5): `bench/peers/` would render the same cube maps with moderngl on a "
              "headless EGL context (Debian packages libegl1, libegl-mesa0, libgl1-mesa-dri), six passes per cube "
              "map with object frustum and back-face culling, timed in the same run and compared texel by texel "
              "with epr's MVR. DESIGN.md's earlier measurement on Mesa llvmpipe: 262 ms per 256² cube map of "
              "1.5M triangles, 88 ms with culling.", ""]
    with open(path, "w") as f:
        f.write("\n".join(parts))
    print(f"wrote {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
