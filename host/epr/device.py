"""The OpenCL device layer: choose a device, report what it can do, build programs once.

`open_device()` honours `PYOPENCL_CTX` (and an explicit spec), else prefers a GPU, else PoCL;
simulators and emulators (Oclgrind, Intel's FPGA emulator) are taken only when named.
Programs are built from the `.cl` files shipped in `epr.kernels` with `-I` pointing at them and
`-D` options from the kernel plan (epr.plan), and cached per (device, source, options).

Portability: at set-up a Device test-builds and runs a few tiny probe programs (see `Features`)
and adds `-D` options that take the portable path for whatever the compiler lacks (a clang
builtin, OpenCL C 2.0's `ctz`), so every build works with the default settings on PoCL, Intel's
CPU runtime and Oclgrind. Vendor strings decide nothing there; only what builds and runs does.
"""

from __future__ import annotations

import importlib.resources
import logging
import os
import time
import warnings
from dataclasses import dataclass, field

import pyopencl as cl

from . import kernelargs, structs
from .errors import DeviceError, InputError
from .plan import capability_options

log = logging.getLogger(__name__)


def kernel_dir() -> str:
    """Directory of the shipped kernel sources (a real path: PoCL's -I needs one)."""
    return str(importlib.resources.files("epr.kernels"))


@dataclass(frozen=True)
class Capabilities:
    """What the renderer needs to know about a device."""

    name: str
    platform: str
    kind: str  # "gpu", "cpu", "accelerator", "simulator" (Oclgrind, an FPGA emulator) or "other"
    int64_atomics: bool  # cl_khr_int64_base_atomics + extended (atom_min on ulong)
    global_mem_bytes: int
    max_alloc_bytes: int
    max_work_group_size: int
    compute_units: int
    driver: str = ""      # driver version string (what the probe cache is keyed on, with the names)
    opencl_c: str = ""    # the device's OpenCL C version string, e.g. "OpenCL C 1.2 PoCL"
    vendor: str = ""      # the device's vendor string (the measured tuning's cache is keyed on it too)

    @property
    def simulator(self) -> bool:
        """A simulator or emulator: correct but slow, never chosen unless named."""
        return self.kind == "simulator"

    def describe(self) -> str:
        return (f"{self.name} [{self.platform}, {self.kind}, {self.compute_units} CUs, "
                f"{self.global_mem_bytes / 2**30:.1f} GiB, max alloc {self.max_alloc_bytes / 2**30:.1f} GiB, "
                f"64-bit atomics {'yes' if self.int64_atomics else 'no'}]")


# Platform or device names of simulators and emulators (they may claim to be GPUs: Oclgrind
# reports every device type bit at once).
_SIMULATOR_NAMES = ("oclgrind", "emulat")


def _is_simulator(dev) -> bool:
    text = f"{dev.name} {dev.platform.name}".lower()
    if any(n in text for n in _SIMULATOR_NAMES):
        return True
    t = dev.type
    return bool(t & cl.device_type.GPU and t & cl.device_type.CPU)  # no real device is both


def _kind(dev) -> str:
    if _is_simulator(dev):
        return "simulator"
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
        max_work_group_size=int(dev.max_work_group_size), compute_units=int(dev.max_compute_units),
        driver=str(dev.driver_version).strip(), opencl_c=str(dev.opencl_c_version).strip(),
        vendor=str(dev.vendor).strip())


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
    # automatic choice: never a simulator or emulator (they are taken when named, above)
    real = [d for _, d in devices if not _is_simulator(d)]
    for d in real:
        if d.type & cl.device_type.GPU:
            return d
    for d in real:
        if "portable computing language" in d.platform.name.lower() or "pocl" in d.platform.name.lower():
            return d
    if real:
        return real[0]
    names = ", ".join(f"{s} ({d.name.strip()})" for s, d in devices)
    raise DeviceError(f"OpenCL sees only simulators or emulators ({names}); name one with --device or "
                      "PYOPENCL_CTX to use it, or install pocl-binary-distribution (pip) for a CPU device")


