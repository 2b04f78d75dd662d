"""Files epr writes: images (OpenImageIO), cube-map crosses, frame-numbered paths, JSON.

Every write is atomic: the data goes to a temporary file in the destination directory (named
`.<name>.tmp-<pid><ext>`, so the real extension stays last and OpenImageIO picks the format
from it) and is then moved over the destination with `os.replace`. A failed write removes the
temporary file, so a destination is either the old file, the complete new one, or absent.

Images arrive as linear float RGB. 8-bit formats (PNG, JPEG, TIFF) are encoded with the sRGB
transfer function (IEC 61966-2-1, piecewise: linear toe, then a 1/2.4 power); OpenEXR keeps
the linear values as 32-bit float.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import signal
import tempfile
import threading

import numpy as np

from .errors import InputError

# extension -> how the pixels are stored
_FORMATS = {".png": "srgb8", ".jpg": "srgb8", ".jpeg": "srgb8", ".tif": "srgb8", ".tiff": "srgb8",
            ".exr": "linear_float"}
IMAGE_EXTENSIONS = tuple(_FORMATS)

# How PNGs are compressed (OpenImageIO's png: attributes; the pixels are the same in any setting).
# Measured on epr's rendered frames (bench/notes/s12_b.md, bench/notes/host_profile/png_levels.py):
# libpng's default adaptive row filter (it tries sub/up/average/paeth on every row) costs 2.6x the
# time of no filter on these frames and gives 12-16% larger files. Unfiltered, zlib's level 3 (the
# last of its fast levels) encodes a 1024x576 frame in ~12 ms against ~25 at level 6, for files
# 1.3x level 6's (1.08-1.15x what OpenImageIO's defaults wrote, at 1/5 of their time). On a CPU
# device the encode takes cores from the next frame's kernels: in a 24-frame sequence level 3 gave
# 13% more frames a second than level 6 (same run, 1024x576): PNGs are written at level 3.
PNG_ATTRIBUTES = {"png:compressionLevel": 3, "png:filter": 0x08}  # 0x08: PNG_FILTER_NONE (png.h)

EMPTY_TEXEL_COLOR = (1.0, 0.0, 1.0)  # magenta (linear) marks cube-map texels nothing wrote
CROSS_BACKGROUND = (0.0, 0.0, 0.0)   # the unused cells of the cross


# --------------------------------------------------------------------------------------------
# Color
# --------------------------------------------------------------------------------------------

def linear_to_srgb(x) -> np.ndarray:
    """sRGB-encode linear values (clipped to [0, 1]; NaN becomes 0), float in [0, 1]."""
    x = np.nan_to_num(np.asarray(x, np.float64), nan=0.0, posinf=1.0, neginf=0.0)
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def srgb_to_linear(x) -> np.ndarray:
    """Inverse of linear_to_srgb on [0, 1]."""
    x = np.clip(np.asarray(x, np.float64), 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


def srgb8_formula(image) -> np.ndarray:
    """uint8 sRGB-encoded pixels of linear values, by the float64 formula (rounded to nearest):
    the definition `to_srgb8` follows byte for byte."""
    return np.floor(linear_to_srgb(image) * 255.0 + 0.5).astype(np.uint8)


class _Srgb8Table:
    """srgb8_formula of every float32, as a table on the float32's bit pattern.

    The byte the formula gives is a non-decreasing function of a non-negative float32's bits (as
    the float grows, so do its bits), stepping at 255 thresholds in [0, 1]. Bucket the 2^32 bit
    patterns by their top 16 bits: each bucket holds at most one step (the buckets are 1/128 of an
    octave wide, consecutive steps at least 1/111 of their value apart, near 1.0),
    so a float's byte is `low` below its bucket's threshold and `high` from it on. The thresholds
    are found by bisection on the bit patterns with the formula itself, so every byte is the
    formula's: NaN 0, +inf 255, negatives (and -0, -NaN) 0, denormals 0. A bucket with no step
    has threshold 2^32-1 and low == high. The one bucket that is not non-decreasing holds +inf
    (255) and the positive NaNs above it (0): the same bisection finds its step (the first NaN).
    Built once (~10 ms); 384 kB."""

    def __init__(self):
        hi = np.arange(1 << 16, dtype=np.uint32)
        first, last = hi << 16, (hi << 16) | 0xFFFF
        self.low, self.high = self._bytes(first), self._bytes(last)
        self.threshold = np.full(1 << 16, 0xFFFFFFFF, np.uint32)
        step = np.nonzero(self.low != self.high)[0]
        finite = step[step < 0x7F80]
        # more than one step in a bucket would make high - low > 1 (the formula being monotone)
        if np.any(self.high[finite].astype(int) - self.low[finite] != 1):  # pragma: no cover
            raise AssertionError("sRGB8 table: a bucket holds more than one step")
        # the first bit pattern of each bucket with a step whose byte is the bucket's high one
        lo, up = first[step].astype(np.int64), last[step].astype(np.int64)  # byte(lo) low, byte(up) high
        want = self.high[step]
        while np.any(up - lo > 1):
            mid = (lo + up) // 2
            is_high = self._bytes(mid.astype(np.uint32)) == want
            up, lo = np.where(is_high, mid, up), np.where(is_high, lo, mid)
        self.threshold[step] = up

    @staticmethod
    def _bytes(bits) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            return srgb8_formula(np.asarray(bits, np.uint32).view(np.float32))

    # values a pass: the pass's temporaries (~1 MB) stay in the cache; whole 1024x576 frames
    # at once measured 1.6-2x slower (24-34 vs 13-19 ms, bench/notes/s12_b.md)
    CHUNK = 1 << 15

    def __call__(self, image: np.ndarray) -> np.ndarray:
        flat = np.ascontiguousarray(image).view(np.uint32).reshape(-1)
        out = np.empty(flat.shape, np.uint8)
        for start in range(0, flat.size, self.CHUNK):
            bits = flat[start:start + self.CHUNK]
            hi = bits >> 16
            out[start:start + self.CHUNK] = np.where(bits >= self.threshold.take(hi), self.high.take(hi),
                                                     self.low.take(hi))
        return out.reshape(np.shape(image))


_srgb8_table = None
_srgb8_lock = threading.Lock()


def to_srgb8(image) -> np.ndarray:
    """uint8 sRGB-encoded pixels of a linear float image (rounded to nearest): srgb8_formula's
    bytes, for float32 images through a table on the float bits (5-7x faster than the float64
    power; the same bytes: tests/test_srgb8.py, and every float32 bit pattern once,
    bench/notes/host_profile/srgb8_sweep.py). Other dtypes take the formula."""
    global _srgb8_table
    image = np.asarray(image)
    if image.dtype != np.float32:  # float64 (or a non-native byte order) has no table
        return srgb8_formula(image)
    if _srgb8_table is None:
        with _srgb8_lock:  # the writer thread and the main one may both ask first
            if _srgb8_table is None:
                _srgb8_table = _Srgb8Table()
    return _srgb8_table(image)


# --------------------------------------------------------------------------------------------
# Paths
# --------------------------------------------------------------------------------------------

# printf-style integer conversions: %d, %4d, %04d (and %% for a literal percent sign)
_CONV = re.compile(r"%(%|0?\d*d)")


def _conversions(pattern: str, source: str) -> int:
    """Number of %d-style conversions in `pattern`; any other % use is an InputError."""
    n = 0
    rest = _CONV.sub(lambda m: "" if m.group(1) == "%" else "", pattern)
    if "%" in rest:
        raise InputError(source, f"{pattern!r}: a '%' must start a frame-number field like %04d "
                                 "(write %% for a literal percent sign)")
    for m in _CONV.finditer(pattern):
        if m.group(1) != "%":
            n += 1
    if n > 1:
        raise InputError(source, f"{pattern!r}: use one frame-number field (like %04d), found {n}")
    return n


def has_frame_field(pattern, source: str = "--out") -> bool:
    """True if `pattern` holds a %04d-style frame-number field."""
    return _conversions(os.fspath(pattern), source) == 1


def frame_path(pattern, frame: int, source: str = "--out") -> str:
    """`pattern` with its %04d-style field replaced by `frame` (unchanged if it has none)."""
    pattern = os.fspath(pattern)
    if _conversions(pattern, source) == 0:
        return pattern.replace("%%", "%")
    return _CONV.sub(lambda m: "%" if m.group(1) == "%" else ("%" + m.group(1)) % frame, pattern)


def frame_paths(pattern, frames, source: str = "--out") -> list[str]:
    """One path per frame; several frames need a %04d-style field (else an InputError)."""
    frames = list(frames)
    if len(frames) > 1 and not has_frame_field(pattern, source):
        raise InputError(source, f"{os.fspath(pattern)!r} names one file but {len(frames)} frames are "
                                 "rendered; put a frame-number field in the name, e.g. out/frame_%04d.png")
    return [frame_path(pattern, f, source) for f in frames]


def frame_regex(pattern, source: str = "--out") -> "re.Pattern":
    """A regex matching the file names (the last path component) `pattern` gives any frame; its
    group 1 is the frame number (for a pattern without a field, the one name)."""
    name = os.path.basename(os.fspath(pattern))
    _conversions(name, source)
    out, pos = [], 0
    for m in _CONV.finditer(name):
        out.append(re.escape(name[pos:m.start()]))
        out.append("%" if m.group(1) == "%" else r"(\d+)")
        pos = m.end()
    out.append(re.escape(name[pos:]))
    return re.compile("".join(out))


def frame_of(pattern, path, source: str = "--out") -> int | None:
    """The frame whose output under `pattern` is the file `path` (compared with both resolved:
    symbolic links followed), or None when no frame's is. A pattern without a field gives every
    frame the same file: frame 0 stands for them."""
    pattern = os.fspath(pattern)
    real = os.path.realpath(os.fspath(path))
    if os.path.realpath(os.path.dirname(os.path.abspath(pattern))) != os.path.dirname(real):
        return None
    m = frame_regex(pattern, source).fullmatch(os.path.basename(real))
    if m is None:
        return None
    if not has_frame_field(pattern, source):
        return 0
    f = int(m.group(1))
    return f if os.path.basename(frame_path(pattern, f, source)) == os.path.basename(real) else None


def image_kind(path, source=None) -> str:
    """'srgb8' or 'linear_float' by extension; unknown extensions are an InputError."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    kind = _FORMATS.get(ext)
    if kind is None:
        shown = source if source is not None else os.fspath(path)
        what = f"{os.fspath(path)!r}: " if source is not None else ""
        raise InputError(shown, f"{what}unknown image format {ext or '(no extension)'!r}; "
                                f"use one of {', '.join(IMAGE_EXTENSIONS)}")
    return kind


