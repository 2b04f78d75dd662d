"""numpy mirrors of the params structs in kernels/epr.h, checked against the device's layout.

Each dtype lists the C struct's fields in order; `epr.device.check_struct_layouts` compiles a
small kernel that writes `offsetof` and `sizeof` of every field as the device sees them and refuses to run if
they differ from numpy's.
"""

from __future__ import annotations

import numpy as np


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


def layout_source(names) -> str:
    lines = ['#include "epr.h"', "kernel void layouts(global uint *out) {", "  int i = 0;"]
    for name in names:
        lines.append(f"  out[i++] = sizeof({name});")
        for field in STRUCTS[name].names:
            lines.append(f"  out[i++] = __builtin_offsetof({name}, {field});")
    lines.append("}")
    return "\n".join(lines)
