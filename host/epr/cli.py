"""The `epr` command line: render frames, list devices, run benchmarks.

    epr render [SCENE] [--technique mvr|vir|epr] [--frames N|A:B] [--out PATH] ...
    epr devices
    epr bench NAME [ARGS...]

Everything the user gives is validated before anything is rendered or written: the options,
the scene (and its meshes), the device, and every output location. Bad input prints one line,
`epr: error: <what>: <problem>`, and exits with status 2; a device failure (a kernel build
error, out of resources) exits with status 1. An unexpected exception keeps its traceback: it
is a bug to report.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import statistics
import sys

from .errors import DeviceError, EprError, InputError

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2

# API argument names in InputError.source -> the option a command-line user typed
_OPTION_OF = {"atomics": "--atomics", "size": "--size", "frame": "--frames", "technique": "--technique",
              "cube_res": "--cube-res", "density_scale": "--density-scale"}


class UsageError(Exception):
    """A command-line syntax error found by argparse (message already says which argument)."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors as one line (no usage dump) through UsageError."""

    def error(self, message):
        raise UsageError(message)


# --------------------------------------------------------------------------------------------
# Option parsing helpers (each raises InputError naming its option)
# --------------------------------------------------------------------------------------------

def parse_size(text: str) -> tuple[int, int]:
    """'WxH' -> (W, H), both positive."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text or "")
    if not m:
        raise InputError("--size", f"expected WIDTHxHEIGHT in pixels (e.g. 320x240), got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if w < 1 or h < 1 or w > 16384 or h > 16384:
        raise InputError("--size", f"width and height must be in [1, 16384], got {text!r}")
    return w, h


def parse_frames(text: str) -> range:
    """'N' -> frames 0..N-1; 'A:B' -> frames A..B-1 (half-open); never empty."""
    t = (text or "").strip()
    m = re.fullmatch(r"(\d+)", t)
    if m:
        n = int(m.group(1))
        if n < 1:
            raise InputError("--frames", f"must render at least one frame, got {text!r}")
        return range(0, n)
    m = re.fullmatch(r"(\d+)\s*:\s*(\d+)", t)
    if m:
        a, b = int(m.group(1)), int(m.group(2))
        if b <= a:
            raise InputError("--frames", f"the range A:B is half-open and needs A < B, got {text!r}")
        return range(a, b)
    raise InputError("--frames", f"expected a frame count N or a half-open range A:B "
                                 f"(non-negative integers), got {text!r}")


def _int_option(name):
    def conv(text):
        try:
            return int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    conv.__name__ = name
    return conv


def _float_option(text):
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


# --------------------------------------------------------------------------------------------
# Parser
# --------------------------------------------------------------------------------------------

def _bytes_option(text: str) -> int:
    """A byte count with an optional K/M/G suffix (powers of 1024)."""
    t = text.strip().upper().removesuffix("B")
    mult = {"K": 2**10, "M": 2**20, "G": 2**30}.get(t[-1:], 1)
    num = t[:-1] if mult > 1 else t
    try:
        value = float(num)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a size like 512M or 2G, got {text!r}") from None
    if not (value > 0 and value * mult < 2**62):
        raise argparse.ArgumentTypeError(f"expected a positive size, got {text!r}")
    return int(value * mult)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="epr", description="Dynamic cube-mapped reflections on OpenCL (MVR, VIR, EPR).")
    from . import __version__
    p.add_argument("--version", action="version", version=f"epr {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    r = sub.add_parser("render", help="render frames of a scene to images",
                       description="Render frames of a scene (a TOML file, or a shipped name: "
                                   "default, breakfast) to image files.")
    r.add_argument("scene", nargs="?", default=None, metavar="SCENE",
                   help="scene file or shipped scene name (default: default)")
    r.add_argument("--technique", "-t", default="mvr", metavar="NAME",
                   help="how the cube maps are made: mvr, vir or epr (default: mvr)")
    r.add_argument("--frames", "-n", default="1", metavar="N|A:B",
                   help="N frames from 0, or the half-open range A:B (default: 1)")
    r.add_argument("--out", "-o", default=None, metavar="PATH",
                   help="output image (.png .jpg .tif .exr); several frames need a %%04d field "
                        "(default: out/frame.png, or out/frame_%%04d.png for several frames)")
    r.add_argument("--cube-res", type=_int_option("cube-res"), default=256, metavar="N",
                   help="cube-map resolution, texels a side (default: 256)")
    r.add_argument("--size", default=None, metavar="WxH",
                   help="image size in pixels (default: the scene's camera.resolution)")
    r.add_argument("--stats", default=None, metavar="PATH.json", help="write per-frame stats as JSON")
    r.add_argument("--device", "-d", default=None, metavar="SPEC",
                   help="OpenCL device: 'platform:device' indices (see `epr devices`) or a name "
                        "substring (default: PYOPENCL_CTX, else a GPU, else PoCL)")
    r.add_argument("--dump-cubemaps", default=None, metavar="DIR",
                   help="also write every reflector's cube map as a cross image into DIR")
    r.add_argument("--density-scale", type=_float_option, default=1.0, metavar="F",
                   help="EPR sampling density relative to what the eye resolves (default: 1)")
    r.add_argument("--adaptive", action=argparse.BooleanOptionalAction, default=False,
                   help="per-reflector cube-map resolution from its size on screen (default: off)")
    r.add_argument("--min-cube-res", type=_int_option("min-cube-res"), default=16, metavar="N",
                   help="adaptive lower clamp (default: 16)")
    r.add_argument("--max-cube-res", type=_int_option("max-cube-res"), default=512, metavar="N",
                   help="adaptive upper clamp (default: 512)")
    r.add_argument("--atomics", default="auto", choices=("auto", "64", "fallback"),
                   help="64-bit atom_min, the two-pass 32-bit fallback, or auto (default)")
    r.add_argument("--memory-budget", type=_bytes_option, default=None, metavar="BYTES",
                   help="most memory a frame's point cloud may use, e.g. 512M or 2G; larger clouds "
                        "are made and splatted in chunks (default: a quarter of the device's memory)")
    r.add_argument("--work-group", type=_int_option("work-group"), default=None, metavar="N",
                   help="work-group size of every kernel launch (default: 64 on CPU devices, the "
                        "driver's choice elsewhere; 0: the driver's choice)")
    r.add_argument("--texel-clamp", action=argparse.BooleanOptionalAction, default=True,
                   help="EPR: no point spacing finer than the cube map's texels (default: on)")
    r.add_argument("--reach-cull", action=argparse.BooleanOptionalAction, default=True,
                   help="EPR: a triangle's points skip the cube maps none of whose texel centers sees "
                        "the triangle, and its spacing ignores them (default: on)")
    r.add_argument("--read-mask", action=argparse.BooleanOptionalAction, default=True,
                   help="EPR: draw only the cube-map texels the eye's reflections read (the image is the "
                        "same; off when --cube-dir asks for whole cube maps; default: on)")
    r.add_argument("--direct-centers", type=_int_option("direct-centers"), default=None, metavar="N",
                   help="EPR: a triangle whose texel centers in a cube map fit a box of N or fewer is "
                        "written there directly, ray-tested, instead of by its points (default: every "
                        "triangle on CPU devices, 64 elsewhere; 0: off)")
    r.add_argument("--lod", action=argparse.BooleanOptionalAction, default=True,
                   help="VIR/EPR: sample each object's coarsest level of detail the cube maps allow "
                        "(default: on; the eye's view always shows the full meshes)")
    r.add_argument("--lod-tolerance", type=_float_option, default=1.0, metavar="T",
                   help="largest geometric error of a level, in the smallest texels it can land in "
                        "(default: 1; 0: always the full meshes)")
    r.add_argument("--lod-per-map", action=argparse.BooleanOptionalAction, default=True,
                   help="a level per object and cube map (far maps get coarser ones) instead of one "
                        "per object for all its maps (default: on)")
    r.add_argument("--fused", action=argparse.BooleanOptionalAction, default=False,
                   help="VIR/EPR: generate and splat points in one kernel, no point cloud in memory "
                        "(default: off; slower on CPUs, see bench/RESULTS.md)")
    r.add_argument("--cluster", default=None, metavar="local[:N]|ADDRESS",
                   help="render on a Dask cluster: a local one of N worker processes, or the "
                        "scheduler at ADDRESS (needs the extra: pip install -e '.[cluster]')")
    r.add_argument("--chunk-size", type=_int_option("chunk-size"), default=None, metavar="N",
                   help="frames per cluster task (default: a quarter of the frames per worker)")
    r.add_argument("--resume", action="store_true",
                   help="skip frames whose image and stats are already complete")
    r.add_argument("--quiet", "-q", action="store_true", help="no progress bar and no summary")
    r.set_defaults(func=cmd_render)

    d = sub.add_parser("devices", help="list OpenCL devices and what they can do",
                       description="List every OpenCL device with its spec (for --device) and "
                                   "capabilities; '*' marks the one epr uses by default.")
    d.set_defaults(func=cmd_devices)

    b = sub.add_parser("bench", help="run a benchmark (epr bench NAME [ARGS...])", add_help=False,
                       description="Run a benchmark script; arguments are passed through.")
    b.add_argument("args", nargs=argparse.REMAINDER)
    b.set_defaults(func=None)
    return p


# --------------------------------------------------------------------------------------------
# render
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass
class RenderPlan:
    """Everything `epr render` will do, checked before any of it is done."""

    scene: object
    renderer: object            # None when rendering on a cluster (workers make their own)
    frames: range
    out_paths: list
    out_pattern: str
    stats_path: str | None
    cube_dir: str | None
    job: object                 # the FrameJob every frame is rendered from
    device: object              # the Device (here, or what the workers will look for)


def _option_error(e: InputError) -> InputError:
    opt = _OPTION_OF.get(e.source)
    return InputError(opt, e.problem) if opt else e


def plan_render(args) -> RenderPlan:
    """Validate every input of `epr render`; nothing is written here."""
    from . import output
    from .config import RenderConfig

    # the options alone first (cheap, and the clearest errors)
    frames = parse_frames(args.frames)
    size = parse_size(args.size) if args.size is not None else None
    try:
        config = RenderConfig(technique=args.technique, cube_res=args.cube_res, adaptive=args.adaptive,
                              min_cube_res=args.min_cube_res, max_cube_res=args.max_cube_res,
                              density_scale=args.density_scale, atomics=args.atomics,
                              memory_budget=args.memory_budget, work_group=args.work_group,
                              texel_clamp=args.texel_clamp, lod=args.lod,
                              lod_tolerance=args.lod_tolerance, lod_per_map=args.lod_per_map,
                              fused=args.fused, reach_cull=args.reach_cull,
                              direct_centers=args.direct_centers, read_mask=args.read_mask).validated()
    except InputError as e:
        raise _option_error(e) from None
    from .techniques import TECHNIQUES
    if config.technique not in TECHNIQUES:
        raise InputError("--technique", f"{config.technique!r} is not available in this build "
                                        f"(available: {', '.join(sorted(TECHNIQUES))})")
    out = args.out if args.out is not None else ("out/frame.png" if len(frames) == 1 else "out/frame_%04d.png")
    out_paths = output.frame_paths(out, frames, "--out")
    output.image_kind(out_paths[0], "--out")
    if len(set(out_paths)) != len(out_paths):
        raise InputError("--out", f"{out!r} gives several frames the same file name")
    output.check_writable_file(out_paths[0], "--out")
    if args.stats is not None:
        output.check_writable_file(args.stats, "--stats")
    if args.dump_cubemaps is not None:
        output.check_writable_dir(args.dump_cubemaps, "--dump-cubemaps")

    # then the scene (and its meshes), the device, and the renderer on it
    from .device import default_device
    from .renderer import Renderer
    from .scene import load_scene
    from .frames import FrameJob
    scene = load_scene(args.scene)
    if args.cluster is not None:
        from .cluster import parse_cluster
        parse_cluster(args.cluster)
    device = default_device(args.device)
    try:
        # on a cluster the workers build their own; building one here checks the config early
        renderer = Renderer(scene, device=device, size=size, config=config)
    except InputError as e:
        raise _option_error(e) from None
    job = FrameJob(scene=str(scene.source), config=config, size=(renderer.width, renderer.height),
                   device=args.device, out_pattern=out, cube_dir=args.dump_cubemaps)
    return RenderPlan(scene, renderer, frames, out_paths, out, args.stats, args.dump_cubemaps, job, device)


def _progress(frames, quiet: bool):
    if len(frames) < 2:
        return iter(frames)
    from tqdm import tqdm
    return tqdm(frames, file=sys.stderr, unit="frame", desc="rendering", leave=False,
                disable=quiet or not sys.stderr.isatty())


def run_render(plan: RenderPlan, quiet: bool = False, resume: bool = False) -> list[dict]:
    """Render the plan's frames in this process (skipping complete ones with `resume`)."""
    from .frames import frame_done, render_frame
    per_frame = []
    for frame in _progress(plan.frames, quiet):
        st = frame_done(plan.job, frame) if resume else None
        per_frame.append(st if st is not None else render_frame(plan.renderer, plan.job, frame))
    return per_frame


