"""`epr bench peer`: epr against the OpenGL peer (bench/peers/opengl.py) in one run.

The peer renders the same scene's cube maps the way a user would without epr: OpenGL 4.5 core
through moderngl on a headless EGL context, six passes per cube map with object frustum culling
and back-face culling (see bench/peers/README.md). One process, one run: epr's MVR, VIR and EPR,
each at the fixed cube-map resolution `--res` and with the table's adaptive setting (max
`--max-cube-res`), and the peer at the same fixed resolution and at the resolutions epr's adaptive
MVR picked that frame; interleaved frame by frame (order rotated), warm-up excluded, medians.

Verified before timing: epr's techniques as every bench does (epr_bench.common.verify), and the peer's
cube maps against epr's MVR at `--res` on the first frame, texel by texel: at least PEER_AGREE_MIN of
the texels either covers must be covered by both with distances within PEER_DIST_TOL (relative).
A failed comparison raises VerificationError and nothing is timed.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
from pathlib import Path

import numpy as np

from epr.cubemap import decode
from epr.device import default_device
from epr.errors import EprError, InputError

from epr_bench import common as bc

PEER_AGREE_MIN = 0.99    # fraction of texels covered by either that agree
PEER_DIST_TOL = 1e-3     # relative distance tolerance of "agree"
PEER_FILE = Path("bench") / "peers" / "opengl.py"


class PeerUnavailableError(EprError):
    """The OpenGL peer cannot run here: no bench/peers/opengl.py, moderngl or EGL driver."""


def load_peer_module():
    """bench/peers/opengl.py of the source tree (the peer is deliberately not part of epr)."""
    cands = [Path(os.environ["EPR_PEER_FILE"])] if os.environ.get("EPR_PEER_FILE") else []
    cands += [Path(__file__).resolve().parents[2] / PEER_FILE, Path.cwd() / PEER_FILE]
    for p in cands:
        if p.is_file():
            spec = importlib.util.spec_from_file_location("epr_peer_opengl", p)
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            return mod
    raise PeerUnavailableError(f"the OpenGL peer {PEER_FILE} is not found (looked in "
                               f"{', '.join(str(c) for c in cands)}; set EPR_PEER_FILE)")


def open_peer(scene, n_cubes, max_res, backend="egl", ctx=None):
    mod = load_peer_module()
    try:
        ctx = ctx or mod.create_context(backend)
    except mod.PeerUnavailable as e:
        raise PeerUnavailableError(f"OpenGL peer unavailable: {e}") from None
    models = scene.model_matrices(0)
    meshes = []
    for o, m in zip(scene.objects, models):
        f = o.mesh.faces
        if np.linalg.det(m[:3, :3]) < 0:  # a mirroring scale: keep the winding counter-clockwise
            f = f[:, ::-1]
        meshes.append({"vertices": o.mesh.vertices, "normals": o.mesh.normals, "faces": f,
                       "albedo": o.color, "radius": o.mesh.bounding_radius})
    return mod.GLCubePeer(meshes, n_cubes=n_cubes, max_res=max_res, ctx=ctx)


def peer_frame(peer, scene, frame, res_list):
    """Render one frame's cube maps with the peer; res_list: per reflector (0 = none)."""
    models = scene.model_matrices(frame)
    cubes = [(models[i, :3, 3], i, int(r)) for i, r in zip(scene.reflectors, res_list)]
    lt = scene.light
    return peer.render(models, cubes, lt.position, lt.color, lt.ambient)


