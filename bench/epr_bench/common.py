"""What every `epr bench` shares: options, scenes, interleaved timing, verification, metrics, output.

How we measure (DESIGN.md): techniques side by side in one run on one device, interleaved frame
by frame so machine drift hits all alike; warm-up frames excluded; medians; device time from the
OpenCL profiling events the renderer already sums into its stats (`total_ms`). Every bench checks
its techniques against the reference on its first frame and refuses to time a wrong result.
"""

from __future__ import annotations

import csv
import datetime
import importlib.util
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

from epr.cli import parse_size
from epr.tuning import DIRECT_SMALL
from epr.cubemap import decode
from epr.errors import EprError, InputError
from epr.raytrace import WorldGeometry, ideal_cubemap
from epr.renderer import Renderer
from epr.scene import load_scene

TECHS = ("mvr", "vir", "epr")
# EPR's points path, as GPUs run it: on CPUs the count writes every pair it can itself, so the benches
# read the points' own knobs, emit and splat with these
POINTS_PATH = {"direct_centers": DIRECT_SMALL}

# Verification thresholds (first frame, fixed cube-map resolution, point techniques vs MVR):
AGREE_MIN = 0.99        # fraction of texels both cover whose distances agree within DIST_TOL
                        # (with MVR's at the texel or a face neighbour: see cube_compare)
HOLES_MAX = 0.001       # fraction of MVR-covered texels the technique leaves empty
DIST_TOL = 0.05         # relative distance tolerance of "agree" (and of "farther" holes in the table)
VERIFY_RES = 64         # fixed cube-map resolution of the verification frame
# MVR vs Embree's ray per texel center: the fraction of the texels either covers whose distances
# agree within DIST_TOL (the rasterizer's coverage rule samples texel centers too: only float
# rounding at silhouettes may differ)
REFERENCE_AGREE_MIN = 0.99
REFERENCE_MAPS = 4  # each map is an Embree scene of its own (about 0.5 s apiece at Table 1's size)
EMPTY_WORD = np.uint64(0xFFFFFFFFFFFFFFFF)  # a texel nothing was drawn to (the packed word's clear value)


class VerificationError(EprError):
    """A technique's first frame disagrees with the reference: nothing is timed."""


# --------------------------------------------------------------------------------------------
# options
# --------------------------------------------------------------------------------------------

def int_list(text: str, what: str) -> list[int]:
    try:
        out = [int(x) for x in str(text).split(",") if x.strip()]
    except ValueError:
        raise InputError(what, f"expected comma-separated integers, got {text!r}") from None
    if not out or any(v < 0 for v in out):
        raise InputError(what, f"expected non-negative integers, got {text!r}")
    return out


def float_list(text: str, what: str, allow_zero: bool = False) -> list[float]:
    try:
        out = [float(x) for x in str(text).split(",") if x.strip()]
    except ValueError:
        raise InputError(what, f"expected comma-separated numbers, got {text!r}") from None
    if not out or any(not (v >= 0 if allow_zero else v > 0) or v == float("inf") for v in out):
        raise InputError(what, f"expected {'non-negative' if allow_zero else 'positive'} numbers, got {text!r}")
    return out


def resolution(text: str) -> tuple[int, int]:
    try:
        return parse_size(text)
    except InputError as e:
        raise InputError("--resolution", e.problem) from None


def add_common(p, frames: int, warmup: int, size: float, res: str):
    p.add_argument("--frames", type=int, default=frames, help=f"timed frames per configuration (default {frames})")
    p.add_argument("--warmup", type=int, default=warmup, help=f"untimed frames first (default {warmup})")
    p.add_argument("--size", type=float, default=size,
                   help=f"breakfast-room triangle-count knob, 1.0 = the paper's 1.5M (default {size})")
    p.add_argument("--resolution", default=res, help=f"eye image WxH (default {res})")
    p.add_argument("--out-dir", default=None,
                   help="where JSON/CSV/PNG go (default bench/out; with --smoke bench/out-smoke)")
    p.add_argument("--device", default=None, help="OpenCL device spec (default: PYOPENCL_CTX, else GPU, else PoCL)")
    p.add_argument("--smoke", action="store_true", help="tiny scene, two frames: seconds (CI)")
    p.add_argument("--no-verify", action="store_true", help="skip the first-frame check (not recommended)")


def default_out_dir(smoke: bool) -> str:
    """A smoke run never overwrites the recorded figures in bench/out."""
    return "bench/out-smoke" if smoke else "bench/out"


def check_counts(args):
    """Check the common arguments (and fill in --out-dir's default, which depends on --smoke)."""
    if args.out_dir is None:
        args.out_dir = default_out_dir(args.smoke)
    if args.frames < 1:
        raise InputError("--frames", f"must be >= 1, got {args.frames}")
    if args.warmup < 0:
        raise InputError("--warmup", f"must be >= 0, got {args.warmup}")
    if not 0 < args.size <= 4:
        raise InputError("--size", f"must be in (0, 4], got {args.size}")


# --------------------------------------------------------------------------------------------
# scene, renderers
# --------------------------------------------------------------------------------------------

