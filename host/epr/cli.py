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
import contextlib
import dataclasses
import os
import re
import signal
import statistics
import sys

from . import progress
from .errors import DeviceError, EprError, InputError

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2



def _options_of() -> dict:
    """API argument names (InputError.source) -> the option a command-line user typed: the render
    options named like RenderConfig's fields, and every tuning knob's (from the registry)."""
    from .tuning import KNOBS, option
    out = {"size": "--size", "frame": "--frames", "chunk_size": "--chunk-size"}
    out.update({name: "--" + name.replace("_", "-") for name in
                ("technique", "cube_res", "adaptive", "min_cube_res", "max_cube_res", "density_scale", "lod",
                 "lod_tolerance", "memory_budget", "lookup", "lookup_steps", "lookup_filter")})
    out.update({name: option(k) for name, k in KNOBS.items()})
    return out


_OPTION_OF = _options_of()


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
    m = re.fullmatch(r"\s*(\d{1,9})\s*[xX]\s*(\d{1,9})\s*", text or "")
    if not m:
        raise InputError("--size", f"expected WIDTHxHEIGHT in pixels (e.g. 320x240), got {_shown(text)}")
    w, h = int(m.group(1)), int(m.group(2))
    if w < 1 or h < 1 or w > 16384 or h > 16384:
        raise InputError("--size", f"width and height must be in [1, 16384], got {text!r}")
    return w, h


MAX_FRAME = 2**31 - 1  # frame numbers: 0 .. MAX_FRAME (what 32-bit frame counters in image tools hold)
MAX_CLUSTER_FRAMES = 1_000_000  # a cluster run: its driver keeps a record of every frame


def _shown(text, limit: int = 40) -> str:
    """`text` as a message quotes it: repr, a long one cut short with its length."""
    text = str(text)
    return repr(text) if len(text) <= limit else f"{text[:limit - 8]!r}... ({len(text)} characters)"


def _frame_number(digits: str, text: str) -> int:
    if len(digits) > len(str(MAX_FRAME)) or int(digits) > MAX_FRAME:
        raise InputError("--frames", f"frame numbers run from 0 to {MAX_FRAME}, got {_shown(text)}")
    return int(digits)


def parse_frames(text: str) -> range:
    """'N' -> frames 0..N-1; 'A:B' -> frames A..B-1 (half-open); never empty. A range object:
    frames are planned lazily, so a long sequence costs no memory up front."""
    t = (text or "").strip()
    m = re.fullmatch(r"(\d+)", t)
    if m:
        n = _frame_number(m.group(1), text)
        if n < 1:
            raise InputError("--frames", f"must render at least one frame, got {text!r}")
        return range(0, n)
    m = re.fullmatch(r"(\d+)\s*:\s*(\d+)", t)
    if m:
        a, b = _frame_number(m.group(1), text), _frame_number(m.group(2), text)
        if b <= a:
            raise InputError("--frames", f"the range A:B is half-open and needs A < B, got {text!r}")
        return range(a, b)
    raise InputError("--frames", f"expected a frame count N or a half-open range A:B "
                                 f"(non-negative integers), got {_shown(text)}")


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


class _Formatter(argparse.HelpFormatter):
    """Wraps descriptions as usual, but keeps lines that start with a space (examples) as they are."""

    def _fill_text(self, text, width, indent):
        import textwrap
        out = []
        for line in text.splitlines():
            out.append(indent + line if line.startswith(" ") or not line else
                       textwrap.fill(line, width, initial_indent=indent, subsequent_indent=indent,
                                     break_on_hyphens=False))  # an option's name stays whole
        return "\n".join(out)


