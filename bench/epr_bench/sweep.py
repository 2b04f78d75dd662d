"""What the sweeps share (`epr bench tradeoff`, its Dask tasks, `epr bench scaling`): renderers
interleaved frame by frame, the trade-off's configurations and their measurement, Pareto fronts.

All configurations of one scene are rendered interleaved frame by frame (order rotated per frame,
so drift hits all alike); medians; warm-up excluded. A trade-off row's "× vs MVR" is MVR's time at
the same cube-map setting over the row's, same run and device.
"""

from __future__ import annotations

import os
import socket

import numpy as np

from epr_bench import common as bc

COLORS = {"mvr": "tab:blue", "vir": "tab:orange", "epr": "tab:green"}  # the plots' technique colors


def interleaved(renderers: dict, frames: list[int], warmup: int, on_frame=None) -> dict:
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
    """The cube-map setting (and mirror lookup) a row is compared with MVR at: 'fixed 512, density 2'
    -> 'fixed 512'; 'adaptive max 512, lookup distance:16' -> itself (MVR with the same lookup)."""
    parts = label.split(", ")
    return ", ".join([parts[0], *(p for p in parts[1:] if p.startswith("lookup "))])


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
    return f"{socket.gethostname()}:{os.getpid()}"


def reference_images(scene, dev, res, frames, ref_res) -> dict:
    """The reference's final frames (MVR, fixed ref_res^2 cube maps), by frame index."""
    ref_r = bc.renderer(scene, "mvr", dev, res, adaptive=False, cube_res=ref_res)
    return {fi: ref_r.render(fi, read_cubemaps=False).image for fi in frames}


EXACT_ERRORS = ("flip_exact_mirror", "mae_exact_mirror", "flip_exact", "mae_exact")


def exact_references(scene, dev, res, frames) -> dict:
    """The exact one-bounce frames (`raytrace`, Embree) by frame index, each (image, mirror mask):
    the mirror mask is the eye pass's mirror pixels (the same for every technique)."""
    exact = bc.renderer(scene, "raytrace", dev, res)
    eye = bc.renderer(scene, "mvr", dev, res)
    out = {}
    for fi in frames:
        eye.render(fi, read_cubemaps=False)
        out[fi] = (exact.render(fi).image, eye.eye.read_lookups() != 0xFFFFFFFF)
    return out


def exact_errors(exact, image) -> dict:
    """FLIP (the map's mean) and MAE (linear RGB) of `image` against exact = (image, mirror mask),
    over the mirror pixels and over the image."""
    import flip_evaluator
    ref, mirror = exact
    fmap, _, _ = flip_evaluator.evaluate(bc.to_srgb(ref), bc.to_srgb(image), "LDR", applyMagma=False)
    err = np.abs(np.asarray(image, np.float64) - ref).mean(axis=2)
    some = bool(mirror.any())
    return {"flip_exact_mirror": float(fmap[mirror].mean()) if some else 0.0,
            "mae_exact_mirror": float(err[mirror].mean()) if some else 0.0,
            "flip_exact": float(fmap.mean()), "mae_exact": float(err.mean())}


def measure_tradeoff(scene, dev, res, configs: dict, frames, warmup, refs: dict, exact: dict | None = None) -> list[dict]:
    """Render `configs` interleaved frame by frame on `dev`; one row per configuration with its
    median device time, its speed-up over MVR at the same cube-map setting (same run, same device)
    and its error against `refs` (the reference frames, rendered on the same device), and with
    `exact` (exact_references) its errors against the exact frames (EXACT_ERRORS)."""
    rs = {k: bc.renderer(scene, k[0], dev, res, **kn) for k, kn in configs.items()}

    def quality(k, fi, f):
        ref = refs[fi]
        q = {"flip": bc.flip_mean(ref, f.image), "psnr": bc.psnr(ref, f.image), "ssim": bc.ssim(ref, f.image)}
        if exact is not None:
            q.update(exact_errors(exact[fi], f.image))
        return q
    per = interleaved(rs, frames, warmup, quality)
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
                     **({k: float(np.mean([r[k] for r in recs])) for k in EXACT_ERRORS} if exact is not None else {}),
                     "worker": who, "device": dev.caps.name})
    mvr = {r["setting"]: r["total_ms"] for r in rows if r["technique"] == "mvr"}
    for r in rows:
        base = mvr.get(base_setting(r["setting"]))
        r["x_mvr"] = base / r["total_ms"] if base is not None and r["total_ms"] > 0 else float("nan")
    return rows