def run_cluster(plan: RenderPlan, spec: str, quiet: bool, resume: bool, chunk_size) -> list[dict]:
    """Render the plan's frames on a Dask cluster; the same files as in-process."""
    from .cluster import open_client, render_on_cluster
    uses_gpu = plan.device.caps.kind == "gpu"
    client, cluster = open_client(spec, uses_gpu)
    bar = None
    try:
        from tqdm import tqdm
        bar = tqdm(total=len(plan.frames), file=sys.stderr, unit="frame", desc="rendering", leave=False,
                   disable=quiet or not sys.stderr.isatty())
        return render_on_cluster(plan.job, plan.frames, client, resume=resume, chunk_size=chunk_size,
                                 uses_gpu=uses_gpu, progress=bar)
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()


def stats_document(plan: RenderPlan, per_frame: list[dict]) -> dict:
    r = plan.renderer
    config = dataclasses.asdict(r.config)
    config.update(size=[r.width, r.height], frames=[plan.frames.start, plan.frames.stop],
                  out=plan.out_pattern)
    return {"scene": str(plan.scene.source), "config": config, "device": r.device.caps.describe(),
            "frames": per_frame}


def summary_line(plan: RenderPlan, per_frame: list[dict]) -> str:
    r = plan.renderer
    wall = statistics.median(s["wall_ms"] for s in per_frame)
    dev = statistics.median(s["total_ms"] for s in per_frame)
    points = statistics.median(s.get("points", 0) for s in per_frame)
    n = len(per_frame)
    return (f"epr: {n} frame{'s' if n != 1 else ''}, {r.config.technique}, {r.device.caps.name}: "
            f"median {wall:.1f} ms/frame ({dev:.1f} ms on device), {int(points)} points/frame "
            f"-> {plan.out_pattern if n > 1 else plan.out_paths[0]}")