def compare_peer(peer, epr_cubes, tol=PEER_DIST_TOL) -> dict:
    """Texel-by-texel: the peer's cube maps against epr's (decoded) cube maps of the same frame."""
    either = both = agree = only_peer = only_epr = 0
    col_both = col_1lsb = 0
    col_max = 0
    dmax = 0.0
    for k, cube in enumerate(epr_cubes):
        if cube.size == 0:
            continue
        de, ce = decode(cube)
        dp, cp = peer.read(k)
        if dp.shape != de.shape:
            raise bc.VerificationError(f"cube map {k}: peer shape {dp.shape} vs epr {de.shape}")
        ve, vp = np.isfinite(de), np.isfinite(dp)
        m = ve & vp
        either += int((ve | vp).sum())
        both += int(m.sum())
        only_peer += int((vp & ~ve).sum())
        only_epr += int((ve & ~vp).sum())
        with np.errstate(invalid="ignore"):
            rel = np.where(m, np.abs(dp - de) / np.maximum(de, 1e-30), 0.0)
        agree += int((m & (rel <= tol)).sum())
        if m.any():
            dmax = max(dmax, float(np.median(rel[m])))
            cd = np.abs(cp[..., :3].astype(np.int16) - ce[..., :3].astype(np.int16)).max(axis=-1)[m]
            col_both += int(m.sum())
            col_1lsb += int((cd <= 1).sum())
            col_max = max(col_max, int(cd.max()))
    return {"either": either, "both": both, "only_peer": only_peer, "only_epr": only_epr, "differ": either - agree,
            "agree": agree / either if either else 1.0,
            "agree_where_both": agree / both if both else 1.0,
            "worst_cube_median_rel_diff": dmax, "color_within_1lsb": col_1lsb / col_both if col_both else 1.0,
            "color_max_diff": col_max, "tol": tol}


def parser():
    p = argparse.ArgumentParser(prog="epr bench peer", description=__doc__.split("\n")[0])
    bc.add_common(p, frames=4, warmup=1, size=0.1, res="512x288")
    p.add_argument("--reflectors", default="20", help="reflector counts, one row each (default 20)")
    p.add_argument("--res", type=int, default=256, help="fixed cube-map resolution (default 256)")
    p.add_argument("--max-cube-res", type=int, default=512, help="adaptive upper clamp (default 512, the table's)")
    p.add_argument("--backend", default="egl", help="moderngl standalone backend (default egl)")
    p.add_argument("--raytrace", action="store_true",
                   help="the CPU peer instead: Embree (embreex) ray-tracing the same pixels and casting whole cube "
                        "maps at --res, against epr's techniques (bench/epr_bench/raypeer.py)")
    p.add_argument("--view", default="table1", choices=("table1", "closeup"),
                   help="with --raytrace: Table 1's frames, or the close-up (orbit radius 1.2, height 1.9, "
                        "target (0, 1.9, -1); give --resolution 1024x576 for the issue's)")
    return p


UNITS = ("mvr@fixed", "vir@fixed", "epr@fixed", "eprw@fixed", "peer@fixed", "mvr@adaptive", "vir@adaptive",
         "epr@adaptive", "eprw@adaptive")
# the techniques timed against the peer; "eprw" is EPR drawing whole cube maps (read mask off),
# the peer's own job, beside EPR as it renders by default (only the texels the eye reads)
PEER_TECHS = (*bc.TECHS, "eprw")
LABELS = {"mvr": "MVR", "vir": "VIR", "epr": "EPR", "eprw": "EPR, whole maps (read mask off)"}


def run(argv) -> int:
    args = parser().parse_args(argv)
    if args.smoke:
        args.frames, args.warmup, args.size, args.resolution = 2, 0, 0.01, "64x36"
        args.res, args.max_cube_res = 32, 64
        if args.reflectors == "20":
            args.reflectors = "2"
    bc.check_counts(args)
    if args.res < 1 or args.max_cube_res < 1:
        raise InputError("--res", f"cube-map resolutions must be >= 1, got {args.res}, {args.max_cube_res}")
    res = bc.resolution(args.resolution)
    rows_r = bc.int_list(args.reflectors, "--reflectors")
    if args.raytrace:
        return run_raytrace(args, res, rows_r)
    dev = default_device(args.device)
    env = bc.environment(dev)
    bc.stderr(f"peer: epr on {env['device']}")
    rows, csv_rows = [], []
    for n_refl in rows_r:
        row = measure_row(n_refl, args, res, dev, env)
        rows.append(row)
        csv_rows += row.pop("_csv")
    md = markdown(rows, args)
    doc = {"bench": "peer", "env": env, "args": vars(args), "rows": rows}
    paths = bc.write_outputs(args.out_dir, "peer", doc, csv_rows)
    print(md)
    bc.stderr(f"wrote {paths['json']} and {paths['csv']}")
    return 0