# ---- portability probes ---------------------------------------------------------------------

# Each probe is a tiny program that uses one feature the kernels can do without; it counts as
# present only if it builds, its kernel is created and it computes the right numbers (Oclgrind
# builds clang's __builtin_sqrtf and fails only when creating the kernel; it "runs" an unsupported
# 64-bit compare-and-swap as a no-op).
_PROBE_IDENTITY = """
kernel void epr_probe(global uint *o)
{
#ifdef __clang__
    o[0] = 1u; o[1] = __clang_major__;
#else
    o[0] = 0u; o[1] = 0u;
#endif
    o[2] = __OPENCL_C_VERSION__;
}
"""
# clang's math builtins, as epr.h's inline math spells fabs, fmin, fmax, floor, ceil, rint, sqrt
_PROBE_CLANG_MATH = """
#ifndef __clang__
#error not clang
#endif
kernel void epr_probe(global float *o)
{
    float x = o[0]; /* 2.25 */
    o[1] = __builtin_sqrtf(x); o[2] = __builtin_fabsf(-x); o[3] = __builtin_fminf(x, 1.0f);
    o[4] = __builtin_fmaxf(x, 3.0f); o[5] = __builtin_floorf(x); o[6] = __builtin_ceilf(x);
    o[7] = __builtin_rintf(x + 0.25f);
}
"""
_PROBE_CLANG_MATH_WANT = (2.25, 1.5, 2.25, 1.0, 3.0, 2.0, 3.0, 2.0)
# clang's vector conversion, as the float8 lanes use it
_PROBE_CLANG_VECTORS = """
#ifndef __clang__
#error not clang
#endif
kernel void epr_probe(global float *o)
{
    int8 i = __builtin_convertvector(vload8(0, o), int8) + (int8)(1, 2, 3, 4, 5, 6, 7, 8);
    vstore8(__builtin_convertvector(i, float8), 0, o);
}
"""
# always_inline of a helper returning a struct (the kernels' helpers return points and frames
# so): inlining it adds llvm.experimental.noalias.scope.decl, which Oclgrind cannot load unoptimized
_PROBE_ALWAYS_INLINE = """
typedef struct { float4 a, b, c, d; uint n, m, k, l; } probe_t;
inline __attribute__((always_inline)) probe_t probe_make(const probe_t *t, uint x)
{
    probe_t r = *t;
    r.n += x; r.m = t->n;
    return r;
}
kernel void epr_probe(global uint *u)
{
    probe_t s;
    s.a = s.b = s.c = s.d = (float4)(0.0f); s.n = u[0]; s.m = u[1]; s.k = s.l = 0u;
    probe_t r = probe_make(&s, u[1]);
    u[2] = r.n + r.m;
}
"""
# clang's 64-bit compare-and-swap builtin, as the texel writes' CAS loop uses it
_PROBE_CLANG_CAS = """
#ifndef __clang__
#error not clang
#endif
#pragma OPENCL EXTENSION cl_khr_int64_base_atomics : enable
kernel void epr_probe(global ulong *u)
{
    u[1] = __sync_val_compare_and_swap((volatile global ulong *)u, 7UL, 5UL);
}
"""
# optimized code that the runtime can load: LLVM's optimizer turns this saturating subtraction
# into llvm.usub.sat and inlining a struct passed by value into llvm.experimental.noalias.scope.decl,
# intrinsics Oclgrind's interpreter lacks; where it fails, the kernels build with -cl-opt-disable
_PROBE_OPTIMIZED = """
typedef struct { float4 a; uint n, m; } probe_t;
inline uint probe_left(probe_t s, uint x) { return s.n > x ? s.n - x : 0u; }
kernel void epr_probe(global uint *u)
{
    probe_t s;
    s.a = (float4)(0.0f); s.n = u[0]; s.m = 1u;
    uint r = 0u;
    for (uint i = 0u; i < u[1]; ++i)
        r += probe_left(s, i);
    u[2] = r;
}
"""
# OpenCL C 2.0's ctz, without asking for 2.0 (PoCL has it at 1.2, Intel's runtime does not)
_PROBE_CTZ = """
kernel void epr_probe(global uint *u) { u[1] = ctz(u[0]); }
"""
# Intel's per-kernel vector length (1: one work item at a time), where the device declares it
_PROBE_VEC_LEN_HINT = """
kernel __attribute__((intel_vec_len_hint(1))) void epr_probe(global uint *u) { u[get_global_id(0)] += 1u; }
"""


