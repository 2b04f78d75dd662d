"""Bit-identity across a change: save every case's image and cube-map bits, then compare.

    python bench/golden.py save  DIR    # on the old commit
    python bench/golden.py check DIR    # on the new one: exit 1 naming each case whose bits moved

Cases: Table 1's frames (breakfast, 20 reflectors, size 0.1, 512x288, adaptive <= 512), the same
frames at fixed 256^2 cube maps, all three techniques, and every tuning knob forced each way on a
smaller breakfast (5 reflectors, 256x144). Only the public API is used (`epr.Renderer` and its
keyword knobs), so the script runs unchanged on both sides of a refactor. Bits are compared as
SHA-256 of each array (image as float32 bits, every cube map's packed words, the eye buffer); the
images are kept too, so a mismatch can be looked at.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

import epr

TECHS = ("mvr", "vir", "epr")
TABLE_FRAMES = (2, 5)


def _sha(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:24]


def _scene(reflectors: int, size: float, res):
    return epr.load_scene("breakfast", generator={"reflectors": reflectors, "size": size, "seed": 1},
                          camera={"resolution": list(res)}, animation={"frames": 8})


def cases():
    """(name, scene key, technique, frames, knobs, read_cubemaps)."""
    out = []
    for t in TECHS:
        out.append((f"table1-{t}", "table", t, TABLE_FRAMES, {"adaptive": True, "max_cube_res": 512}, True))
        out.append((f"fixed256-{t}", "table", t, TABLE_FRAMES[:1], {"cube_res": 256}, True))
    # EPR as Table 1 times it: cube maps not read back (read mask on), the image only
    out.append(("table1-epr-masked", "table", "epr", TABLE_FRAMES, {"adaptive": True, "max_cube_res": 512}, False))
    small = {"adaptive": True, "max_cube_res": 256}
    variants = {
        "mvr": [{}, {"raster_lanes": 1}, {"raster_lanes": 8}, {"view_cull": False}, {"atomics": "fallback"},
                {"work_group": 0}, {"lookup": "distance"}],
        "vir": [{}, {"splat_lanes": 1}, {"splat_lanes": 8}, {"fused": True}, {"early_z": False},
                {"vir_edge_test": False}, {"lod": False}, {"atomics": "fallback"}, {"inline_math": False}],
        "epr": [{}, {"splat_lanes": 1}, {"splat_lanes": 8}, {"fused": True}, {"direct_centers": 0},
                {"direct_centers": 64}, {"direct_centers": 6 * 4096 * 4096}, {"reach_cull": False},
                {"early_z": False}, {"texel_clamp": False}, {"lod_per_map": False}, {"lod": False},
                {"atomics": "fallback"}, {"inline_math": False}, {"work_group": 0}, {"read_mask": False},
                {"lookup": "distance"}, {"direct_centers": 64, "splat_lanes": 1},
                {"direct_centers": 64, "fused": True}, {"direct_centers": 0, "reach_cull": False}],
    }
    for t, vs in variants.items():
        for v in vs:
            name = f"small-{t}-" + (",".join(f"{k}={v[k]}" for k in sorted(v)) or "default")
            out.append((name, "small", t, (1,), {**small, **v}, True))
    return out


def run(device_spec=None, only=None) -> dict:
    from epr.device import default_device  # not in epr.__all__ on the old side
    dev = default_device(device_spec)
    scenes = {"table": _scene(20, 0.1, (512, 288)), "small": _scene(5, 0.1, (256, 144))}
    sizes = {"table": (512, 288), "small": (256, 144)}
    got = {}
    for name, key, tech, frames, knobs, read in cases():
        if only and only not in name:
            continue
        r = epr.Renderer(scenes[key], technique=tech, device=dev, size=sizes[key], **knobs)
        for fi in frames:
            f = r.render(fi, read_cubemaps=read)
            rec = {"image": _sha(f.image.view(np.uint32))}
            if read:
                rec["cubemaps"] = [_sha(c) for c in f.cubemaps]
                rec["eye_words"] = _sha(f.eye_words)
            got[f"{name}@{fi}"] = (rec, f.image)
        print(f"{name}: {len(frames)} frame(s)", file=sys.stderr)
    return got


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("mode", choices=("save", "check"))
    p.add_argument("dir")
    p.add_argument("--device", default=None)
    p.add_argument("--only", default=None, help="cases whose name contains this")
    a = p.parse_args(argv)
    d = Path(a.dir)
    got = run(a.device, a.only)
    if a.mode == "save":
        d.mkdir(parents=True, exist_ok=True)
        (d / "golden.json").write_text(json.dumps({k: v[0] for k, v in got.items()}, indent=1))
        np.savez_compressed(d / "images.npz", **{k: v[1] for k, v in got.items()})
        print(f"saved {len(got)} case-frames to {d}")
        return 0
    want = json.loads((d / "golden.json").read_text())
    bad = 0
    for k, (rec, _) in got.items():
        if k not in want:
            print(f"NEW   {k} (not in {d})")
            continue
        w = want[k]
        diffs = [f for f in rec if rec[f] != w.get(f)]
        if diffs:
            bad += 1
            extra = ""
            if "cubemaps" in diffs:
                moved = sum(x != y for x, y in zip(rec["cubemaps"], w["cubemaps"]))
                extra = f" ({moved}/{len(w['cubemaps'])} cube maps moved)"
            print(f"DIFF  {k}: {', '.join(diffs)}{extra}")
        else:
            print(f"same  {k}")
    print(f"{len(got) - bad}/{len(got)} case-frames bit-identical to {d}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