def breakfast(reflectors: int, size: float, res, frames: int):
    # the shipped sequence: reflectors spin twice and the eye orbits twice over `frames`
    return load_scene("breakfast", generator={"reflectors": int(reflectors), "size": float(size), "seed": 1},
                      camera={"resolution": [int(res[0]), int(res[1])]}, animation={"frames": max(int(frames), 2)})


def renderer(scene, tech, device, res, **knobs):
    knobs.setdefault("cube_res", 256)
    return Renderer(scene, technique=tech, device=device, size=tuple(res), **knobs)


def paper_knobs():
    """The paper's setting: adaptive cube maps, at most 512 texels a side."""
    return {"adaptive": True, "max_cube_res": 512}


def frame_indices(n_frames_total: int, warmup: int, frames: int) -> list[int]:
    """Frame indices of the sequence: warm-up frames then timed ones, spread over the sequence."""
    total = warmup + frames
    return [int(round(i * (n_frames_total - 1) / max(total - 1, 1))) for i in range(total)] if total > 1 else [0]


# --------------------------------------------------------------------------------------------
# verification
# --------------------------------------------------------------------------------------------

def cube_compare(ref_cubes, cubes, tol=DIST_TOL) -> dict:
    with np.errstate(invalid="ignore"):  # inf - inf where both are empty: NaN compares False
        return _cube_compare(ref_cubes, cubes, tol)


def _cube_compare(ref_cubes, cubes, tol) -> dict:
    """Texel-by-texel comparison of two frames' cube maps (lists of (6,r,r) uint64, same layout)."""
    covered = holes = farther = both = agree = agree_strict = 0
    for a, b in zip(ref_cubes, cubes):
        if a.shape != b.shape:
            raise VerificationError(f"cube-map shapes differ: {a.shape} vs {b.shape}")
        if a.size == 0:
            continue
        da, _ = decode(a)
        db, _ = decode(b)
        ca, cb = np.isfinite(da), np.isfinite(db)
        covered += int(ca.sum())
        holes += int((ca & ~cb).sum())
        m = ca & cb
        both += int(m.sum())
        strict = np.abs(db - da) <= tol * np.maximum(da, 1e-30)
        agree_strict += int((strict & m).sum())
        # A point landing in a texel its triangle only partly covers wins there even where the
        # texel's center sees a surface behind (silhouettes grow by up to a texel): a distance
        # agrees when it matches MVR's at the texel or at one of its 8 neighbours on the face.
        ok = strict.copy()
        pad = np.pad(da, ((0, 0), (1, 1), (1, 1)), constant_values=np.inf)
        r = da.shape[-1]
        for dy in (0, 1, 2):
            for dx in (0, 1, 2):
                nb = pad[:, dy:dy + r, dx:dx + r]
                ok |= np.abs(db - nb) <= tol * np.maximum(nb, 1e-30)
        agree += int((ok & m).sum())
        farther += int((m & (db > da * (1 + tol)) & ~ok).sum())
    return {"covered": covered, "holes": holes, "farther": farther, "both": both,
            "agree": agree / both if both else 1.0, "agree_strict": agree_strict / both if both else 1.0,
            "hole_frac": holes / covered if covered else 0.0}


def reference_check(scene, frame: int, mvr_frame) -> dict:
    """MVR's cube maps of `frame` (`mvr_frame`, read back) against the project's reference, Intel Embree's exact ray per
    texel center (`epr.raytrace.ideal_cubemap`: host float64 geometry posed from the scene's model
    matrices, the GL cube-map table written out again; nothing of epr's kernels, transforms or
    cube-face code): every texel of the first REFERENCE_MAPS cube maps, each cast from its
    reflector's center."""
    if importlib.util.find_spec("embreex") is None:
        raise InputError("verification", "the first-frame check casts Embree's rays (the embreex package, in the "
                                         "bench extra: pip install -e '.[bench]'); install it or pass --no-verify")
    models = scene.model_matrices(frame)
    geo = WorldGeometry(scene, models, {}, (0.0, 0.0, 0.0))  # world coordinates; each cast is about its center
    either = agree = 0
    drawn = [k for k, cube in enumerate(mvr_frame.cubemaps) if cube.size]
    for k in drawn[:REFERENCE_MAPS]:
        cube = mvr_frame.cubemaps[k]
        obj = int(scene.reflectors[k])
        words = ideal_cubemap(geo, models[obj][:3, 3], obj, cube.shape[-1])
        want = np.where(words == EMPTY_WORD, np.inf,
                        (words >> np.uint64(32)).astype(np.uint32).view(np.float32).astype(np.float64))
        got, _ = decode(cube)
        hit_want, hit_got = np.isfinite(want), np.isfinite(got)
        either += int((hit_want | hit_got).sum())
        with np.errstate(invalid="ignore"):
            close = np.abs(got - want) <= DIST_TOL * want
        agree += int((hit_want & hit_got & close).sum())
    return {"maps": min(len(drawn), REFERENCE_MAPS), "texels": either, "agree": agree / either if either else 1.0,
            "res": VERIFY_RES}