@dataclass(frozen=True)
class Features:
    """What this device's OpenCL C compiler accepts, found by test-building and running probes.
    Each field is a -D option of every build (`epr.plan.capability_options`); epr.h takes the
    portable path for a 0 (the OpenCL builtins for clang's, a popcount for ctz)."""

    compiler: str       # "clang N" (from __clang_major__) or "unknown"
    opencl_c: int       # __OPENCL_C_VERSION__ with no -cl-std (120 = OpenCL C 1.2)
    clang_math: bool    # __builtin_sqrtf/fabsf/fminf/fmaxf/floorf/ceilf/rintf build, load and compute
    clang_vectors: bool  # __builtin_convertvector
    clang_cas: bool     # __sync_val_compare_and_swap on a global ulong (64-bit atomics devices only)
    ctz: bool           # ctz() with the default OpenCL C version
    optimized: bool = True  # optimized builds load and run (else every build adds -cl-opt-disable)
    always_inline: bool = True  # __attribute__((always_inline)) on helpers returning structs
    # __attribute__((intel_vec_len_hint(1))): the compiler vectorizes across work items unless told
    # not to (the device declares cl_intel_vec_len_hint, and a kernel with it builds and runs)
    vec_len_hint: bool = False

    def describe(self) -> str:
        missing = [n for n in ("clang_math", "clang_vectors", "clang_cas", "ctz", "optimized", "always_inline")
                   if not getattr(self, n)]
        return (f"{self.compiler}, OpenCL C {self.opencl_c // 100}.{self.opencl_c % 100 // 10}; portable path for "
                f"{', '.join(missing) if missing else 'nothing'}"
                f"{'; vectorizes across work items (diverging kernels opt out)' if self.vec_len_hint else ''}")


class _StderrCapture:
    """Collects what the OpenCL runtime itself writes to file descriptor 2 meanwhile (Oclgrind
    prints its kernel-creation failures there rather than in a build log)."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled

    def __enter__(self):
        import tempfile
        self.text = ""
        self._file = None
        if not self.enabled:
            return self
        try:
            import sys
            sys.stderr.flush()
            self._file = tempfile.TemporaryFile(mode="w+b")
            self._saved = os.dup(2)
            os.dup2(self._file.fileno(), 2)
        except (OSError, ValueError):
            self._file = None
        return self

    def __exit__(self, *exc):
        if self._file is not None:
            os.dup2(self._saved, 2)
            os.close(self._saved)
            self._file.seek(0)
            self.text = self._file.read().decode("utf-8", "replace")
            self._file.close()
        return False


def _run_probe(ctx, queue, source: str, host, options=()):
    """`host` after one work item of the probe's epr_probe(global T *) ran on it, or None when the
    probe does not build, load or run. The runtime's own output meanwhile goes to the debug log."""
    import numpy as np
    host = np.array(host)
    with _StderrCapture() as cap, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            prog = cl.Program(ctx, source).build(options=list(options))
            kern = cl.Kernel(prog, "epr_probe")
            buf = cl.Buffer(ctx, cl.mem_flags.READ_WRITE | cl.mem_flags.COPY_HOST_PTR, hostbuf=host)
            kern(queue, (1,), None, buf)
            cl.enqueue_copy(queue, host, buf)
            queue.finish()
            result = host
        except (cl.Error, AttributeError, RuntimeError):
            result = None
    if cap.text.strip():
        log.debug("probe output on %s: %s", ctx.devices[0].name.strip(), cap.text.strip())
    return result


_features: dict = {}