def measure_row(n_refl, args, res, dev, env) -> dict:
    sw = bc.Stopwatch()
    total = args.warmup + args.frames
    scene = bc.breakfast(n_refl, args.size, res, frames=max(total, 2))
    adaptive = {**bc.paper_knobs(), "max_cube_res": args.max_cube_res}
    fixed = {"adaptive": False, "cube_res": args.res}
    rs = {}
    for t in bc.TECHS:
        rs[f"{t}@fixed"] = bc.renderer(scene, t, dev, res, **fixed)
        rs[f"{t}@adaptive"] = bc.renderer(scene, t, dev, res, **adaptive)
    rs["eprw@fixed"] = bc.renderer(scene, "epr", dev, res, read_mask=False, **fixed)
    rs["eprw@adaptive"] = bc.renderer(scene, "epr", dev, res, read_mask=False, **adaptive)
    # two peers on one GL context (own atlases, so each frame's fixed and adaptive cube maps
    # both stay readable for the comparison)
    peer = open_peer(scene, len(scene.reflectors), args.res, args.backend)
    peer_a = open_peer(scene, len(scene.reflectors), args.max_cube_res, ctx=peer.ctx)
    env["gl"] = peer.info
    bc.stderr(f"peer: OpenGL {peer.info['renderer']} ({peer.info['version']})")
    ver = {}
    frames = bc.frame_indices(scene.animation.frames, args.warmup, args.frames)
    # the peer against epr's MVR on the first frame at the fixed resolution: refuse to time if wrong
    f0 = rs["mvr@fixed"].render(frames[0], read_cubemaps=True)
    peer_frame(peer, scene, frames[0], f0.stats["cube_res"])
    c = compare_peer(peer, f0.cubemaps)
    ver["peer"] = c
    bc.stderr(f"verify peer: {100 * c['agree']:.3f}% of {c['either']} texels agree within {c['tol']:g} relative ({c['differ']} differ) "
              f"(where both cover: {100 * c['agree_where_both']:.3f}%; only peer {c['only_peer']}, only epr "
              f"{c['only_epr']}); color within 1/255: {100 * c['color_within_1lsb']:.2f}% at {args.res}^2")
    if not args.no_verify:
        if c["agree"] < PEER_AGREE_MIN:
            raise bc.VerificationError(
                f"the OpenGL peer's cube maps disagree with epr's MVR on frame {frames[0]} at {args.res}^2: "
                f"{100 * c['agree']:.2f}% of texels agree within {PEER_DIST_TOL:g} (need >= "
                f"{100 * PEER_AGREE_MIN:.0f}%); refusing to time it (--no-verify skips this check)")
        ver.update(bc.verify(scene, dev, res, knobs=adaptive, log=bc.stderr))
    per = {u: [] for u in (*UNITS, "peer@adaptive")}
    csv_rows = []
    for i, fi in enumerate(frames):
        order = UNITS[i % len(UNITS):] + UNITS[:i % len(UNITS)]
        got, peer_got, cmp = {}, {}, {}
        for u in order:
            if u == "peer@fixed":
                peer_got[u] = peer_frame(peer, scene, fi, [args.res] * len(scene.reflectors))
                continue
            got[u] = rs[u].render(fi, read_cubemaps=u.startswith("mvr"))
            if u == "mvr@adaptive":  # the peer with the resolutions epr's adaptive MVR picked this frame
                peer_got["peer@adaptive"] = peer_frame(peer_a, scene, fi, got[u].stats["cube_res"])
        if i < args.warmup:
            continue
        cmp["peer@fixed"] = compare_peer(peer, got["mvr@fixed"].cubemaps)
        cmp["peer@adaptive"] = compare_peer(peer_a, got["mvr@adaptive"].cubemaps)
        for u, f in got.items():
            s = f.stats
            rec = {"frame": fi, "total_ms": s["total_ms"], "cubemap_ms": s["cubemap_ms"], "wall_ms": s["wall_ms"],
                   "points": s.get("points", 0), "cube_maps": sum(1 for r in s["cube_res"] if r),
                   "max_cube_res": max(s["cube_res"] or [0])}
            per[u].append(rec)
        for u, p in peer_got.items():
            rec = {"frame": fi, "gl_ms": float(sum(p["gl_ms"])), "wall_ms": float(sum(p["wall_ms"])),
                   "gl_ms_per_cube": bc.median([x for x in p["gl_ms"] if x > 0]),
                   "wall_ms_per_cube": bc.median([x for x in p["wall_ms"] if x > 0]),
                   "cube_maps": sum(1 for x in p["wall_ms"] if x > 0), "draws": p["draws"],
                   "culled_draws": p["culled_draws"], "triangles_submitted": p["triangles_submitted"]}
            cm = cmp.get(u)
            if cm:
                rec.update({"agree": cm["agree"], "agree_where_both": cm["agree_where_both"],
                            "only_peer": cm["only_peer"], "only_epr": cm["only_epr"]})
            per[u].append(rec)
    row = {"reflectors": n_refl, "triangles": rs["mvr@fixed"].geometry.n_triangles, "res": args.res,
           "max_cube_res": args.max_cube_res, "gl": peer.info, "verification": ver, "frames": per}
    med = {}
    for u, recs in per.items():
        med[u] = {k: bc.median([r.get(k) for r in recs]) for k in recs[0] if k != "frame"} if recs else {}
        if u.startswith("peer") and recs and any("agree" in r for r in recs):
            med[u]["agree_min"] = min(r["agree"] for r in recs if "agree" in r)
    row["median"] = med
    for mode in ("fixed", "adaptive"):
        pm = med[f"peer@{mode}"]
        for t in PEER_TECHS:
            m = med[f"{t}@{mode}"]
            row[f"{t}_{mode}_x_peer_gl"] = pm["gl_ms"] / m["cubemap_ms"] if m["cubemap_ms"] else float("nan")
            row[f"{t}_{mode}_x_peer_wall"] = pm["wall_ms"] / m["wall_ms"] if m["wall_ms"] else float("nan")
    row["seconds"] = sw.s()
    for u, recs in per.items():
        for r in recs:
            csv_rows.append({"reflectors": n_refl, "unit": u, **{k: v for k, v in r.items()}})
    row["_csv"] = csv_rows
    bc.stderr(f"peer: {n_refl} reflectors, {row['triangles']} triangles: peer {med['peer@fixed']['gl_ms']:.1f} ms "
              f"(GL) / {med['peer@fixed']['wall_ms']:.1f} ms (wall) at {args.res}^2; EPR cube maps "
              f"{med['epr@fixed']['cubemap_ms']:.1f} ms fixed, {med['epr@adaptive']['cubemap_ms']:.1f} ms adaptive "
              f"({row['seconds']:.0f} s)")
    peer_a.release(context=False)
    peer.release()
    return row