def cmd_render(args) -> int:
    from . import output
    plan = plan_render(args)
    if args.cluster is None:
        per_frame = run_render(plan, quiet=args.quiet, resume=args.resume)
    else:
        per_frame = run_cluster(plan, args.cluster, quiet=args.quiet, resume=args.resume,
                                chunk_size=args.chunk_size)
    if plan.stats_path is not None:
        output.write_json(plan.stats_path, stats_document(plan, per_frame))
    if not args.quiet:
        print(summary_line(plan, per_frame))
    return EXIT_OK


# --------------------------------------------------------------------------------------------
# devices, bench
# --------------------------------------------------------------------------------------------

def cmd_devices(args) -> int:
    from .device import capabilities, default_device, list_devices
    devices = list_devices()
    if not devices:
        raise DeviceError("OpenCL sees no device; install pocl-binary-distribution (pip) for a CPU device")
    try:
        default = default_device().device
    except EprError:
        default = None  # e.g. a PYOPENCL_CTX that matches nothing: list anyway, mark none
    for spec, dev in devices:
        mark = "*" if default is not None and dev == default else " "
        print(f"{mark} {spec:<6} {capabilities(dev).describe()}")
    if default is None:
        print("(no default device: PYOPENCL_CTX matches none of these)", file=sys.stderr)
    return EXIT_OK


