"""Cube maps and sequences in the files engines and players load: KTX2, OpenEXR, MP4.

KTX2 (Khronos KTX 2.0 specification, version 2.0): one cube map per file, faceCount 6, one mip
level, no supercompression, faces +X, -X, +Y, -Y, +Z, -Z, each face's rows from t = 0 with
orientation `rd` — the spec's cube map coordinate system is the OpenGL/Vulkan cube sampler's, so
epr's faces (already in the GL convention) go in unchanged. A mirror's map is two files:
colour as VK_FORMAT_R8G8B8A8_UNORM (linear, as epr stores it; alpha 255 where written, 0 where
empty) and distance as VK_FORMAT_R32_SFLOAT (scene units from the cube's center; +inf where
empty). Khronos' `pyktx` does not install from pip (its source package needs a prebuilt libktx
and LIBKTX_VERSION), so the writer here is epr's own, from the specification; the tests parse
its output field by field against the specification and, where pyktx is importable, read it
back with pyktx too.

OpenEXR: one file per mirror, an OpenEXR cube-face environment map (envmap = cube: the six
faces stacked vertically in the order +X, -X, +Y, -Y, +Z, -Z, each oriented as OpenEXR's
`Imf::CubeMap` has it), channels R, G, B, A (linear float) and `distance` (float32, +inf where
empty). OpenEXR's faces are the mirror images of GL's (its cube is right-handed): columns
reversed on the X and Z faces, rows on the Y faces. Texel centers stay where epr put them (at
(i + 0.5) / res, GL's), which OpenEXR's own helpers place half a texel differently (they run
from edge center to edge center).

Video: `VideoWriter` streams frames to an MP4 (H.264, yuv420p) through PyAV as they come; it
holds one frame at a time. Frames are sRGB-encoded 8-bit like the PNGs; an odd width or height
is padded by one replicated column or row (yuv420p needs even sizes).
"""

from __future__ import annotations

import os
import struct

import numpy as np

from .cubemap import decode
from .errors import InputError

# ---- KTX 2.0 -------------------------------------------------------------------------------

KTX2_IDENTIFIER = bytes([0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A])
VK_FORMAT_R8G8B8A8_UNORM = 37
VK_FORMAT_R32_SFLOAT = 100
# Khronos Data Format Specification enumerants used in the descriptor block
KHR_DF_MODEL_RGBSDA = 1
KHR_DF_PRIMARIES_BT709 = 1
KHR_DF_TRANSFER_LINEAR = 1
KHR_DF_CHANNEL_R, KHR_DF_CHANNEL_G, KHR_DF_CHANNEL_B, KHR_DF_CHANNEL_A = 0, 1, 2, 15
KHR_DF_SAMPLE_DATATYPE_SIGNED = 0x40
KHR_DF_SAMPLE_DATATYPE_FLOAT = 0x80
WRITER = "epr 0.1.0"

# per format: (vkFormat, typeSize, bytes a texel, samples (channel | qualifiers, bit offset,
# bit length, lower, upper))
_F32_ONE, _F32_MINUS_ONE = 0x3F800000, 0xBF800000  # sampleUpper/Lower of a float channel: 1.0, -1.0
_KTX_FORMATS = {
    "rgba8": (VK_FORMAT_R8G8B8A8_UNORM, 1, 4,
              [(KHR_DF_CHANNEL_R, 0, 8, 0, 255), (KHR_DF_CHANNEL_G, 8, 8, 0, 255),
               (KHR_DF_CHANNEL_B, 16, 8, 0, 255), (KHR_DF_CHANNEL_A, 24, 8, 0, 255)]),
    "r32f": (VK_FORMAT_R32_SFLOAT, 4, 4,
             [(KHR_DF_CHANNEL_R | KHR_DF_SAMPLE_DATATYPE_FLOAT | KHR_DF_SAMPLE_DATATYPE_SIGNED, 0, 32,
               _F32_MINUS_ONE, _F32_ONE)]),
}