def _nearest_existing(path: str) -> str:
    d = os.path.abspath(path)
    while not os.path.exists(d):
        parent = os.path.dirname(d)
        if parent == d:
            break
        d = parent
    return d


def check_writable_dir(directory, source, shown=None) -> None:
    """InputError unless `directory` exists as a writable directory or could be created.

    `shown` is the path the user gave (a file in `directory`), for the message.
    """
    directory = os.fspath(directory) or "."
    shown = repr(os.fspath(shown) if shown is not None else directory)
    if os.path.exists(directory) and not os.path.isdir(directory):
        what = f"{shown}: {directory!r}" if shown != repr(directory) else shown
        raise InputError(source, f"{what} exists and is not a directory")
    base = _nearest_existing(directory)
    if not os.path.isdir(base):
        raise InputError(source, f"{shown}: cannot create the directory, {base!r} is not a directory")
    if not os.access(base, os.W_OK | os.X_OK):
        raise InputError(source, f"{shown}: the directory {base!r} is not writable")
    # os.access says yes to root even on a read-only file system: try for real (and clean up)
    with signals_deferred():
        try:
            fd, probe = tempfile.mkstemp(prefix=".epr-probe-", dir=base)
        except OSError as e:
            raise InputError(source, f"{shown}: cannot write in {base!r} ({e.strerror or e})") from None
        os.close(fd)
        os.unlink(probe)