def cmd_bench(argv: list[str]) -> int:
    """`epr bench ...` is handed whole to epr.bench_cli.main(argv) when that module exists."""
    import importlib
    try:
        mod = importlib.import_module("epr.bench_cli")
    except ModuleNotFoundError as e:
        if e.name != "epr.bench_cli":
            raise
        raise InputError("bench", "the benchmarks are not installed (no module epr.bench_cli); "
                                  "run the scripts in bench/ directly") from None
    return int(mod.main(argv) or 0)


# --------------------------------------------------------------------------------------------
# main
# --------------------------------------------------------------------------------------------

def _fail(message: str, status: int) -> int:
    # one line: the message may hold newlines (a build log); keep the first on this line
    print(f"epr: error: {message}", file=sys.stderr)
    return status


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "bench":
            return cmd_bench(argv[1:])
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as e:  # --help / --version
            return int(e.code or 0) if isinstance(e.code, int) or e.code is None else EXIT_USAGE
        return args.func(args)
    except UsageError as e:
        return _fail(str(e), EXIT_USAGE)
    except InputError as e:
        return _fail(" ".join(str(e).split("\n")), EXIT_USAGE)
    except DeviceError as e:
        return _fail(str(e), EXIT_FAILURE)  # a build log after the first line is the point
    except EprError as e:
        return _fail(str(e), EXIT_FAILURE)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)


if __name__ == "__main__":
    sys.exit(main())