def _dfd(fmt: str) -> bytes:
    """The Data Format Descriptor: dfdTotalSize and one basic descriptor block."""
    _, _, texel_bytes, samples = _KTX_FORMATS[fmt]
    block_size = 24 + 16 * len(samples)
    words = [
        0,                                  # vendorId 0 (17 bits) | descriptorType 0 (15 bits)
        2 | (block_size << 16),             # versionNumber 2 | descriptorBlockSize
        KHR_DF_MODEL_RGBSDA | (KHR_DF_PRIMARIES_BT709 << 8) | (KHR_DF_TRANSFER_LINEAR << 16),  # flags 0: straight alpha
        0,                                  # texelBlockDimension0..3 = 0 (one texel)
        texel_bytes,                        # bytesPlane0; planes 1..3 empty
        0,                                  # bytesPlane4..7
    ]
    for channel, offset, length, lower, upper in samples:
        words += [offset | ((length - 1) << 16) | (channel << 24), 0, lower, upper]  # samplePosition 0
    body = struct.pack(f"<{len(words)}I", *words)
    return struct.pack("<I", 4 + len(body)) + body


def _kvd(pairs) -> bytes:
    """Key/value data, sorted by key, each pair padded to 4 bytes."""
    out = b""
    for key, value in sorted(pairs.items()):
        kv = key.encode("utf-8") + b"\0" + value.encode("utf-8") + b"\0"
        out += struct.pack("<I", len(kv)) + kv + b"\0" * (-len(kv) % 4)
    return out


def ktx2_cubemap(faces, fmt: str) -> bytes:
    """The bytes of a KTX2 cube map file. faces: (6, res, res, 4) uint8 for "rgba8", (6, res,
    res) float32 for "r32f"; GL face order and orientation (rows from t = 0)."""
    if fmt not in _KTX_FORMATS:
        raise InputError("format", f"expected one of {', '.join(_KTX_FORMATS)}, got {fmt!r}")
    vk, type_size, texel_bytes, _ = _KTX_FORMATS[fmt]
    a = np.ascontiguousarray(faces, np.uint8 if fmt == "rgba8" else "<f4")
    want = (6, a.shape[1], a.shape[1]) + ((4,) if fmt == "rgba8" else ())
    if a.shape != want or a.shape[1] < 1:
        raise InputError("faces", f"expected shape (6, res, res{', 4' if fmt == 'rgba8' else ''}), got {a.shape}")
    res = a.shape[1]
    dfd = _dfd(fmt)
    kvd = _kvd({"KTXorientation": "rd", "KTXwriter": WRITER})
    header_len = 12 + 9 * 4 + 4 * 4 + 2 * 8 + 3 * 8  # identifier, header, index, one level
    dfd_off = header_len
    kvd_off = dfd_off + len(dfd)
    data_off = kvd_off + len(kvd)
    align = int(np.lcm(texel_bytes, 4))
    pad = -data_off % align  # mipPadding
    data_off += pad
    data = a.tobytes()
    head = KTX2_IDENTIFIER + struct.pack(
        "<9I", vk, type_size, res, res, 0, 0, 6, 1, 0)  # depth 0, layers 0, 6 faces, 1 level, no supercompression
    head += struct.pack("<4I2Q", dfd_off, len(dfd), kvd_off, len(kvd), 0, 0)
    head += struct.pack("<3Q", data_off, len(data), len(data))
    assert len(head) == header_len
    return head + dfd + kvd + b"\0" * pad + data


def cube_planes(words):
    """(distance (6, res, res) float32, +inf where empty; rgba (6, res, res, 4) uint8, alpha 255
    where written and 0 (all zero) where empty) of one cube map's packed words."""
    w = np.asarray(words)
    if w.dtype != np.uint64 or w.ndim != 3 or w.shape[0] != 6 or w.shape[1] != w.shape[2] or w.shape[1] < 1:
        raise InputError("cubemap", f"expected (6, res, res) uint64 packed texels, got {w.dtype} {w.shape}")
    dist, rgba = decode(w)
    rgba = rgba.copy()
    written = np.isfinite(dist)
    rgba[..., 3] = np.where(written, 255, 0)
    return dist.astype(np.float32), rgba


def write_cubemap_ktx2(base, words) -> list[str]:
    """One cube map as `<base>_color.ktx2` (RGBA8 UNORM, linear) and `<base>_distance.ktx2` (R32
    float); returns the two paths."""
    dist, rgba = cube_planes(words)
    base = os.fspath(base)
    paths = [base + "_color.ktx2", base + "_distance.ktx2"]
    _write_bytes(paths[0], ktx2_cubemap(rgba, "rgba8"))
    _write_bytes(paths[1], ktx2_cubemap(dist, "r32f"))
    return paths