def markdown(rows, args) -> str:
    out = []
    for row in rows:
        med = row["median"]
        out.append(f"OpenGL peer vs epr ({row['reflectors']} reflectors, {row['triangles']:,} triangles, breakfast "
                   f"room size {args.size}, eye {args.resolution}; medians of {args.frames} frames after "
                   f"{args.warmup} warm-up, interleaved; epr ms = OpenCL profiling events, peer ms = GL timer "
                   f"queries; wall = host clock incl. submission and glFinish; GL_RENDERER "
                   f"{row['gl']['renderer']}, {row['gl']['version']})\n")
        header = ["technique", "cube maps", "frame ms", "cube-map ms", "wall ms", "peer GL ms / this cube-map ms",
                  "peer wall / this wall"]
        md_rows = []
        for mode, label in (("fixed", f"fixed {row['res']}²"), ("adaptive", f"adaptive ≤{row['max_cube_res']}²")):
            pm = med[f"peer@{mode}"]
            for t in PEER_TECHS:
                m = med[f"{t}@{mode}"]
                md_rows.append([LABELS[t], f"{label}, {m['cube_maps']:.0f}", f"{m['total_ms']:.1f}",
                                f"{m['cubemap_ms']:.1f}", f"{m['wall_ms']:.1f}",
                                f"{row[f'{t}_{mode}_x_peer_gl']:.2f}×", f"{row[f'{t}_{mode}_x_peer_wall']:.2f}×"])
            md_rows.append(["OpenGL peer", f"{label}, {pm['cube_maps']:.0f}", "—", f"{pm['gl_ms']:.1f}",
                            f"{pm['wall_ms']:.1f}", "1.00×", "1.00×"])
        out.append(bc.markdown_table(header, md_rows))
        pf = med["peer@fixed"]
        v = row["verification"]["peer"]
        out.append(f"\nPeer per cube map at {row['res']}²: {pf['gl_ms_per_cube']:.1f} ms GL / "
                   f"{pf['wall_ms_per_cube']:.1f} ms wall; {pf['draws']:.0f} draws, {pf['culled_draws']:.0f} culled "
                   f"by bounding sphere, {pf['triangles_submitted']:,.0f} triangles submitted per frame.")
        out.append(f"Peer vs epr MVR (texel by texel, distance within {v['tol']:g} relative): first frame "
                   f"{100 * v['agree']:.3f}% of {v['either']:,} texels, worst timed frame fixed "
                   f"{100 * med['peer@fixed'].get('agree_min', float('nan')):.3f}%, adaptive "
                   f"{100 * med['peer@adaptive'].get('agree_min', float('nan')):.3f}%; colors within 1/255 "
                   f"{100 * v['color_within_1lsb']:.2f}%.")
        out.append(f"EPR vs the OpenGL peer (target ≥ 5×): {row['epr_fixed_x_peer_gl']:.2f}× at fixed {row['res']}², "
                   f"{row['epr_adaptive_x_peer_gl']:.2f}× adaptive (cube-map device ms); wall "
                   f"{row['epr_fixed_x_peer_wall']:.2f}× / {row['epr_adaptive_x_peer_wall']:.2f}×. Drawing whole cube "
                   f"maps, the peer's job (read mask off): {row['eprw_fixed_x_peer_gl']:.2f}× / "
                   f"{row['eprw_adaptive_x_peer_gl']:.2f}×.\n")
    return "\n".join(out)