def check_writable_file(path, source) -> None:
    """InputError unless a file could be written at `path` (its directory may not exist yet)."""
    path = os.fspath(path)
    if not path or path.endswith(("/", os.sep)):
        raise InputError(source, f"{path!r} is a directory name, expected a file name")
    if os.path.isdir(path):
        raise InputError(source, f"{path!r} is a directory, expected a file name")
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise InputError(source, f"{path!r} exists and is not writable")
    check_writable_dir(os.path.dirname(path) or ".", source, path)


# --------------------------------------------------------------------------------------------
# Atomic writes
# --------------------------------------------------------------------------------------------

@contextlib.contextmanager
def signals_deferred():
    """SIGINT and SIGTERM that arrive inside the block are acted on when it ends, so a write
    and its clean-up (or its rename) are never cut in half: no temporary file left behind, no
    half-closed image encoder (libpng's "No IDATs written into file"). Only the main thread
    can hold signals; elsewhere the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got = []
    saved = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            saved[sig] = signal.signal(sig, lambda signum, frame: got.append(signum))
        except (ValueError, OSError):  # not settable here
            pass
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)
        for signum in got[:1]:
            handler = saved.get(signum)
            if callable(handler):
                handler(signum, None)
            elif handler == signal.SIG_DFL:
                if signum == signal.SIGINT:
                    raise KeyboardInterrupt
                signal.raise_signal(signum)


_TEMP = re.compile(r"\.(?P<name>.+)\.tmp-\d+(?:\.[A-Za-z0-9]+)?")


def stale_temp_files(directory, is_ours) -> list[str]:
    """The temporary files an interrupted write left in `directory` (`.<name>.tmp-<pid><ext>`)
    whose destination name satisfies `is_ours(name)`."""
    try:
        names = os.listdir(directory)
    except OSError:
        return []
    out = []
    for n in names:
        m = _TEMP.fullmatch(n)
        if m and is_ours(m.group("name")):
            out.append(os.path.join(directory, n))
    return sorted(out)


def remove_files(paths) -> int:
    """Remove each file (missing ones ignored); how many were removed."""
    n = 0
    for p in paths:
        try:
            os.unlink(p)
            n += 1
        except FileNotFoundError:
            pass
    return n


def _make_parent(path: str) -> str:
    parent = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(parent, exist_ok=True)
    except OSError as e:
        raise InputError(path, f"cannot create the directory {parent!r} ({e.strerror or e})") from None
    return parent


def _temp_name(path: str) -> str:
    parent, name = os.path.split(os.path.abspath(path))
    ext = os.path.splitext(name)[1]
    return os.path.join(parent, f".{name}.tmp-{os.getpid()}{ext}")


def _commit(tmp: str, path: str) -> None:
    try:
        os.replace(tmp, path)
    except OSError as e:
        _remove(tmp)
        raise InputError(path, f"cannot write ({e.strerror or e})") from None


def _remove(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


def write_image(path, image) -> None:
    """Write a linear float RGB(A) image (H, W, C) to `path`, format by extension, atomically."""
    import OpenImageIO as oiio

    path = os.fspath(path)
    kind = image_kind(path)
    img = np.asarray(image)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.ndim != 3 or img.shape[2] not in (1, 3, 4) or img.shape[0] < 1 or img.shape[1] < 1:
        raise InputError("image", f"expected an (H, W, 1|3|4) image, got shape {np.asarray(image).shape}")
    h, w, c = img.shape
    if kind == "srgb8":
        pixels = to_srgb8(img)
        if c == 4:  # alpha is not a color: store it linearly
            pixels[..., 3] = np.floor(np.clip(np.nan_to_num(img[..., 3].astype(np.float64)), 0, 1) * 255 + 0.5)
        spec = oiio.ImageSpec(w, h, c, oiio.UINT8)
        spec.attribute("oiio:ColorSpace", "sRGB")
        if path.lower().endswith(".png"):
            for name, value in PNG_ATTRIBUTES.items():
                spec.attribute(name, value)
    else:
        pixels = np.ascontiguousarray(img, np.float32)
        spec = oiio.ImageSpec(w, h, c, oiio.FLOAT)
        spec.attribute("oiio:ColorSpace", "lin_rec709")
    if c == 4:
        spec.alpha_channel = 3
    _make_parent(path)
    with signals_deferred():
        _write_image_file(oiio, path, spec, pixels)


def _write_image_file(oiio, path, spec, pixels) -> None:
    tmp = _temp_name(path)
    out = None
    try:
        out = oiio.ImageOutput.create(tmp)
        if out is None:
            raise InputError(path, f"cannot write this image format ({oiio.geterror() or 'no plugin'})")
        if not out.open(tmp, spec):
            raise InputError(path, f"cannot open for writing ({out.geterror() or oiio.geterror()})")
        ok = out.write_image(np.ascontiguousarray(pixels))
        err = out.geterror() if not ok else ""
        closed = out.close()
        out = None
        if not ok or not closed:
            raise InputError(path, f"writing the image failed ({err or oiio.geterror() or 'unknown error'})")
        _commit(tmp, path)
    except BaseException:
        if out is not None:
            try:
                out.close()
            except Exception:
                pass
        _remove(tmp)
        raise


def cubemap_cross_image(words) -> np.ndarray:
    """Linear float (3 res, 4 res, 3) horizontal cross of one cube map's packed texels.

    Texel colors are the stored (linear) RGB; texels nothing wrote are magenta; the unused
    cells of the cross are black.
    """
    from .cubemap import EMPTY, cross_layout, decode

    words = np.asarray(words)
    if words.ndim != 3 or words.shape[0] != 6 or words.shape[1] != words.shape[2] or words.shape[1] < 1:
        raise InputError("cubemap", f"expected a (6, res, res) cube map with res >= 1, got shape {words.shape}")
    _, rgba = decode(words)
    rgb = rgba[..., :3].astype(np.float32) / 255.0
    rgb[words == EMPTY] = EMPTY_TEXEL_COLOR
    cross = cross_layout(rgb, fill=np.nan)  # mark the unused cells, then paint them
    unused = np.isnan(cross[..., 0])
    cross[unused] = CROSS_BACKGROUND
    return cross


def write_cubemap_cross(path, words) -> None:
    """Write one cube map (6, res, res) uint64 as a horizontal cross image, atomically."""
    write_image(path, cubemap_cross_image(words))


def _json_safe(x):
    """Plain JSON values: numpy scalars/arrays to Python, non-finite floats to None."""
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_safe(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if math.isfinite(v) else None
    if x is None or isinstance(x, str):
        return x
    return str(x)


def _plain(x):
    """json.dumps' `default` for what _json_safe converts and the encoder does not know."""
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):  # float32 (float64 is a float already); non-finite: refused, the full path
        return float(x)
    return str(x)