# ---- OpenEXR -------------------------------------------------------------------------------

def gl_to_exr_faces(faces):
    """(6, res, res, ...) faces in the GL convention -> OpenEXR's Imf::CubeMap orientation."""
    f = np.asarray(faces)
    out = np.empty_like(f)
    for k in range(6):
        out[k] = f[k][::-1] if k in (2, 3) else f[k][:, ::-1]  # Y faces: rows; X, Z faces: columns
    return out


def exr_cube_strip(words) -> np.ndarray:
    """(6 res, res, 5) float32: R, G, B, A, distance of a cube map in OpenEXR's cube-face layout."""
    dist, rgba = cube_planes(words)
    px = np.concatenate([rgba.astype(np.float32) / np.float32(255.0), dist[..., None]], axis=-1)
    res = px.shape[1]
    return gl_to_exr_faces(px).reshape(6 * res, res, 5)


def write_cubemap_exr(path, words) -> str:
    """One cube map as an OpenEXR cube-face environment map (R, G, B, A, distance)."""
    import OpenImageIO as oiio

    path = os.fspath(path)
    if not path.lower().endswith(".exr"):
        raise InputError(path, "expected a .exr path")
    strip = exr_cube_strip(words)
    h, w, c = strip.shape
    spec = oiio.ImageSpec(w, h, c, "float")
    spec.channelnames = ("R", "G", "B", "A", "distance")
    spec.attribute("textureformat", "CubeFace Environment")  # OpenEXR envmap = cube
    spec.attribute("compression", "zip")
    spec.attribute("Software", WRITER)

    def write(tmp):
        out = oiio.ImageOutput.create(tmp)
        if out is None or not out.open(tmp, spec) or not out.write_image(strip) or not out.close():
            raise InputError(path, f"cannot write ({oiio.geterror() or 'OpenImageIO failed'})")
    _atomic(path, write)
    return path


def export_cubemaps(frame, directory, formats=("ktx2", "exr")) -> list[str]:
    """Every cube map of a rendered `frame` (one with `Frame.cubemaps` read, or read now from
    its device buffers) into `directory`, named `cube_<frame>_<slot>_<object>`; the paths."""
    formats = tuple(formats)
    bad = [f for f in formats if f not in ("ktx2", "exr", "cross")]
    if bad:
        raise InputError("formats", f"expected some of ktx2, exr, cross, got {', '.join(map(repr, bad))}")
    cubes = frame.cubemaps
    slots = frame.device_cubemaps.slots if frame.device_cubemaps is not None else None
    if not cubes and slots:
        cubes = frame.device_cubemaps.read_all()
    names = [s.name for s in slots] if slots else [f"reflector{k}" for k in range(len(cubes))]
    os.makedirs(directory, exist_ok=True)
    written = []
    for k, (words, name) in enumerate(zip(cubes, names)):
        if words.shape[-1] == 0:
            continue  # no cube map this frame
        base = os.path.join(os.fspath(directory), f"cube_{frame.index:04d}_{k}_{_safe(name)}")
        if "ktx2" in formats:
            written += write_cubemap_ktx2(base, words)
        if "exr" in formats:
            written.append(write_cubemap_exr(base + ".exr", words))
        if "cross" in formats:
            from . import output
            output.write_cubemap_cross(base + "_cross.png", words)
            written.append(base + "_cross.png")
    return written


# ---- video ---------------------------------------------------------------------------------

VIDEO_EXTENSIONS = (".mp4", ".mov", ".mkv")


