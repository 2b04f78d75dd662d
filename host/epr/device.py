"""The OpenCL device layer: choose a device, report what it can do, build programs once.

`open_device()` honours `PYOPENCL_CTX` (and an explicit spec), else prefers a GPU, else PoCL.
Programs are built from the `.cl` files shipped in `epr.kernels` with `-I` pointing at them and
`-D` options from a frozen config, and cached per (device, source, options).
"""

from __future__ import annotations

import importlib.resources
import os
import time
from dataclasses import dataclass, field

import pyopencl as cl

from .errors import DeviceError, InputError


def kernel_dir() -> str:
    """Directory of the shipped kernel sources (a real path: PoCL's -I needs one)."""
    return str(importlib.resources.files("epr.kernels"))


@dataclass(frozen=True)
class Capabilities:
    """What the renderer needs to know about a device."""

    name: str
    platform: str
    kind: str  # "gpu", "cpu", "accelerator" or "other"
    int64_atomics: bool  # cl_khr_int64_base_atomics + extended (atom_min on ulong)
    global_mem_bytes: int
    max_alloc_bytes: int
    max_work_group_size: int
    compute_units: int

    def describe(self) -> str:
        return (f"{self.name} [{self.platform}, {self.kind}, {self.compute_units} CUs, "
                f"{self.global_mem_bytes / 2**30:.1f} GiB, max alloc {self.max_alloc_bytes / 2**30:.1f} GiB, "
                f"64-bit atomics {'yes' if self.int64_atomics else 'no'}]")


def _kind(dev) -> str:
    t = dev.type
    if t & cl.device_type.GPU:
        return "gpu"
    if t & cl.device_type.CPU:
        return "cpu"
    if t & cl.device_type.ACCELERATOR:
        return "accelerator"
    return "other"


def capabilities(dev) -> Capabilities:
    ext = dev.extensions.split()
    return Capabilities(
        name=dev.name.strip(), platform=dev.platform.name.strip(), kind=_kind(dev),
        int64_atomics="cl_khr_int64_base_atomics" in ext and "cl_khr_int64_extended_atomics" in ext,
        global_mem_bytes=int(dev.global_mem_size), max_alloc_bytes=int(dev.max_mem_alloc_size),
        max_work_group_size=int(dev.max_work_group_size), compute_units=int(dev.max_compute_units))


def list_devices():
    """[(spec, device)] for every device OpenCL sees; spec is 'platform:device' indices."""
    try:
        platforms = cl.get_platforms()
    except cl.Error as e:
        raise DeviceError(f"OpenCL found no platform ({e}); install pocl-binary-distribution") from None
    out = []
    for pi, p in enumerate(platforms):
        try:
            devs = p.get_devices()
        except cl.Error:
            continue
        for di, d in enumerate(devs):
            out.append((f"{pi}:{di}", d))
    return out


def _pick(spec: str | None):
    devices = list_devices()
    if not devices:
        raise DeviceError("OpenCL sees no device; install pocl-binary-distribution (pip) for a CPU device")
    spec = spec if spec is not None else os.environ.get("PYOPENCL_CTX")
    if spec not in (None, ""):
        for s, d in devices:
            if s == spec or (":" not in spec and s.split(":")[0] == spec and s.endswith(":0")):
                return d
        # a substring of the device or platform name also selects (e.g. "pthread", "NVIDIA")
        for s, d in devices:
            if spec.lower() in d.name.lower() or spec.lower() in d.platform.name.lower():
                return d
        names = ", ".join(f"{s} ({d.name.strip()})" for s, d in devices)
        raise InputError("--device" if os.environ.get("PYOPENCL_CTX") != spec else "PYOPENCL_CTX",
                         f"no OpenCL device matches {spec!r}; available: {names}")
    for _, d in devices:
        if d.type & cl.device_type.GPU:
            return d
    for _, d in devices:
        if "portable computing language" in d.platform.name.lower() or "pocl" in d.platform.name.lower():
            return d
    return devices[0][1]