# ---- the CPU peer: Embree ray tracing (--raytrace) ----

RT_UNITS = ("mvr", "vir", "epr", "eprw", "embree_rt", "embree_cubes")
RT_LABELS = {"mvr": "MVR (adaptive)", "vir": "VIR (adaptive)", "epr": "EPR (adaptive, read mask)",
             "eprw": "EPR whole cube maps (fixed res, read mask off)", "embree_rt": "Embree ray-traced image",
             "embree_cubes": "Embree whole cube maps (fixed res)"}
RT_AGREE_MIN = 0.99  # fraction of pixels where the peer's image is within 1/255 of epr.raytrace's


def run_raytrace(args, res, rows_r) -> int:
    try:
        import embreex  # noqa: F401  (the optional extra)
    except ImportError:
        bc.stderr("peer --raytrace: skipped: Intel Embree's Python binding 'embreex' is not installed "
                  "(pip install embreex, or the 'test' extra)")
        return 0
    dev = default_device(args.device)
    env = bc.environment(dev)
    bc.stderr(f"peer --raytrace: epr on {env['device']}, Embree on the host CPU")
    rows, csv_rows = [], []
    for n_refl in rows_r:
        row = measure_raytrace_row(n_refl, args, res, dev)
        rows.append(row)
        csv_rows += row.pop("_csv")
    md = raytrace_markdown(rows, args, res)
    doc = {"bench": "peer_raytrace", "env": env, "args": vars(args), "rows": rows}
    paths = bc.write_outputs(args.out_dir, "peer_raytrace", doc, csv_rows)
    print(md)
    bc.stderr(f"wrote {paths['json']} and {paths['csv']}")
    return 0


