"""Soak: render N frames of a scene with one renderer and check that nothing accumulates.

Host memory (RSS, read from /proc/self/statm) is sampled after a warm-up and every frame; the
device time of each frame is the sum of its stages' OpenCL profiling events (stats total_ms).
Prints a table, writes JSON, and exits 1 if RSS grows more than --max-rss-growth (5 %) after
the warm-up or the median frame time of the last 10 % of frames exceeds that of the first 10 %
(after warm-up) by more than --max-drift (20 %).

    python bench/soak.py --frames 1000 --technique epr --size 160x120 --cube-res 64 --json out/soak.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import time

import numpy as np

PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE


def parse_size(text):
    try:
        w, h = (int(x) for x in text.lower().split("x"))
        if w < 1 or h < 1:
            raise ValueError
        return w, h
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH with positive integers, got {text!r}") from None


def positive(text):
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="default")
    ap.add_argument("--frames", type=positive, default=1000)
    ap.add_argument("--warmup", type=positive, default=20, help="frames before the RSS baseline")
    ap.add_argument("--technique", choices=("mvr", "vir", "epr"), default="epr")
    ap.add_argument("--size", type=parse_size, default=(160, 120))
    ap.add_argument("--cube-res", type=positive, default=64)
    ap.add_argument("--device", default=None)
    ap.add_argument("--json", default=None, help="write the figures here (default: out/soak_<technique>.json)")
    ap.add_argument("--max-rss-growth", type=float, default=0.05)
    ap.add_argument("--max-drift", type=float, default=0.20)
    a = ap.parse_args(argv)

    import epr
    from epr.errors import EprError

    try:
        scene = epr.load_scene(a.scene)
        r = epr.Renderer(scene, a.technique, a.cube_res, device=a.device, size=a.size)
    except EprError as e:
        print(f"soak: {e}", file=sys.stderr)
        return 2
    n_anim = scene.animation.frames
    device_ms, wall_ms, rss = [], [], []
    warm = min(a.warmup, a.frames)
    rss_start = None
    for i in range(warm + a.frames):
        t0 = time.perf_counter()
        f = r.render(i % n_anim, read_cubemaps=False)
        wall = (time.perf_counter() - t0) * 1e3
        if not np.isfinite(f.image).all():
            print(f"soak: frame {i} has non-finite pixels", file=sys.stderr)
            return 1
        if i == warm - 1 or (warm == 0 and i == 0):
            rss_start = rss_bytes()
        if i >= warm:
            device_ms.append(f.stats["total_ms"])
            wall_ms.append(wall)
            rss.append(rss_bytes())
    rss_end, rss_max = rss[-1], max(rss)
    dec = max(1, len(device_ms) // 10)
    first, last = float(np.median(device_ms[:dec])), float(np.median(device_ms[-dec:]))
    wfirst, wlast = float(np.median(wall_ms[:dec])), float(np.median(wall_ms[-dec:]))
    growth = (rss_max - rss_start) / rss_start
    drift = (last - first) / first if first > 0 else 0.0
    res = {
        "command": " ".join([os.path.basename(sys.argv[0])] + (argv if argv is not None else sys.argv[1:])),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "device": r.device.caps.name, "host": platform.node(), "technique": a.technique, "scene": a.scene,
        "frames": a.frames, "warmup": warm, "size": list(a.size), "cube_res": a.cube_res,
        "rss_start_mib": rss_start / 2**20, "rss_end_mib": rss_end / 2**20, "rss_max_mib": rss_max / 2**20,
        "rss_growth": growth,
        "device_ms_median_first10": first, "device_ms_median_last10": last, "device_ms_drift": drift,
        "device_ms_median": float(np.median(device_ms)), "device_ms_p95": float(np.percentile(device_ms, 95)),
        "wall_ms_median_first10": wfirst, "wall_ms_median_last10": wlast,
        "points_last": f.stats.get("points", 0),
        "limits": {"max_rss_growth": a.max_rss_growth, "max_drift": a.max_drift},
    }
    ok_rss = growth <= a.max_rss_growth
    ok_drift = drift <= a.max_drift
    res["pass"] = bool(ok_rss and ok_drift)
    rows = [
        ("RSS start / end / max (MiB)", f"{res['rss_start_mib']:.1f} / {res['rss_end_mib']:.1f} / {res['rss_max_mib']:.1f}"),
        ("RSS max growth after warm-up", f"{100 * growth:+.2f} %  (limit {100 * a.max_rss_growth:.0f} %)"
                                         f"  {'ok' if ok_rss else 'FAIL'}"),
        ("device ms, median first 10 %", f"{first:.2f}"),
        ("device ms, median last 10 %", f"{last:.2f}"),
        ("drift", f"{100 * drift:+.2f} %  (limit {100 * a.max_drift:.0f} %)  {'ok' if ok_drift else 'FAIL'}"),
        ("device ms median / p95", f"{res['device_ms_median']:.2f} / {res['device_ms_p95']:.2f}"),
        ("wall ms, median first / last 10 %", f"{wfirst:.2f} / {wlast:.2f}"),
    ]
    print(f"soak: {a.technique}, {a.frames} frames of {a.scene} at {a.size[0]}x{a.size[1]}, cube res {a.cube_res}, "
          f"on {res['device']} ({res['date']})")
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k:<{width}}  {v}")
    path = a.json or os.path.join("out", f"soak_{a.technique}.json")
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "w") as fh:
        json.dump(res, fh, indent=2)
    print(f"  wrote {path}")
    return 0 if res["pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