class _HelpAll(argparse.Action):
    """--help-all: the help with every option, the tuning ones included."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        full = build_parser(show_all=True)
        full._subparsers._group_actions[0].choices["render"].print_help()
        parser.exit(0)


def _add_tuning_options(render, show_all: bool) -> None:
    """The "tuning" group of `epr render`: an option per registered knob (epr.tuning), described
    in `--help-all` only. Each defaults to None (the plan's per-device choice); check_options
    validates what is given against the registry."""
    from .tuning import KNOBS, default_text, option
    names = ", ".join(option(k) for k in KNOBS.values())
    g = render.add_argument_group("tuning",
                                  "Kernel choices for benchmarks and experiments; the defaults suit each device "
                                  "(`epr devices --plan` shows them). Options marked 'same bits' change only the "
                                  "speed." if show_all else
                                  f"Kernel choices for benchmarks and experiments ({names}): see --help-all.")
    g.add_argument("--help-all", action=_HelpAll, help="show every option, the tuning ones too, and exit")
    for k in KNOBS.values():
        text = f"{k.doc} ({'same bits; ' if k.same_bits else ''}default: {default_text(k)})"
        text = text.replace("%", "%%") if show_all else argparse.SUPPRESS
        if k.kind is bool:
            g.add_argument(option(k), dest=k.name, action=argparse.BooleanOptionalAction, default=None, help=text)
        elif k.kind is int:
            metavar = "{" + ",".join(str(c) for c in k.choices) + "}" if k.choices else "N"
            g.add_argument(option(k), dest=k.name, type=_int_option(option(k)[2:]), default=None, metavar=metavar,
                           help=text)
        else:  # argparse checks a fixed set of words itself (its message lists them)
            g.add_argument(option(k), dest=k.name, default=None, choices=k.choices, help=text)


def build_parser(show_all: bool = False) -> argparse.ArgumentParser:
    """The `epr` parser. `show_all`: also describe the tuning options in `epr render --help`
    (otherwise `--help-all` does)."""
    from .config import RenderConfig  # its defaults are the options' (config.py imports nothing heavy)
    p = _Parser(prog="epr", description="Dynamic cube-mapped reflections on OpenCL: render a scene's "
                                        "mirrors three ways (MVR, VIR, EPR) and compare them.",
                epilog="Run `epr COMMAND --help` for a command's options, e.g. `epr render --help`.",
                formatter_class=_Formatter)
    from . import __version__
    p.add_argument("--version", action="version", version=f"epr {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    sub.required = True

    r = sub.add_parser("render", help="render frames of a scene to image files",
                       description="Render frames of a scene (a TOML file, or a shipped name: default, "
                                   "breakfast) to image files.",
                       epilog="Examples:\n"
                              "  epr render                               the default scene, one frame, "
                              "out/frame.png\n"
                              "  epr render breakfast -t epr --adaptive   the paper's breakfast room\n"
                              "  epr render -t vir --frames 24 --out out/f_%04d.exr --stats out/stats.json\n"
                              "Bad input exits with status 2 and one line naming the option or file; "
                              "nothing is written.",
                       formatter_class=_Formatter)

    g = r.add_argument_group("scene and camera")
    g.add_argument("scene", nargs="?", default=None, metavar="SCENE",
                   help="a scene file (.toml) or a shipped scene: default, breakfast (default: default)")
    g.add_argument("--frames", "-n", default="1", metavar="N|A:B",
                   help="which frames of the scene's animation: the first N, or A up to (not "
                        "including) B; frame numbers go up to %d (default: 1)" % MAX_FRAME)
    g.add_argument("--size", default=None, metavar="WxH",
                   help="image size in pixels, e.g. 640x480 (default: the scene's camera.resolution)")

    g = r.add_argument_group("output")
    g.add_argument("--out", "-o", default=None, metavar="PATH",
                   help="the image to write (.png .jpg .tif: sRGB 8-bit; .exr: linear float); for "
                        "several frames put a frame-number field in it, like out/f_%%04d.png "
                        "(default: out/frame.png, or out/frame_%%04d.png for several frames)")
    g.add_argument("--stats", default=None, metavar="PATH.json",
                   help="also write every frame's timings and counts to this JSON file")
    g.add_argument("--dump-cubemaps", default=None, metavar="DIR",
                   help="also write each mirror's cube map as a cross-shaped image into DIR")
    g.add_argument("--resume", action="store_true",
                   help="skip frames already written completely by an earlier run (for an "
                        "interrupted sequence)")
    g.add_argument("--quiet", "-q", action="store_true",
                   help="print nothing but errors: no progress, no summary")

    g = r.add_argument_group("speed and accuracy",
                             "How the mirrors' cube maps are made: the technique and how much detail "
                             "it spends.")
    g.add_argument("--technique", "-t", default="mvr", metavar="NAME",
                   help="mvr: draw the scene six times per mirror (exact, slowest with many mirrors); "
                        "vir: points dense enough for every cube-map texel; epr: points only as dense "
                        "as your eye can see in the mirror (fastest); raytrace: exact one-bounce reflections through "
                        "Embree, the reference (needs the embreex package); ideal: cube maps of one exact ray per "
                        "texel (default: mvr)")
    g.add_argument("--cube-res", type=_int_option("cube-res"), default=256, metavar="N",
                   help="detail of each mirror's reflection: its cube map's texels per side "
                        "(default: 256)")
    g.add_argument("--adaptive", action=argparse.BooleanOptionalAction, default=False,
                   help="give each mirror the cube-map detail its size on screen needs (and none "
                        "when it is out of view) instead of --cube-res (default: off)")
    g.add_argument("--min-cube-res", type=_int_option("min-cube-res"), default=16, metavar="N",
                   help="with --adaptive: the least detail a visible mirror gets (default: 16)")
    g.add_argument("--max-cube-res", type=_int_option("max-cube-res"), default=512, metavar="N",
                   help="with --adaptive: the most detail a mirror gets (default: 512)")
    g.add_argument("--density-scale", type=_float_option, default=1.0, metavar="F",
                   help="epr: more than 1 samples finer than the eye needs (sharper, slower), less "
                        "than 1 coarser (default: 1)")
    g.add_argument("--lod", action=argparse.BooleanOptionalAction, default=True,
                   help="vir/epr: reflect simplified copies of detailed objects where the cube map "
                        "cannot tell the difference (default: on; what you see directly is never "
                        "simplified)")
    g.add_argument("--lod-tolerance", type=_float_option, default=RenderConfig.lod_tolerance, metavar="T",
                   help="with --lod: how far a simplified copy may stray, in cube-map texels "
                        f"(default: {RenderConfig.lod_tolerance:g}; larger is faster, 0: never simplify)")

    g.add_argument("--lookup", default="nearest", choices=("nearest", "distance"),
                   help="how a mirror reads its cube map: nearest (the reflected direction, as if the "
                        "surroundings were far away) or distance (search along the reflected ray "
                        "against each texel's stored distance: less parallax error) (default: nearest)")
    g.add_argument("--lookup-steps", type=_int_option("lookup-steps"), default=16, metavar="N",
                   help="with --lookup distance: steps of the search along the ray (default: 16)")
    g.add_argument("--lookup-filter", default="nearest", choices=("nearest", "bilinear"),
                   help="how a lookup reads the cube map: its nearest texel, or the 2x2 about it blended "
                        "bilinearly, seamless across the faces' edges (default: nearest)")

    g = r.add_argument_group("device")
    g.add_argument("--device", "-d", default=None, metavar="SPEC",
                   help="the OpenCL device to render on: an index pair like 0:1 or part of its name "
                        "(`epr devices` lists them; default: PYOPENCL_CTX, else a GPU, else PoCL)")
    g.add_argument("--memory-budget", type=_bytes_option, default=None, metavar="BYTES",
                   help="most device memory a frame's points may take, e.g. 512M or 2G; more is "
                        "processed in parts, same image (default: a quarter of the device's memory)")

    g = r.add_argument_group("cluster",
                             "Render a long sequence on Dask workers (needs: pip install -e '.[cluster]').")
    g.add_argument("--cluster", default=None, metavar="local[:N]|ADDRESS",
                   help="local: N worker processes on this machine (default N: one a core); or the "
                        "address of a running Dask scheduler, e.g. tcp://host:8786")
    g.add_argument("--chunk-size", type=_int_option("chunk-size"), default=None, metavar="N",
                   help="frames in each task sent to a worker (default: about a quarter of each "
                        "worker's share)")

    _add_tuning_options(r, show_all)
    r.set_defaults(func=cmd_render)

    d = sub.add_parser("devices", help="list the OpenCL devices and what they can do",
                       description="List every OpenCL device with its spec (for --device) and "
                                   "capabilities; '*' marks the one epr uses by default.")
    d.add_argument("--plan", action="store_true",
                   help="also print the kernel plan each technique gets on each device: every tuning "
                        "knob's value and where it comes from, EPR's path, the cube-map kernels (the "
                        "per-device speed knobs are measured at a device's first use and cached; "
                        "EPR_TUNING=remeasure measures again, EPR_TUNING=off uses the device's defaults)")
    d.set_defaults(func=cmd_devices)

    b = sub.add_parser("bench", help="run a benchmark: epr bench NAME [ARGS...]", add_help=False,
                       description="Run a benchmark script; arguments are passed through.")
    b.add_argument("args", nargs=argparse.REMAINDER)
    b.set_defaults(func=None)
    return p


# --------------------------------------------------------------------------------------------
# render
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass
class RenderOptions:
    """The options of `epr render`, checked: no scene loaded, no device opened, nothing written."""

    frames: range
    size: tuple | None
    config: object              # RenderConfig, validated
    out_pattern: str
    stats_path: str | None
    cube_dir: str | None
    cluster: tuple | None       # parse_cluster's (kind, arg), or None: in this process
    chunk_size: int | None


@dataclasses.dataclass
class RenderPlan:
    """Everything `epr render` renders from, once the scene is loaded and the renderer made."""

    scene: object
    renderer: object            # on a cluster: the driver's check (workers make their own)
    frames: range
    out_pattern: str
    stats_path: str | None
    cube_dir: str | None
    job: object                 # the FrameJob every frame is rendered from
    device: object              # the Device (here, or what the workers will look for)

    def out_path(self, frame: int) -> str:
        return self.job.image_path(frame)


def _option_error(e: InputError) -> InputError:
    opt = _OPTION_OF.get(e.source)
    return InputError(opt, e.problem) if opt else e


def check_options(args) -> RenderOptions:
    """Every option of `epr render` on its own (cheap, and the clearest errors): before the scene
    is read, a device opened, a cluster contacted or anything written."""
    from . import output
    from .config import RenderConfig
    from .tuning import KNOBS

    frames = parse_frames(args.frames)
    size = parse_size(args.size) if args.size is not None else None
    try:
        config = RenderConfig(technique=args.technique, cube_res=args.cube_res, adaptive=args.adaptive,
                              min_cube_res=args.min_cube_res, max_cube_res=args.max_cube_res,
                              density_scale=args.density_scale, memory_budget=args.memory_budget, lod=args.lod,
                              lod_tolerance=args.lod_tolerance, lookup=args.lookup, lookup_steps=args.lookup_steps,
                              lookup_filter=args.lookup_filter,
                              tuning={name: getattr(args, name) for name in KNOBS}).validated()
    except InputError as e:
        raise _option_error(e) from None
    from .techniques import TECHNIQUES
    if config.technique not in TECHNIQUES:
        raise InputError("--technique", f"{config.technique!r} is not available in this build "
                                        f"(available: {', '.join(sorted(TECHNIQUES))})")
    # cluster options: all of them, before anything is started
    cluster = None
    if args.cluster is not None:
        from .cluster import parse_cluster
        cluster = parse_cluster(args.cluster)
        if len(frames) > MAX_CLUSTER_FRAMES:
            raise InputError("--frames", f"a cluster run takes at most {MAX_CLUSTER_FRAMES} frames (its "
                                         f"driver keeps a record of each), got {len(frames)}; split the "
                                         f"range into runs of --frames A:B")
    chunk_size = None
    if args.chunk_size is not None:
        if args.cluster is None:
            raise InputError("--chunk-size", "sets the frames per cluster task: it needs --cluster")
        from .cluster import check_chunk_size
        chunk_size = check_chunk_size(args.chunk_size)
    # outputs: every location writable, no two outputs the same file (frames planned lazily:
    # a pattern's names are checked on its first frames, never listed)
    out = args.out if args.out is not None else ("out/frame.png" if len(frames) == 1 else "out/frame_%04d.png")
    from .export import check_video_out, is_video_path
    if is_video_path(out):  # every frame into one video file (epr.export.VideoWriter)
        check_video_out(out, cluster=args.cluster is not None, resume=args.resume)
    else:
        output.frame_paths(out, frames[:2], "--out")  # several frames need a frame-number field
        if len(frames) > 1:
            output.frame_paths(out, [frames[0], frames[-1]], "--out")
        first = output.frame_path(out, frames[0], "--out")
        if os.path.isdir(first):
            raise InputError("--out", f"{first!r} is a directory, expected an image file name like "
                                      f"{os.path.join(first, 'frame.png')!r}")
        output.image_kind(first, "--out")
        output.check_writable_file(first, "--out")
    if args.stats is not None:
        output.check_writable_file(args.stats, "--stats")
        from .frames import sidecar_path
        if _in_frames(output.frame_of(out, args.stats), frames):
            raise InputError("--stats", f"{args.stats!r} is also a frame's image (--out {out!r})")
        if _in_frames(output.frame_of(sidecar_path(out), args.stats), frames):
            raise InputError("--stats", f"{args.stats!r} is where a frame's own stats go (the sidecars "
                                        f"--resume reads); choose another name")
    if args.dump_cubemaps is not None:
        output.check_writable_dir(args.dump_cubemaps, "--dump-cubemaps")
    return RenderOptions(frames, size, config, out, args.stats, args.dump_cubemaps, cluster, chunk_size)


def _in_frames(frame, frames) -> bool:
    return frame is not None and frame in frames


# --------------------------------------------------------------------------------------------
# no output may be an input
# --------------------------------------------------------------------------------------------

def scene_inputs(scene_arg) -> list[tuple[str, str]]:
    """The files a run reads, as (path, what it is): the scene file and the mesh files its
    [[object]] entries name. Read from the TOML directly (cheap: before the scene is built); a
    file that does not parse lists only itself (loading it reports the error)."""
    import tomllib
    from pathlib import Path

    from .scene import _resolve
    path, _ = _resolve(scene_arg)
    path = Path(path)
    found = [(str(path), "the scene file")]
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except (OSError, ValueError):
        return found
    objects = data.get("object", [])
    for i, o in enumerate(objects if isinstance(objects, list) else []):
        mesh = o.get("mesh") if isinstance(o, dict) else None
        if isinstance(mesh, str) and mesh:
            found.append((str((path.parent / mesh).resolve()), f"the mesh {mesh!r} of object[{i}]"))
    return found


def check_outputs_not_inputs(opts: RenderOptions, scene_arg) -> None:
    """InputError when a file this run would write is one it reads (the scene or a mesh)."""
    from . import output
    from .frames import sidecar_path
    outputs = [("--out", opts.out_pattern), ("--out", sidecar_path(opts.out_pattern))]
    if opts.stats_path is not None:
        outputs.append(("--stats", opts.stats_path))
    for path, what in scene_inputs(scene_arg):
        if not os.path.exists(path):
            continue  # loading the scene reports it
        for option, pattern in outputs:
            f = output.frame_of(pattern, path, option) if option == "--out" else \
                (0 if _same_file(pattern, path) else None)
            if f is not None and (option != "--out" or not output.has_frame_field(pattern) or
                                  _in_frames(f, opts.frames)):
                shown = output.frame_path(pattern, f, option) if option == "--out" else pattern
                raise InputError(option, f"{shown!r} is {what}, an input of this run: "
                                         "it would be overwritten; choose another path")
        if opts.cube_dir is not None:
            if os.path.realpath(opts.cube_dir) == os.path.dirname(os.path.realpath(path)) and \
                    _CUBE_FILE.fullmatch(os.path.basename(path)):
                raise InputError("--dump-cubemaps", f"{path!r} is {what}, an input of this run, and has the "
                                                    "name of a cube-map image this option writes there "
                                                    "(cube_<frame>_<slot>_<name>.png); choose another directory")


_CUBE_FILE = re.compile(r"cube_\d{4,}_\d+_[A-Za-z0-9._-]+\.png")


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


# --------------------------------------------------------------------------------------------
# planning and rendering
# --------------------------------------------------------------------------------------------

def _job(opts: RenderOptions, scene_source, config, size, device_spec):
    from .frames import FrameJob
    return FrameJob(scene=str(scene_source), config=config, size=size, device=device_spec,
                    out_pattern=opts.out_pattern, cube_dir=opts.cube_dir)


def _load_scene(scene_arg):
    from .scene import load_scene
    shown = scene_arg if scene_arg is not None else "default"
    with progress.phase(f"loading scene {shown}", kind="scene"):
        return load_scene(scene_arg)


def build_plan(opts: RenderOptions, args, *, for_cluster: bool = False) -> RenderPlan:
    """Load the scene (and its meshes), open the device and make the renderer on it (on a
    cluster, the driver's renderer only checks: no levels of detail, the workers make their own)."""
    from .device import default_device
    from .renderer import Renderer
    scene = _load_scene(args.scene)
    device = default_device(args.device)
    config = opts.config.with_(lod=False) if for_cluster else opts.config
    try:
        renderer = Renderer(scene, device=device, size=opts.size, config=config)
    except InputError as e:
        raise _option_error(e) from None
    job = _job(opts, scene.source, opts.config, (renderer.width, renderer.height), args.device)
    return RenderPlan(scene, renderer, opts.frames, opts.out_pattern, opts.stats_path, opts.cube_dir, job, device)


def plan_render(args) -> RenderPlan:
    """Validate every input of `epr render` and make its renderer; nothing is written here."""
    opts = check_options(args)
    check_outputs_not_inputs(opts, args.scene)
    return build_plan(opts, args, for_cluster=opts.cluster is not None)


class _Summary:
    """The frames of a run as they come: counts, and the figures the summary line quotes from
    at most SAMPLE rendered frames (a uniform sample beyond that: memory stays bounded)."""

    SAMPLE = 10_000

    def __init__(self):
        import random
        self.rendered = self.skipped = 0
        self.sample: list = []
        self._rng = random.Random(0)

    def add(self, st: dict, skipped: bool) -> None:
        if skipped:
            self.skipped += 1
            return
        self.rendered += 1
        row = (st["wall_ms"], st["total_ms"], st.get("points", 0))
        if len(self.sample) < self.SAMPLE:
            self.sample.append(row)
        else:
            j = self._rng.randrange(self.rendered)
            if j < self.SAMPLE:
                self.sample[j] = row


def stats_head(plan_or_none, opts: RenderOptions, args) -> dict:
    """The stats document's fields before its frames."""
    if plan_or_none is not None:
        r = plan_or_none.renderer
        config = opts.config.describe()  # what was asked for (a cluster driver's own renderer skips LOD)
        config.update(size=[r.width, r.height], plan=r.plan.describe())
        scene, device = str(plan_or_none.scene.source), r.device.caps.describe()
    else:  # nothing rendered (--resume found every frame complete): what was asked for
        from .device import default_device
        from .scene import _resolve
        config = opts.config.describe()
        config.update(size=list(opts.size) if opts.size else None)
        scene, device = str(_resolve(args.scene)[1]), default_device(args.device).caps.describe()
    config.update(frames=[opts.frames.start, opts.frames.stop], out=opts.out_pattern)
    return {"scene": scene, "config": config, "device": device}


def summary_line(opts: RenderOptions, plan, summary: _Summary) -> str:
    n = summary.rendered + summary.skipped
    what = f"{n} frame{'s' if n != 1 else ''}"
    if summary.skipped:
        what += f" ({summary.skipped} already complete and skipped, {summary.rendered} rendered)"
    dest = opts.out_pattern if n > 1 else plan.out_path(opts.frames[0]) if plan else opts.out_pattern
    if not summary.rendered:
        return f"epr: {what}: nothing left to render -> {dest}"
    r = plan.renderer
    walls, devs, points = zip(*summary.sample)
    sampled = f" (of a sample of {len(summary.sample)})" if len(summary.sample) < summary.rendered else ""
    return (f"epr: {what}, {r.config.technique}, {r.device.caps.name}: median{sampled} "
            f"{statistics.median(walls):.1f} ms/frame ({statistics.median(devs):.1f} ms on device), "
            f"{int(statistics.median(points))} points/frame -> {dest}")


def _stats_writer(opts, head):
    from . import output
    if opts.stats_path is None:
        return contextlib.nullcontext(None)
    return output.JsonFramesWriter(opts.stats_path, head)


def _clean_stale(opts: RenderOptions) -> int:
    """--resume: remove what interrupted writes of this job left (temporary files only)."""
    from . import output
    from .frames import stale_temp_files
    found = stale_temp_files(_job(opts, "", opts.config, None, None))
    if opts.stats_path is not None:
        name = os.path.basename(opts.stats_path)
        found += output.stale_temp_files(os.path.dirname(os.path.abspath(opts.stats_path)),
                                         lambda n: n == name)
    return output.remove_files(found)


def run_in_process(opts: RenderOptions, args) -> tuple:
    """Render the frames here, one at a time (skipping complete ones with --resume), the stats
    streamed to --stats in frame order. (plan or None, summary)."""
    from .frames import BackgroundWriter, frame_done, write_frame
    probe = _job(opts, "", opts.config, None, None)
    first_left = opts.frames.start
    if args.resume:
        with progress.phase("finding finished frames", total=len(opts.frames), unit="frame") as ph:
            first_left = None
            for f in opts.frames:
                if frame_done(probe, f) is None:
                    first_left = f
                    break
                ph.advance()
    plan = build_plan(opts, args) if first_left is not None else None
    summary = _Summary()
    from .export import VideoWriter, is_video_path
    video = VideoWriter(opts.out_pattern) if plan is not None and is_video_path(opts.out_pattern) else None
    with contextlib.ExitStack() as finish:
        if video is not None:
            finish.enter_context(video)  # moved into place only once every frame is in
        with _stats_writer(opts, stats_head(plan, opts, args)) as stats:
            def account(results):
                for st, skipped in results:
                    summary.add(st, skipped)
                    ph.advance()

            def streamed(st, skipped):
                # --stats' indented JSON (~15 ms a full-size frame, pure Python) is written on the
                # writer's thread too, in frame order, while the next frame renders
                if stats is not None:
                    stats.add(st)
                return st, skipped

            # frame N's files are written on a thread while frame N+1 renders (frames.BackgroundWriter)
            with progress.phase("rendering", total=len(opts.frames), unit="frame", kind="frames") as ph, \
                    BackgroundWriter() as writer:
                for f in opts.frames:
                    st = frame_done(probe, f) if args.resume else None
                    if st is not None:
                        writer.submit(streamed, st, True)  # in order with the written ones
                    else:
                        frame = plan.renderer.render(f, read_cubemaps=plan.job.cube_dir is not None)
                        writer.submit(lambda *a: streamed(write_frame(*a), False), plan.renderer.scene, plan.job, f,
                                      frame, video)
                    account(writer.completed())
                account(writer.finish())
            if stats is not None:
                stats.commit()
    return plan, summary


def run_on_cluster(opts: RenderOptions, args) -> tuple:
    """Render the frames on a Dask cluster: the frames left to render and the scheduler are
    checked before the scene is loaded or anything built. (plan or None, summary)."""
    from .cluster import open_client, render_on_cluster
    from .device import default_device
    from .frames import frame_done
    probe = _job(opts, "", opts.config, None, None)
    done = {}
    if args.resume:
        with progress.phase("finding finished frames", total=len(opts.frames), unit="frame") as ph:
            for f in opts.frames:
                st = frame_done(probe, f)
                if st is not None:
                    done[f] = st
                ph.advance()
    left = [f for f in opts.frames if f not in done]
    plan, rendered = None, {}
    if left:
        uses_gpu = default_device(args.device).caps.kind == "gpu"
        with progress.phase(f"connecting to the cluster ({args.cluster})"):
            client, cluster = open_client(args.cluster, uses_gpu)
        try:
            plan = build_plan(opts, args, for_cluster=True)
            with progress.phase("rendering", total=len(left), unit="frame", kind="frames") as ph:
                bar = _Advance(ph)
                for st in render_on_cluster(plan.job, left, client, chunk_size=opts.chunk_size,
                                            uses_gpu=uses_gpu, progress=bar):
                    rendered[st["frame"]] = st
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    summary = _Summary()
    with _stats_writer(opts, stats_head(plan, opts, args)) as stats:
        for f in opts.frames:
            skipped = f in done
            st = done[f] if skipped else rendered[f]
            summary.add(st, skipped)
            if stats is not None:
                stats.add(st)
        if stats is not None:
            stats.commit()
    return plan, summary


class _Advance:
    """render_on_cluster's progress argument (anything with update(n)) onto a progress phase."""

    def __init__(self, ph):
        self.ph = ph

    def update(self, n: int) -> None:
        if n:
            self.ph.advance(n)


def cmd_render(args) -> int:
    progress.configure(enabled=not args.quiet)
    _show_notices(quiet=args.quiet)
    try:
        opts = check_options(args)
        check_outputs_not_inputs(opts, args.scene)
        if args.resume:
            _clean_stale(opts)
        run = run_in_process if opts.cluster is None else run_on_cluster
        plan, summary = run(opts, args)
    finally:
        progress.configure(enabled=False)
    if not args.quiet:
        print(summary_line(opts, plan, summary))
    return EXIT_OK


# --------------------------------------------------------------------------------------------
# devices, bench
# --------------------------------------------------------------------------------------------

COMMANDS = "epr.commands"  # entry point group: `epr NAME` commands other packages provide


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
        if args.plan:
            print(_plan_text(spec))
    if default is None:
        print("(no default device: PYOPENCL_CTX matches none of these)", file=sys.stderr)
    return EXIT_OK


PLAN_TECHNIQUES = ("mvr", "vir", "epr")  # the OpenCL techniques (the Embree references plan nothing)


def _plan_text(spec: str) -> str:
    """The plans of PLAN_TECHNIQUES on device `spec` under the default config, as indented lines:
    each knob's value and source once (they do not depend on the technique), then each
    technique's path and cube-map kernels."""
    from .config import RenderConfig
    from .device import open_device
    from .plan import SOURCES, KernelPlan
    from .renderer import measured_tuning
    from .tuning import KNOBS
    try:
        device = open_device(spec)
        plans = {t: KernelPlan.resolve(RenderConfig(technique=t), device, measure=measured_tuning) for t in PLAN_TECHNIQUES}
    except EprError as e:
        return f"         no plan: {' '.join(str(e).split())}"
    first = plans[PLAN_TECHNIQUES[0]]
    width = max(len(n) for n in KNOBS)
    source_width = max(len(s) for s in SOURCES)
    lines = ["         plan (knob, value, where it comes from, the techniques that read it):"]
    for name, knob in KNOBS.items():
        lines.append(f"           {name:<{width}} {str(first.values[name]):<10} {first.sources[name]:<{source_width}} "
                     f"{', '.join(knob.techniques)}")
    for t, plan in plans.items():
        path = f"path {plan.epr_path}; " if plan.epr_path else ""
        lines.append(f"           {t}: {path}cube maps by {', '.join(plan.cube_map_kernels())}")
    d = first.describe()
    lines.append(f"           texels: {d['texel_passes']}; capability options: {d['capabilities'] or 'none'}")
    for name, why in d["device_problems"].items():
        lines.append(f"           device problem, {name}: {why}")
    m = d["measured"]
    lines.append(f"           measured tuning: {'read from' if m['from_cache'] else 'measured now in'} "
                 f"{m['cache'] if m['from_cache'] else str(m['seconds']) + ' s, cached in ' + str(m['cache'])} "
                 f"(measured {m['measured_at']}; EPR_TUNING=remeasure measures again)" if m else
                 "           tuning not measured (EPR_TUNING=off, or a simulator): the device's defaults")
    if m:
        lines.append(_budget_text(m))
    return "\n".join(lines)


def _budget_text(m: dict) -> str:
    """What a measurement's time budget left untimed (epr.autotune), in a line."""
    budget = "no budget" if m.get("budget_s") is None else f"budget {m['budget_s']} s"
    spent = f"{m['spent_s']} s beyond the defaults' builds" if m.get("spent_s") is not None else "time not recorded"
    over = f", over by {m['over_budget_s']} s" if m.get("over_budget_s") else ""
    untimed = "; ".join(f"{n} {', '.join(map(str, v))}" for n, v in (m.get("not_timed") or {}).items())
    return (f"           measured in {spent} ({budget}{over}); "
            + (f"not timed, the budget spent (a knob none of whose values was timed keeps the device's default): {untimed}; "
               f"EPR_TUNING=remeasure EPR_TUNING_BUDGET=unlimited times them" if untimed else "every candidate timed"))


def cmd_bench(argv: list[str]) -> int:
    """`epr bench ...` is handed whole to the command registered as "bench" in the entry point group
    COMMANDS (the benchmarks: a package of their own, installed beside epr, which never imports it)."""
    from importlib.metadata import entry_points
    found = entry_points(group=COMMANDS, name="bench")
    if not found:
        raise InputError("bench", f"the benchmarks are not installed (no 'bench' command in the entry point group "
                                  f"{COMMANDS!r}); install epr from its source tree: pip install -e .")
    command = next(iter(found))
    try:
        run = command.load()
    except ModuleNotFoundError as e:
        if e.name is None or not (command.module == e.name or command.module.startswith(e.name + ".")):
            raise  # the benchmarks are there; something they import is not
        raise InputError("bench", f"the benchmarks' command {command.value} is registered but its module {e.name} "
                                  f"is gone; reinstall epr from its source tree: pip install -e .") from None
    return int(run(argv) or 0)


# --------------------------------------------------------------------------------------------
# main
# --------------------------------------------------------------------------------------------

def _fail(message: str, status: int) -> int:
    # one line: the message may hold newlines (a build log); keep the first on this line
    print(f"epr: error: {message}", file=sys.stderr)
    return status


class Terminated(BaseException):
    """SIGTERM, raised in the main thread like KeyboardInterrupt, so every `finally` runs: the
    temporary file of a write in progress is removed, a cluster is closed."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _show_notices(quiet: bool) -> None:
    """What a scene's files ask for that epr does not model (`InputNotice`) as one line, "epr: note:
    ...", on stderr (none with --quiet); every other warning as Python shows it."""
    import warnings

    from .errors import InputNotice
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, InputNotice):
            if not quiet:
                print(f"epr: note: {message}", file=sys.stderr, flush=True)
            return
        shown(message, category, filename, lineno, file, line)

    warnings.showwarning = show


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:  # `epr` alone: what it can do
        build_parser().print_help(sys.stderr)
        return EXIT_USAGE
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (epr.cli.main called from one): keep the default
        pass
    try:
        if argv[0] == "bench":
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
    except Terminated:
        return _fail("terminated", 128 + signal.SIGTERM)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