def probe_features(ctx, queue, caps: Capabilities) -> Features:
    """The Features of ctx's device: probed once per (platform, device, driver) per process."""
    import numpy as np
    key = (caps.platform, caps.name, caps.driver)
    f = _features.get(key)
    if f is not None:
        return f
    ident = _run_probe(ctx, queue, _PROBE_IDENTITY, np.zeros(3, np.uint32))
    compiler = f"clang {int(ident[1])}" if ident is not None and ident[0] else "unknown"
    opencl_c = int(ident[2]) if ident is not None else 0
    math = _run_probe(ctx, queue, _PROBE_CLANG_MATH, np.array([2.25] + [0.0] * 7, np.float32))
    vec = _run_probe(ctx, queue, _PROBE_CLANG_VECTORS, np.full(8, 2.75, np.float32))
    cas = _run_probe(ctx, queue, _PROBE_CLANG_CAS, np.array([7, 0], np.uint64)) if caps.int64_atomics else None
    ctz = _run_probe(ctx, queue, _PROBE_CTZ, np.array([8, 0], np.uint32))
    opt = _run_probe(ctx, queue, _PROBE_OPTIMIZED, np.array([5, 3, 0], np.uint32))
    optimized = opt is not None and int(opt[2]) == 5 + 4 + 3
    # built as the kernels will be: unoptimized where optimized code does not load
    inl = _run_probe(ctx, queue, _PROBE_ALWAYS_INLINE, np.array([5, 3, 0], np.uint32),
                     () if optimized else ("-cl-opt-disable",))
    hint = _run_probe(ctx, queue, _PROBE_VEC_LEN_HINT, np.array([4], np.uint32)) \
        if "cl_intel_vec_len_hint" in ctx.devices[0].extensions.split() else None
    f = _features[key] = Features(
        compiler=compiler, opencl_c=opencl_c,
        clang_math=math is not None and tuple(float(x) for x in math) == _PROBE_CLANG_MATH_WANT,
        clang_vectors=vec is not None and tuple(float(x) for x in vec) == tuple(float(3 + i) for i in range(8)),
        clang_cas=cas is not None and tuple(int(x) for x in cas) == (5, 7),
        ctz=ctz is not None and int(ctz[1]) == 3, optimized=optimized,
        always_inline=inl is not None and int(inl[2]) == 5 + 3 + 5,
        vec_len_hint=hint is not None and int(hint[0]) == 5)
    log.info("%s: %s", caps.name, f.describe())
    return f