@dataclass
class Device:
    """A context and queue on one device, its capabilities, and its program cache."""

    ctx: cl.Context
    queue: cl.CommandQueue
    caps: Capabilities
    _programs: dict = field(default_factory=dict)
    builds: int = 0  # programs actually compiled (cache misses), for tests and stats
    _placeholder: object = None

    def placeholder(self) -> cl.Buffer:
        """A small buffer for a kernel's buffer argument that the launch leaves unused (a flag or
        an empty frame says so): OpenCL wants a buffer there all the same."""
        if self._placeholder is None:
            self._placeholder = cl.Buffer(self.ctx, cl.mem_flags.READ_ONLY, 16)
        return self._placeholder

    @property
    def device(self):
        return self.ctx.devices[0]

    @property
    def default_work_group(self) -> int:
        """The work-group size a config's work_group=None means here: 64 on CPU devices (PoCL's
        own choice of one large group per launch balanced the two cores poorly: frames 15-20%
        slower, see bench/RESULTS.md), 0 (the driver's choice) elsewhere."""
        return min(64, self.caps.max_work_group_size) if self.caps.kind == "cpu" else 0

    @property
    def default_raster_lanes(self) -> int:
        """Triangles per rasterizer work item that raster_lanes=None means here: 8 on CPU devices
        (their cull in float8 lanes; see bench/RESULTS.md), 1 elsewhere."""
        return 8 if self.caps.kind == "cpu" else 1

    @property
    def default_direct_centers(self) -> int:
        """The box size up to which EPR's count writes a (triangle, map) pair itself that
        direct_centers=None means here: every pair it can (DIRECT_ALL) on CPU devices, where a work
        item walking a large triangle's texel centers in float8 rows costs less than making,
        storing and splatting its points (whole cube maps about 2x faster, adaptive ones the same;
        see bench/RESULTS.md); 64 elsewhere (a GPU balances the points over its threads; untested
        there)."""
        from .config import DIRECT_ALL, DIRECT_SMALL
        return DIRECT_ALL if self.caps.kind == "cpu" else DIRECT_SMALL

    @property
    def default_splat_lanes(self) -> int:
        """The point splats' points per work item (vector lanes) that splat_lanes=None means here: 8
        on CPU devices (the float8 runs are faster on PoCL, see bench/RESULTS.md), 1 elsewhere (a
        GPU already runs one point per thread; untested there with 8)."""
        return 8 if self.caps.kind == "cpu" else 1

    def program(self, filename: str, options: tuple[str, ...] = ()) -> cl.Program:
        """Build `kernels/<filename>` with `-I kernels` and `options`; cached per (device, options)."""
        key = (filename, tuple(options))
        prog = self._programs.get(key)
        if prog is not None:
            return prog
        kdir = kernel_dir()
        path = os.path.join(kdir, filename)
        try:
            with open(path, encoding="utf-8") as f:
                source = f.read()
        except OSError as e:
            raise DeviceError(f"kernel source {path} cannot be read: {e.strerror}") from None
        opts = [f"-I{kdir}", *options]
        t0 = time.perf_counter()
        try:
            prog = cl.Program(self.ctx, source).build(options=opts)
        except cl.Error as e:
            log = _build_log(e)
            raise DeviceError(f"building kernels/{filename} for {self.caps.name} failed "
                              f"(options: {' '.join(options) or 'none'}):\n{log}") from None
        self.build_seconds = time.perf_counter() - t0
        self.builds += 1
        self._programs[key] = prog
        return prog

    def launch(self, kernel, n_items, *args, local_size: int | None = None, wait_for=None):
        """Enqueue `kernel` over n_items work items (an int, or (w, h) for 2-D), rounded up to
        whole work groups of `local_size` (None or 0: the driver chooses; 64 rounds the 1-D size).
        Kernels guard their own bounds. OpenCL failures become DeviceErrors naming the kernel."""
        if isinstance(n_items, tuple):
            ls = (local_size, 1) if local_size else None
            gs = tuple(_round_up(int(x), (local_size or 1) if i == 0 else 1) for i, x in enumerate(n_items))
        else:
            ls = (local_size,) if local_size else None
            gs = (_round_up(int(n_items), local_size or 64),)
        try:
            return kernel(self.queue, gs, ls, *args, wait_for=wait_for)
        except cl.Error as e:
            raise DeviceError(f"kernel {kernel.function_name} failed on {self.caps.name}: {_status(e)}") from None

    def kernel(self, filename: str, name: str, options: tuple[str, ...] = ()):
        key = ("kernel", filename, tuple(options), name)
        k = self._programs.get(key)
        if k is None:
            k = self._programs[key] = getattr(self.program(filename, options), name)
        return k