def verify(scene, device, res, techs=TECHS, frame=0, knobs=None, against_reference=True, log=None) -> dict:
    """First-frame check at a fixed cube-map resolution; raises VerificationError when wrong."""
    knobs = dict(knobs or {})
    knobs.update(adaptive=False, cube_res=VERIFY_RES)
    out = {"res": VERIFY_RES, "frame": frame}
    ref_frame = renderer(scene, "mvr", device, res, **knobs).render(frame, read_cubemaps=True)
    if against_reference:
        rc = reference_check(scene, frame, ref_frame)
        out["mvr_reference"] = rc
        if log:
            log(f"verify mvr: distances agree with Embree's rays on {100 * rc['agree']:.2f}% of the {rc['texels']} "
                f"texels either covers in {rc['maps']} cube map(s) at {VERIFY_RES}^2")
        if rc["agree"] < REFERENCE_AGREE_MIN:
            raise VerificationError(f"MVR disagrees with Embree's ray casts on {100 * (1 - rc['agree']):.1f}% of "
                                    f"{rc['texels']} texels (allowed {100 * (1 - REFERENCE_AGREE_MIN):.0f}%): "
                                    f"refusing to time it (--no-verify skips this check)")
    for t in techs:
        if t == "mvr":
            continue
        kn = dict(knobs)
        f = renderer(scene, t, device, res, **kn).render(frame, read_cubemaps=True)
        c = cube_compare(ref_frame.cubemaps, f.cubemaps)
        out[t] = c
        if log:
            log(f"verify {t}: distance agreement {100 * c['agree']:.2f}% (same texel only: "
                f"{100 * c['agree_strict']:.2f}%), holes {100 * c['hole_frac']:.3f}% "
                f"of {c['covered']} texels at {VERIFY_RES}^2")
        if c["agree"] < AGREE_MIN or c["hole_frac"] > HOLES_MAX:
            raise VerificationError(
                f"{t.upper()} cube maps disagree with MVR on frame {frame} at {VERIFY_RES}^2: distance agreement "
                f"{100 * c['agree']:.2f}% (need >= {100 * AGREE_MIN:.0f}%), holes {100 * c['hole_frac']:.3f}% "
                f"(allowed <= {100 * HOLES_MAX:.1f}%); refusing to time a wrong result (--no-verify skips this check)")
    return out


# --------------------------------------------------------------------------------------------
# image metrics (frames are linear float; FLIP/PSNR/SSIM on the sRGB-encoded LDR image)
# --------------------------------------------------------------------------------------------

def to_srgb(img) -> np.ndarray:
    x = np.clip(np.asarray(img, np.float32), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055).astype(np.float32)


def flip_mean(ref, test) -> float:
    import flip_evaluator
    _, mean, _ = flip_evaluator.evaluate(to_srgb(ref), to_srgb(test), "LDR", applyMagma=False)
    return float(mean)


def psnr(ref, test) -> float:
    a, b = to_srgb(ref), to_srgb(test)
    mse = float(np.mean((a.astype(np.float64) - b) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(1.0 / mse)


def ssim(ref, test) -> float:
    from skimage.metrics import structural_similarity
    a, b = to_srgb(ref), to_srgb(test)
    win = min(7, min(a.shape[:2]) // 2 * 2 - 1)
    if win < 3:
        return 1.0 if np.array_equal(a, b) else 0.0
    return float(structural_similarity(a, b, channel_axis=2, data_range=1.0, win_size=win))


# --------------------------------------------------------------------------------------------
# output
# --------------------------------------------------------------------------------------------

def environment(device) -> dict:
    caps = device.caps
    return {"device": caps.describe(), "device_name": caps.name, "host": platform.node(),
            "cpu_count": os.cpu_count(), "python": sys.version.split()[0],
            "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            "command": _command_line()}


def _command_line() -> str:
    """How this bench was started, as a user would type it: `epr bench NAME ...`."""
    prog = os.path.basename(sys.argv[0])
    if prog == "epr":  # argv: epr bench NAME ...
        return " ".join(["epr", *sys.argv[1:]])
    if prog == "__main__.py":  # python -m epr_bench NAME ...
        return " ".join(["epr bench", *sys.argv[1:]])
    return " ".join([prog, *sys.argv[1:]])


def markdown_table(header: list[str], rows: list[list]) -> str:
    def cell(v):
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
        return str(v)
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def write_outputs(out_dir, name, doc: dict, csv_rows: list[dict]) -> dict:
    os.makedirs(out_dir, exist_ok=True)
    jpath = os.path.join(out_dir, f"{name}.json")
    cpath = os.path.join(out_dir, f"{name}.csv")
    with open(jpath, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1, default=_json_default)
    if csv_rows:
        keys = list(dict.fromkeys(k for r in csv_rows for k in r))
        with open(cpath, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            w.writerows(csv_rows)
    return {"json": jpath, "csv": cpath if csv_rows else None}


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def median(xs) -> float:
    xs = [x for x in xs if x is not None]
    return float(statistics.median(xs)) if xs else float("nan")


def stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class Stopwatch:
    def __init__(self):
        self.t0 = time.perf_counter()

    def s(self) -> float:
        return time.perf_counter() - self.t0