@dataclass
class Device:
    """A context and queue on one device, its capabilities, and its program cache."""

    ctx: cl.Context
    queue: cl.CommandQueue
    caps: Capabilities
    features: Features | None = None  # None: probed from the device (probe_features)
    _programs: dict = field(default_factory=dict)
    builds: int = 0  # programs actually compiled (cache misses), for tests and stats
    build_logs: dict = field(default_factory=dict)  # (file, options) -> a successful build's non-empty log
    _placeholder: object = None
    _signatures: dict = field(default_factory=dict)  # a kernel's int_ptr -> (kernel, its parameters)
    # (kernel name, asked local size) -> the size launched; None: as asked. Only the measured
    # tuning's frames set it (renderer.TuningFrames: a candidate work group for the dominant kernels)
    local_size_of: object = None

    def __post_init__(self):
        if self.features is None:
            self.features = probe_features(self.ctx, self.queue, self.caps)

    def placeholder(self) -> cl.Buffer:
        """A small buffer for a kernel's buffer argument that the launch leaves unused (a flag or
        an empty frame says so): OpenCL wants a buffer there all the same."""
        if self._placeholder is None:
            self._placeholder = cl.Buffer(self.ctx, cl.mem_flags.READ_ONLY, 16)
        return self._placeholder

    @property
    def device(self):
        return self.ctx.devices[0]

    def program(self, filename: str, options: tuple[str, ...] = ()) -> cl.Program:
        """Build `kernels/<filename>` with `-I kernels`, this device's portability options
        (`capability_options`) and `options`; cached per (device, options). A successful build's log
        (compiler warnings) goes to the debug log, not to the terminal: the kernels build clean,
        and PYOPENCL_COMPILER_OUTPUT=1 shows whatever a compiler says all the same."""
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
        # arg info (names, qualifiers, types) for the launches' checks: PoCL reports none
        # without it; it changes no generated code
        opts = [f"-I{kdir}", "-cl-kernel-arg-info", *capability_options(self.features), *options]
        t0 = time.perf_counter()
        verbose = bool(os.environ.get("PYOPENCL_COMPILER_OUTPUT"))
        # the compiler's own prints (PoCL's clang says "1 warning generated." on stderr) are
        # captured with the log; a failure shows both
        with warnings.catch_warnings(), _StderrCapture(enabled=not verbose) as cap:
            if not verbose:
                warnings.simplefilter("ignore", cl.CompilerWarning)
            try:
                prog = cl.Program(self.ctx, source).build(options=opts)
                if not kernelargs.has_arg_info(prog):
                    # a program pyopencl loaded from its binary cache (kept where the runtime has no
                    # source cache of its own: Intel's) has lost its arg info: build it from source
                    prog = cl.Program(self.ctx, source).build(options=opts, cache_dir=False)
            except cl.Error as e:
                prog = e
        said = cap.text.strip()
        if isinstance(prog, cl.Error):
            raise DeviceError(self._build_failure(filename, opts, _build_log(prog) + ("\n" + said if said else "")))
        self.build_seconds = time.perf_counter() - t0
        self.builds += 1
        text = "\n".join(x for x in (self.build_log(prog), said) if x)
        if text:
            self.build_logs[key] = text
            log.debug("build log of kernels/%s on %s (options %s):\n%s", filename, self.caps.name, " ".join(opts), text)
        self._programs[key] = prog
        return prog

    def build_log(self, prog) -> str:
        """The compiler's log of a built program on this device, stripped ("" when silent)."""
        try:
            return str(prog.get_build_info(self.device, cl.program_build_info.LOG) or "").strip()
        except cl.Error:
            return ""

    def _build_failure(self, filename: str, opts, log_text: str, what: str = "building") -> str:
        first = _first_error(log_text)
        return (f"{what} kernels/{filename} for {self.caps.name} [{self.caps.platform}] failed: {first}\n"
                f"(options: {' '.join(opts)})\n{log_text}")

    def launch(self, kernel, n_items, /, *args, local_size: int | None = None, wait_for=None, **named):
        """Enqueue `kernel` over n_items work items (an int, or (w, h) for 2-D), rounded up to
        whole work groups of `local_size` (None or 0: the driver chooses; 64 rounds the 1-D size),
        its arguments by the kernel's own parameter names (`named`; `args` fill the first ones in
        order), each checked against the kernel's parameter list first (kernelargs.bind: a
        ValueError naming kernel and argument). Kernels guard their own bounds. OpenCL failures
        become DeviceErrors naming the kernel."""
        known = self._signatures.get(kernel.int_ptr)
        if known is None or known[0] is not kernel:  # (the kernel is held, so its handle is not reused)
            known = self._signatures[kernel.int_ptr] = (kernel, kernelargs.signature(kernel))
        args = kernelargs.bind(kernel.function_name, known[1], args, named)
        if self.local_size_of is not None:
            local_size = self.local_size_of(kernel.function_name, local_size)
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
        """Kernel `name` of `kernels/<filename>` built with `options` (cached). A kernel the
        runtime cannot create (Oclgrind refuses one calling an LLVM intrinsic it lacks) is a
        DeviceError naming the file, kernel, device, options and what the runtime said."""
        key = ("kernel", filename, tuple(options), name)
        k = self._programs.get(key)
        if k is None:
            prog = self.program(filename, options)
            with _StderrCapture() as cap:
                try:
                    k = cl.Kernel(prog, name)
                except cl.Error as e:
                    k = e
            said = cap.text.strip()
            if said:
                log.debug("creating kernel %s of kernels/%s on %s: %s", name, filename, self.caps.name, said)
            if isinstance(k, cl.Error):
                opts = [f"-I{kernel_dir()}", "-cl-kernel-arg-info", *capability_options(self.features), *options]
                raise DeviceError(self._build_failure(filename, opts, "\n".join(x for x in (said, _status(k)) if x),
                                                      what=f"creating kernel {name} of")) from None
            self._programs[key] = k
        return k