def _dumps(data, indent) -> str:
    if indent is None:
        # the C encoder (compact output only): numpy values through _plain; a non-finite float
        # or a key the encoder refuses takes the full conversion below
        try:
            return json.dumps(data, allow_nan=False, default=_plain)
        except (ValueError, TypeError):
            pass
    return json.dumps(_json_safe(data), indent=indent, allow_nan=False)


def write_json(path, data, indent: int | None = 2) -> None:
    """Write `data` as JSON (numpy values converted, NaN/inf as null), atomically; indented
    for people to read, or compact (`indent` None: a machine's, written several times faster)."""
    path = os.fspath(path)
    text = _dumps(data, indent) + "\n"
    _make_parent(path)
    with signals_deferred():
        tmp = _temp_name(path)
        try:
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
        except OSError as e:
            _remove(tmp)
            raise InputError(path, f"cannot write ({e.strerror or e})") from None
        except BaseException:
            _remove(tmp)
            raise
        _commit(tmp, path)


class JsonFramesWriter:
    """A JSON document `{**head, "frames": [...]}` written one frame at a time (memory bounded
    however many frames), to a temporary file that `commit` moves into place; `discard` (or
    leaving a `with` block by an exception) removes it, so the destination is never half
    written."""

    def __init__(self, path, head: dict):
        self.path = os.fspath(path)
        _make_parent(self.path)
        self.tmp = _temp_name(self.path)
        self.n = 0
        with signals_deferred():
            try:
                self._f = open(self.tmp, "w", encoding="utf-8")
                body = json.dumps(_json_safe(dict(head, frames=[])), indent=2, allow_nan=False)
                # the document up to the frames array's "[": every frame goes after it
                self._f.write(body[:body.rindex("[")] + "[")
            except OSError as e:
                self.discard()
                raise InputError(self.path, f"cannot write ({e.strerror or e})") from None

    def add(self, frame_stats: dict) -> None:
        item = json.dumps(_json_safe(frame_stats), indent=2, allow_nan=False).replace("\n", "\n    ")
        try:
            self._f.write(("," if self.n else "") + "\n    " + item)
        except OSError as e:
            self.discard()
            raise InputError(self.path, f"cannot write ({e.strerror or e})") from None
        self.n += 1

    def commit(self) -> None:
        with signals_deferred():
            try:
                self._f.write(("\n  " if self.n else "") + "]\n}\n")
                self._f.flush()
                os.fsync(self._f.fileno())
                self._f.close()
            except OSError as e:
                self.discard()
                raise InputError(self.path, f"cannot write ({e.strerror or e})") from None
            _commit(self.tmp, self.path)

    def discard(self) -> None:
        f = getattr(self, "_f", None)
        if f is not None and not f.closed:
            f.close()
        _remove(self.tmp)

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if kind is not None:
            self.discard()
        return False
