"""numpy mirrors of the params structs in kernels/epr.h, checked against the device's layout.

Each dtype lists the C struct's fields in order; `check_layouts` compiles a small kernel that
writes `offsetof` and `sizeof` of every field as the device sees them and refuses to run if
they differ from numpy's.
"""

from __future__ import annotations

import numpy as np

from .errors import DeviceError

F4 = (np.float32, 4)

SHADE_PARAMS = np.dtype([
    ("light_pos", F4), ("light_color", F4), ("ambient", np.float32), ("n_vertices", np.uint32),
    ("pad0", np.uint32), ("pad1", np.uint32)])

VIEW_PARAMS = np.dtype([
    ("row_x", F4), ("row_y", F4), ("row_w", F4), ("origin", F4),
    ("width", np.int32), ("height", np.int32), ("near", np.float32), ("skip_object", np.uint32),
    ("n_triangles", np.uint32), ("out_offset", np.uint32), ("n_texels", np.uint32), ("pad0", np.uint32)])

COMPOSITE_PARAMS = np.dtype([
    ("right", F4), ("up", F4), ("forward", F4), ("background", F4),
    ("width", np.int32), ("height", np.int32), ("n_reflectors", np.uint32), ("pad0", np.uint32)])

STRUCTS = {"shade_params": SHADE_PARAMS, "view_params": VIEW_PARAMS,
           "composite_params": COMPOSITE_PARAMS}


def register(name: str, dtype: np.dtype) -> None:
    """Add a struct mirror (technique modules register theirs at import)."""
    STRUCTS[name] = dtype


def make(dtype: np.dtype, **fields) -> np.ndarray:
    """A zeroed struct value with `fields` set (vectors given as 3 or 4 numbers)."""
    v = np.zeros((), dtype)
    for k, val in fields.items():
        if dtype[k].shape == (4,):
            a = np.zeros(4, np.float32)
            val = np.asarray(val, np.float32).ravel()
            a[: val.size] = val
            v[k] = a
        else:
            v[k] = val
    return v


def _layout_source(names) -> str:
    lines = ['#include "epr.h"', "kernel void layouts(global uint *out) {", "  int i = 0;"]
    for name in names:
        lines.append(f"  out[i++] = sizeof({name});")
        for field in STRUCTS[name].names:
            lines.append(f"  out[i++] = __builtin_offsetof({name}, {field});")
    lines.append("}")
    return "\n".join(lines)


def check_layouts(device, options=()) -> None:
    """Raise DeviceError if any struct's device layout differs from its numpy mirror."""
    import pyopencl as cl

    from .device import kernel_dir
    from .plan import capability_options

    names = sorted(STRUCTS)
    count = sum(1 + len(STRUCTS[n].names) for n in names)
    import warnings
    try:
        with warnings.catch_warnings():  # a chatty compiler's log (Intel's) is no news: the build worked
            warnings.simplefilter("ignore", cl.CompilerWarning)
            prog = cl.Program(device.ctx, _layout_source(names)).build(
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
        for field in dt.names:
            if out[i] != dt.fields[field][1]:
                raise DeviceError(f"struct {name}.{field} at offset {out[i]} on {device.caps.name}, "
                                  f"numpy mirror {dt.fields[field][1]}")
            i += 1
