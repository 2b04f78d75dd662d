"""Kernel arguments by name, checked against the kernel's own parameter list (epr.kernelargs)."""

from __future__ import annotations

import re

import numpy as np
import pyopencl as cl
import pytest

from epr import structs
from epr.config import RenderConfig
from epr.plan import KernelPlan
from epr.device import kernel_dir
from epr.kernelargs import signature

MF = cl.mem_flags


def _planes_and_words(device, n):
    """resolve_planes' inputs for n texels: distance plane 2.0f, payload plane 7 each."""
    planes = np.concatenate([np.full(n, np.float32(2.0).view(np.uint32)), np.full(n, 7, np.uint32)])
    pbuf = cl.Buffer(device.ctx, MF.READ_ONLY | MF.COPY_HOST_PTR, hostbuf=planes)
    wbuf = cl.Buffer(device.ctx, MF.READ_WRITE, 8 * n)
    return pbuf, wbuf


def test_a_named_launch_binds_by_name_whatever_the_order(device):
    n = 40
    k = device.kernel("cubemap.cl", "resolve_planes")
    planes, words = _planes_and_words(device, n)
    device.launch(k, n, n_texels=np.uint32(n), words=words, planes=planes)
    out = np.empty(n, np.uint64)
    cl.enqueue_copy(device.queue, out, words)
    assert (out == ((np.uint64(np.float32(2.0).view(np.uint32)) << np.uint64(32)) | np.uint64(7))).all()


@pytest.mark.parametrize("args, message", [
    (dict(n_texels=np.uint32(1), words="W", planes="P", texels=np.uint32(1)), r"has no argument 'texels'"),
    (dict(words="W", planes="P"), r"missing argument n_texels"),
    (dict(n_texels=np.int64(1), words="W", planes="P"), r"argument n_texels \(private uint\): wants 4 bytes"),
    (dict(n_texels=np.float32(1), words="W", planes="P"),
     r"argument n_texels \(private uint\): wants 4 bytes of kind 'u'"),
    (dict(n_texels=1, words="W", planes="P"), r"argument n_texels \(private uint\): wants a numpy value"),
    (dict(n_texels=np.uint32(1), words=np.uint32(0), planes="P"), r"argument words \(global ulong\*\): wants a buffer"),
])
def test_a_wrong_argument_is_an_error_naming_kernel_and_argument(device, args, message):
    k = device.kernel("cubemap.cl", "resolve_planes")
    planes, words = _planes_and_words(device, 4)
    args = {name: {"W": words, "P": planes}.get(v, v) if isinstance(v, str) else v for name, v in args.items()}
    with pytest.raises(ValueError, match=r"kernel resolve_planes.*" + message):
        device.launch(k, 4, **args)


def test_positional_arguments_are_checked_too(device):
    k = device.kernel("cubemap.cl", "resolve_planes")
    planes, words = _planes_and_words(device, 4)
    with pytest.raises(ValueError, match=r"argument 'n_texels' given twice"):
        device.launch(k, 4, planes, words, np.uint32(4), n_texels=np.uint32(4))
    with pytest.raises(ValueError, match=r"argument words .*wants a buffer"):
        device.launch(k, 4, planes, np.uint32(4), np.uint32(4))


def test_a_by_value_struct_must_be_its_registered_mirror(device):
    k = device.kernel("shade.cl", "transform_shade")
    buf = cl.Buffer(device.ctx, MF.READ_WRITE, 64)
    bufs = {name: buf for name in ("local_pos", "local_nrm", "vertex_object", "xform", "nxform", "albedo", "out_pos",
                                   "out_nrm", "out_color")}
    wrong = structs.make(structs.VIEW_PARAMS)
    with pytest.raises(ValueError, match=r"kernel transform_shade argument p \(private shade_params\): wants a "
                                         r"structs value of shade_params"):
        device.launch(k, 1, p=wrong, **bufs)
    short = np.zeros((), np.dtype([(name, np.uint8) for name in structs.SHADE_PARAMS.names]))
    with pytest.raises(ValueError, match=r"argument p .*bytes, the struct is 48"):
        device.launch(k, 1, p=short, **bufs)
    device.launch(k, 1, p=structs.make(structs.SHADE_PARAMS, n_vertices=0), **bufs)  # nothing to shade: a no-op
    device.queue.finish()


def _entry_points():
    """(file, kernel, its parameter names as the source spells them) of every kernel in kernels/*.cl,
    from the source text (parameter lists may be macros: those are expanded from #define lines)."""
    import pathlib
    kdir = pathlib.Path(kernel_dir())
    macros = {}
    for f in sorted(kdir.glob("*.h")) + sorted(kdir.glob("*.cl")):
        text = f.read_text().replace("\\\n", " ")
        text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
        for name, body in re.findall(r"^#define\s+(\w+_PARAMS)\s+(.*)$", text, re.M):
            macros[name] = body
    out = []
    for f in sorted(kdir.glob("*.cl")):
        text = re.sub(r"/\*.*?\*/", " ", f.read_text(), flags=re.S)
        for name, params in re.findall(r"^\s*kernel\s+void\s+(\w+)\s*\(([^)]*)\)", text, re.M):
            params = macros.get(params.strip(), params)
            names = [re.findall(r"(\w+)\s*$", p.strip())[0] for p in params.split(",") if p.strip()]
            out.append((f.name, name, names))
    return out


def test_every_kernel_reports_its_parameters_as_written(device):
    """Arg info on this device (-cl-kernel-arg-info) gives each kernel's parameters under the names
    its source gives them, so every launch can bind by name."""
    from epr.plan import FAMILY_FILES
    plan = KernelPlan.resolve(RenderConfig(direct_centers=64), device)
    entries = _entry_points()
    assert len(entries) > 20
    for filename, name, names in entries:
        # each file with its family's macros (a build gets only those its sources read); lod.cl and
        # bench.cl read none
        family = next((f for f, files in FAMILY_FILES.items() if filename in files), "points")
        got = [a.name for a in signature(device.kernel(filename, name, plan.options(family)))]
        assert got == names, f"{filename}:{name}"