class VideoWriter:
    """Frames streamed to a video file as they are rendered (PyAV, H.264 in yuv420p).

    `write(image)` takes a linear float (H, W, 3) image (every frame the same size); `close()`
    flushes the encoder and moves the file into place (written under a temporary name, so an
    interrupted sequence leaves no truncated video). Use as a context manager."""

    def __init__(self, path, fps: float = 24.0, crf: int = 18):
        try:
            import av
        except ImportError:
            raise InputError(os.fspath(path), "writing video needs PyAV: pip install 'epr[video]'") from None
        self.path = os.fspath(path)
        if os.path.splitext(self.path)[1].lower() not in VIDEO_EXTENSIONS:
            raise InputError(self.path, f"expected a video file name ({', '.join(VIDEO_EXTENSIONS)})")
        if not (isinstance(fps, (int, float)) and not isinstance(fps, bool) and 0 < fps <= 1000):
            raise InputError("fps", f"expected a frame rate in (0, 1000], got {fps!r}")
        self._av = av
        self.fps = fps
        self.crf = int(crf)
        self.frames = 0
        self.size = None  # (W, H) of the first frame
        parent = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(parent, exist_ok=True)
        name = os.path.basename(self.path)
        self._tmp = os.path.join(parent, f".{name}.tmp-{os.getpid()}{os.path.splitext(name)[1]}")
        self._container = av.open(self._tmp, "w")
        self._stream = None

    def write(self, image) -> None:
        from fractions import Fraction

        from .output import to_srgb8

        img = np.asarray(image)
        if img.ndim != 3 or img.shape[2] not in (3, 4) or img.shape[0] < 1 or img.shape[1] < 1:
            raise InputError("image", f"expected an (H, W, 3) image, got shape {img.shape}")
        h, w = img.shape[:2]
        if self.size is None:
            self.size = (w, h)
            self._stream = self._container.add_stream("libx264", rate=Fraction(self.fps).limit_denominator(1001))
            self._stream.width, self._stream.height = w + w % 2, h + h % 2
            self._stream.pix_fmt = "yuv420p"
            self._stream.options = {"crf": str(self.crf)}
        elif (w, h) != self.size:
            raise InputError("image", f"every frame of a video has the size of the first, {self.size[0]}x"
                                      f"{self.size[1]}; got {w}x{h}")
        px = to_srgb8(img[:, :, :3])
        if w % 2 or h % 2:
            px = np.pad(px, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(px), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> str:
        if self._container is None:
            return self.path
        try:
            if self._stream is not None:
                for packet in self._stream.encode():
                    self._container.mux(packet)
            self._container.close()
        except Exception:
            self.abort()
            raise
        self._container = None
        if self.frames == 0:
            if os.path.exists(self._tmp):  # PyAV leaves no file when nothing was muxed
                os.unlink(self._tmp)
            raise InputError(self.path, "no frames were written")
        os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the file (nothing is moved into place)."""
        if self._container is not None:
            try:
                self._container.close()
            except Exception:  # noqa: BLE001 - already failing; the file is removed below
                pass
            self._container = None
        if os.path.exists(self._tmp):
            os.unlink(self._tmp)

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if kind is None:
            self.close()
        else:
            self.abort()
        return False


def is_video_path(path) -> bool:
    return os.path.splitext(os.fspath(path))[1].lower() in VIDEO_EXTENSIONS


def check_video_out(path, *, cluster: bool = False, resume: bool = False) -> None:
    """`epr render --out anim.mp4`'s checks, before anything is rendered (InputError naming --out)."""
    from . import output

    path = os.fspath(path)
    if output.has_frame_field(path, "--out"):
        raise InputError("--out", f"{path!r}: a video holds every frame in one file; drop the frame-number field")
    if cluster:
        raise InputError("--out", f"{path!r}: a video is written by one process; with --cluster write numbered "
                                  "images (--out out/f_%04d.png)")
    if resume:
        raise InputError("--resume", f"a video ({path!r}) is written whole or not at all: it cannot be resumed")
    if os.path.isdir(path):
        raise InputError("--out", f"{path!r} is a directory, expected a video file name")
    try:
        import av  # noqa: F401
    except ImportError:
        raise InputError("--out", f"{path!r}: writing a video needs PyAV: pip install 'epr[video]'") from None
    output.check_writable_file(path, "--out")


# ---- files ---------------------------------------------------------------------------------

def _safe(name) -> str:
    import re
    return re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._") or "reflector"


def _atomic(path, write) -> None:
    """write(tmp) then rename over `path`; a failure leaves no temporary file."""
    parent = os.path.dirname(os.path.abspath(path))
    os.makedirs(parent, exist_ok=True)
    name = os.path.basename(path)
    tmp = os.path.join(parent, f".{name}.tmp-{os.getpid()}{os.path.splitext(name)[1]}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _write_bytes(path, data: bytes) -> None:
    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(data)
    _atomic(path, write)