def measure_raytrace_row(n_refl, args, res, dev) -> dict:
    import time

    from epr import raytrace as rt
    from epr.inputs import animation_input

    from epr_bench.raypeer import EmbreeTracer
    from epr_bench.table import CLOSEUP_CAMERA, scene_of

    sw = bc.Stopwatch()
    total = args.warmup + args.frames
    scene = scene_of(n_refl, args.size, res, max(total, 2), CLOSEUP_CAMERA if args.view == "closeup" else {})
    adaptive = {**bc.paper_knobs(), "max_cube_res": args.max_cube_res}
    rs = {t: bc.renderer(scene, t, dev, res, **adaptive) for t in bc.TECHS}
    rs["eprw"] = bc.renderer(scene, "epr", dev, res, adaptive=False, cube_res=args.res, read_mask=False)
    t0 = time.perf_counter()
    tracer = EmbreeTracer(scene, res)
    build_ms = (time.perf_counter() - t0) * 1e3
    frames = bc.frame_indices(scene.animation.frames, args.warmup, args.frames)
    # the peer's image against epr.raytrace's (everything rebuilt, relative to the eye) on the first frame
    inp = animation_input(scene, frames[0])
    ref, _ = rt.trace_image(scene, inp.poses.matrices, {}, inp.camera.eye, inp.camera.basis(), scene.camera.fov, res)
    img, _ = tracer.frame(frames[0])
    agree = float(np.mean(np.abs(img - ref).max(axis=2) <= 1.0 / 255.0))
    # and its cube map of the first reflector against epr.raytrace.ideal_cubemap's (distances)
    check_res = min(args.res, 64)
    k0 = int(tracer.refl_ids[0])
    models = np.asarray(inp.poses.matrices, np.float64)
    words = rt.ideal_cubemap(rt.WorldGeometry(scene, models, {}, np.zeros(3)), models[k0, :3, 3], k0, check_res).ravel()
    ref_hit = words != np.uint64(0xFFFFFFFFFFFFFFFF)
    ref_d = np.full(words.shape, np.inf)
    ref_d[ref_hit] = (words[ref_hit] >> np.uint64(32)).astype(np.uint32).view(np.float32)
    got_d = tracer.cube_maps(frames[0], [check_res] + [0] * (len(tracer.refl_ids) - 1))[0][0][0].ravel()
    both = np.isfinite(got_d) & ref_hit
    cube_agree = float(np.mean(np.where(both, np.abs(got_d - ref_d) <= PEER_DIST_TOL * ref_d, np.isfinite(got_d) == ref_hit)))
    ver = {"embree_rt_agree_1lsb": agree, "embree_cube_agree": cube_agree}
    bc.stderr(f"verify Embree peer: {100 * agree:.3f}% of pixels within 1/255 of epr.raytrace's image; cube map "
              f"{100 * cube_agree:.3f}% of texels as epr.raytrace.ideal_cubemap's at {check_res}^2")
    if not args.no_verify:
        if cube_agree < RT_AGREE_MIN:
            raise bc.VerificationError(f"the Embree peer's cube map differs from epr.raytrace's ideal one: "
                                       f"{100 * cube_agree:.2f}% of texels agree (need >= {100 * RT_AGREE_MIN:.0f}%)")
        if agree < RT_AGREE_MIN:
            raise bc.VerificationError(f"the Embree peer's image differs from epr.raytrace's on frame {frames[0]}: "
                                       f"{100 * agree:.2f}% of pixels within 1/255 (need >= {100 * RT_AGREE_MIN:.0f}%)")
        ver.update(bc.verify(scene, dev, res, knobs=adaptive, log=bc.stderr))
    per = {u: [] for u in RT_UNITS}
    for i, fi in enumerate(frames):
        order = RT_UNITS[i % len(RT_UNITS):] + RT_UNITS[:i % len(RT_UNITS)]
        got = {}
        for u in order:
            t0 = time.perf_counter()
            if u == "embree_rt":
                _, rays = tracer.frame(fi)
                got[u] = {"wall_ms": (time.perf_counter() - t0) * 1e3, "rays": rays}
            elif u == "embree_cubes":
                _, rays = tracer.cube_maps(fi, [args.res] * len(scene.reflectors))
                got[u] = {"wall_ms": (time.perf_counter() - t0) * 1e3, "rays": rays}
            else:  # as a user renders: no cube maps read back (EPR whole maps: drawn whole all the same)
                f = rs[u].render(fi, read_cubemaps=False, whole_cubemaps=u == "eprw")
                got[u] = {k: f.stats[k] for k in ("wall_ms", "total_ms", "cubemap_ms")}
                got[u]["cube_maps"] = sum(1 for r in f.stats["cube_res"] if r)
        if i < args.warmup:
            continue
        for u, rec in got.items():
            per[u].append({"frame": fi, **rec})
    med = {u: {k: bc.median([r[k] for r in recs]) for k in recs[0] if k != "frame"} for u, recs in per.items()}
    row = {"reflectors": n_refl, "triangles": rs["mvr"].geometry.n_triangles, "view": args.view,
           "resolution": f"{res[0]}x{res[1]}", "res": args.res, "static_build_ms": build_ms, "verification": ver,
           "median": med, "frames": per}
    # per frame ratios, then their median (same frame, same moment of the run)
    by_frame = {u: {r["frame"]: r for r in recs} for u, recs in per.items()}
    ratio = lambda a, ka, b, kb: bc.median([by_frame[a][f][ka] / by_frame[b][f][kb] for f in by_frame[b]])  # noqa: E731
    row["embree_rt_x_epr_wall"] = ratio("embree_rt", "wall_ms", "epr", "wall_ms")
    row["embree_cubes_x_eprw_wall"] = ratio("embree_cubes", "wall_ms", "eprw", "wall_ms")
    row["embree_cubes_x_eprw_cubemap"] = ratio("embree_cubes", "wall_ms", "eprw", "cubemap_ms")
    row["epr_wall_x_device"] = ratio("epr", "wall_ms", "epr", "total_ms")
    row["epr_x_mvr"] = ratio("mvr", "total_ms", "epr", "total_ms")
    row["epr_x_vir"] = ratio("vir", "total_ms", "epr", "total_ms")
    row["seconds"] = sw.s()
    row["_csv"] = [{"reflectors": n_refl, "unit": u, **r} for u, recs in per.items() for r in recs]
    bc.stderr(f"peer --raytrace: {n_refl} reflectors: Embree image {med['embree_rt']['wall_ms']:.0f} ms, EPR "
              f"{med['epr']['wall_ms']:.0f} ms wall; Embree cube maps {med['embree_cubes']['wall_ms']:.0f} ms, EPR "
              f"whole maps {med['eprw']['wall_ms']:.0f} ms wall ({row['seconds']:.0f} s)")
    return row