class Uploads:
    """Small per-frame tables copied to the device, each kept in a buffer reused while it fits.

    The copies do not block: the host goes on preparing the frame while the device works through
    the commands before them (the queue is in order, so every kernel enqueued after a copy reads
    the new table). Each copy's source is a private copy of the caller's table, held by the
    transfer's event until the next upload of that name."""

    def __init__(self, device: "Device"):
        self.device = device
        self._bufs: dict = {}
        self._pending: dict = {}  # name -> the last copy's event (it keeps its host array alive)

    def __call__(self, name: str, host) -> cl.Buffer:
        import numpy as np
        host = np.array(host, order="C", copy=True)  # the caller may reuse its array at once
        buf = self._bufs.get(name)
        if buf is None or buf.size < host.nbytes:
            buf = self._bufs[name] = cl.Buffer(self.device.ctx, cl.mem_flags.READ_ONLY, max(host.nbytes, 16))
        self._pending[name] = write(self.device.queue, buf, host)
        return buf


def write(queue, buf, host, offset: int = 0):
    """Enqueue a copy of the contiguous host array `host` into `buf` at byte `offset` without
    waiting; returns its event, which keeps `host` alive (pyopencl waits for the copy when the
    event is dropped, so hold it until the queue has moved past it). The host array must not
    change until then."""
    return cl.enqueue_copy(queue, buf, host, dst_offset=offset, is_blocking=False)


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


def _first_error(text: str) -> str:
    """The first line of a compiler log that reports an error (else its first non-empty line):
    clang's "file:line:col: error: ...", else a runtime's own words (Oclgrind's "Undefined
    external function: ..." under its FATAL ERROR banner)."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for ln in lines:
        if "error:" in ln.lower():
            return ln
    for ln in lines:
        low = ln.lower()
        if any(w in low for w in ("undefined", "unsupported", "error")) and not low.startswith("oclgrind fatal") \
                and "clbuildprogram failed" not in low:
            return ln
    return lines[0] if lines else "(no log)"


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


def check_struct_layouts(device: "Device", options=()) -> None:
    """Raise DeviceError if any struct's layout on `device` differs from its numpy mirror in
    epr.structs (a generated kernel writes each struct's sizeof and field offsets)."""
    import numpy as np

    STRUCTS = structs.STRUCTS
    names = sorted(STRUCTS)
    count = sum(1 + len(STRUCTS[n].names) for n in names)
    try:
        with warnings.catch_warnings():  # a chatty compiler's log (Intel's) is no news: the build worked
            warnings.simplefilter("ignore", cl.CompilerWarning)
            prog = cl.Program(device.ctx, structs.layout_source(names)).build(
                options=[f"-I{kernel_dir()}", *capability_options(device.features), *options])
    except cl.Error as e:
        raise DeviceError(f"building the struct layout check (kernels/epr.h) for {device.caps.name} failed:\n{e}") from None
    out = np.zeros(count, np.uint32)
    buf = cl.Buffer(device.ctx, cl.mem_flags.WRITE_ONLY, out.nbytes)
    prog.layouts(device.queue, (1,), None, buf)
    cl.enqueue_copy(device.queue, out, buf)
    i = 0
    for name in names:
        dt = STRUCTS[name]
        if out[i] != dt.itemsize:
            raise DeviceError(f"struct {name} is {out[i]} bytes on {device.caps.name}, numpy mirror {dt.itemsize}")
        i += 1
        for member in dt.names:
            if out[i] != dt.fields[member][1]:
                raise DeviceError(f"struct {name}.{member} at offset {out[i]} on {device.caps.name}, "
                                  f"numpy mirror {dt.fields[member][1]}")
            i += 1