class Uploads:
    """Small per-frame tables copied to the device, each kept in a buffer reused while it fits."""

    def __init__(self, device: "Device"):
        self.device = device
        self._bufs: dict = {}

    def __call__(self, name: str, host) -> cl.Buffer:
        import numpy as np
        host = np.ascontiguousarray(host)
        buf = self._bufs.get(name)
        if buf is None or buf.size < host.nbytes:
            buf = self._bufs[name] = cl.Buffer(self.device.ctx, cl.mem_flags.READ_ONLY, max(host.nbytes, 16))
        cl.enqueue_copy(self.device.queue, buf, host)
        return buf


def _round_up(n: int, m: int) -> int:
    return max(m, (n + m - 1) // m * m)


_STATUS_ADVICE = {
    "OUT_OF_RESOURCES": "the device ran out of resources (try a smaller --cube-res, image or --memory-budget)",
    "MEM_OBJECT_ALLOCATION_FAILURE": "a buffer could not be allocated (lower --memory-budget or the resolutions)",
    "OUT_OF_HOST_MEMORY": "the host ran out of memory",
    "DEVICE_NOT_AVAILABLE": "the device is no longer available (lost or reset)",
    "INVALID_WORK_GROUP_SIZE": "the work-group size does not suit this kernel on this device",
}


def _status(err) -> str:
    """The OpenCL status by name, with what it usually means."""
    code = getattr(err, "code", None)
    name = None
    if code is not None:
        for attr in dir(cl.status_code):
            if not attr.startswith("_") and getattr(cl.status_code, attr) == code:
                name = attr
                break
    name = name or str(err)
    return f"{name}: {_STATUS_ADVICE[name]}" if name in _STATUS_ADVICE else name


def _build_log(err) -> str:
    # pyopencl puts the compiler output in the exception text; keep it whole (it is the point)
    text = str(err)
    return text.strip() or repr(err)


def open_device(spec: str | None = None, ctx: cl.Context | None = None) -> Device:
    """A Device on `ctx`, or on the device `spec` / PYOPENCL_CTX names, else GPU, else PoCL."""
    if ctx is None:
        dev = _pick(spec)
        try:
            ctx = cl.Context([dev])
        except cl.Error as e:
            raise DeviceError(f"cannot create an OpenCL context on {dev.name.strip()}: {e}") from None
    dev = ctx.devices[0]
    queue = cl.CommandQueue(ctx, properties=cl.command_queue_properties.PROFILING_ENABLE)
    return Device(ctx=ctx, queue=queue, caps=capabilities(dev))


_shared: dict = {}


def default_device(spec: str | None = None) -> Device:
    """One Device per spec per process, so programs are built once for every Renderer."""
    key = spec if spec is not None else os.environ.get("PYOPENCL_CTX", "")
    d = _shared.get(key)
    if d is None:
        d = _shared[key] = open_device(spec)
    return d


def event_ms(events) -> float:
    """Sum of the device execution times of profiling events, in milliseconds."""
    total = 0
    for ev in events:
        try:
            ev.wait()
            total += ev.profile.end - ev.profile.start
        except cl.Error as e:
            cmd = getattr(ev, "command_type", "?")
            raise DeviceError(f"an OpenCL command (type {cmd}) failed on the device: {_status(e)}") from None
    return total * 1e-6


def span_ms(first, last) -> float:
    """Device milliseconds from the end of `first` (a marker) to the end of `last`, on an
    in-order queue: the time of everything enqueued between them."""
    try:
        last.wait()
        return max(0, last.profile.end - first.profile.end) * 1e-6
    except cl.Error as e:
        raise DeviceError(f"an OpenCL command failed on the device: {_status(e)}") from None