def raytrace_markdown(rows, args, res) -> str:
    out = []
    for row in rows:
        med = row["median"]
        out.append(f"Embree (CPU) vs epr ({row['reflectors']} reflectors, {row['triangles']:,} triangles, breakfast room "
                   f"size {args.size}, view {row['view']}, eye {row['resolution']}, epr adaptive ≤{args.max_cube_res}², "
                   f"whole maps and Embree's at {row['res']}²; medians of {args.frames} frames after {args.warmup} "
                   f"warm-up, interleaved; epr device ms from profiling events, wall ms of render(); Embree's BVHs "
                   f"(the static scene, one per reflector as a hand-made instance) built once in "
                   f"{row['static_build_ms']:.0f} ms)\n")
        header = ["what", "cube maps", "device ms", "cube-map ms", "wall ms", "rays"]
        md_rows = []
        for u in RT_UNITS:
            m = med[u]
            md_rows.append([RT_LABELS[u], f"{m['cube_maps']:.0f}" if "cube_maps" in m else "—",
                            f"{m['total_ms']:.1f}" if "total_ms" in m else "—",
                            f"{m['cubemap_ms']:.1f}" if "cubemap_ms" in m else "—", f"{m['wall_ms']:.1f}",
                            f"{m['rays']:,.0f}" if "rays" in m else "—"])
        out.append(bc.markdown_table(header, md_rows))
        out.append(f"\nEmbree's ray-traced frame / EPR's frame (wall, target ≥ 2): {row['embree_rt_x_epr_wall']:.2f}×. "
                   f"Embree's whole cube maps / EPR's whole maps (target ≥ 5): {row['embree_cubes_x_eprw_wall']:.2f}× "
                   f"wall, {row['embree_cubes_x_eprw_cubemap']:.2f}× against EPR's cube-map device ms. EPR wall/device "
                   f"{row['epr_wall_x_device']:.2f}; EPR {row['epr_x_mvr']:.2f}× MVR, {row['epr_x_vir']:.2f}× VIR "
                   f"(device). Peer image vs epr.raytrace: {100 * row['verification']['embree_rt_agree_1lsb']:.3f}% of "
                   f"pixels within 1/255.\n")
    return "\n".join(out)
