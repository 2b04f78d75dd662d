"""Kernel arguments by name, checked against the kernel's own parameter list.

OpenCL reports each parameter of a built kernel (its name, address qualifier and type name) when
the program was built with `-cl-kernel-arg-info` (Device.program adds it to every build). A launch
binds its arguments to those parameters and checks each before anything is enqueued: a buffer for
every `global`/`constant` pointer, local memory for a `local` one, for a by-value struct the numpy
mirror registered in `structs` under the struct's name (and its size), for a scalar or vector a
numpy value of that type's size. A mismatch is a ValueError naming the kernel and the parameter,
not a wrong picture or a crash in the driver.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from . import structs
from .errors import DeviceError

# bytes of OpenCL C's scalar types (a vector of n: n times, 3 counting as 4)
_SCALAR_BYTES = {"char": 1, "uchar": 1, "short": 2, "ushort": 2, "int": 4, "uint": 4, "float": 4, "long": 8,
                 "ulong": 8, "double": 8, "half": 2}
# the numpy kind a scalar parameter takes (so an int64 never lands in a uint, nor a float in an int)
_SCALAR_KIND = {"char": "i", "short": "i", "int": "i", "long": "i", "uchar": "u", "ushort": "u", "uint": "u",
                "ulong": "u", "float": "f", "double": "f", "half": "f"}

_AQ = cl.kernel_arg_address_qualifier


@dataclass(frozen=True)
class KernelArg:
    name: str
    address: str    # "global", "constant", "local" or "private" (by value)
    type_name: str  # as the compiler spells it: "float4*", "points_params", "uint"


def signature(kernel) -> tuple[KernelArg, ...]:
    """The parameters of a built kernel, in order (DeviceError when the runtime cannot say)."""
    names = {_AQ.GLOBAL: "global", _AQ.CONSTANT: "constant", _AQ.LOCAL: "local", _AQ.PRIVATE: "private"}
    out = []
    try:
        for i in range(kernel.get_info(cl.kernel_info.NUM_ARGS)):
            out.append(KernelArg(name=kernel.get_arg_info(i, cl.kernel_arg_info.NAME),
                                 address=names[kernel.get_arg_info(i, cl.kernel_arg_info.ADDRESS_QUALIFIER)],
                                 type_name=kernel.get_arg_info(i, cl.kernel_arg_info.TYPE_NAME).strip()))
    except cl.Error as e:
        raise DeviceError(f"kernel {kernel.function_name}: the runtime reports no argument info ({e}); "
                          "its program must be built with -cl-kernel-arg-info") from None
    return tuple(out)


def has_arg_info(program) -> bool:
    """Whether the built program's kernels report their parameters (False for one created from a
    binary that dropped them; True where it cannot tell, e.g. no kernel with a parameter)."""
    try:
        kernels = program.all_kernels()
    except cl.Error:  # a kernel the runtime cannot create: Device.kernel reports it by name
        return True
    for k in kernels:
        if k.get_info(cl.kernel_info.NUM_ARGS):
            try:
                k.get_arg_info(0, cl.kernel_arg_info.NAME)
            except cl.Error:
                return False
            return True
    return True


def bind(kernel_name: str, params: tuple[KernelArg, ...], positional: tuple, named: dict) -> list:
    """The kernel's arguments in parameter order: `positional` fill the first parameters, `named`
    the rest by name; every parameter exactly once, each checked (check_arg)."""
    if len(positional) > len(params):
        raise ValueError(f"kernel {kernel_name} takes {len(params)} arguments, got {len(positional)} positional")
    values = dict(zip((p.name for p in params), positional))
    known = {p.name for p in params}
    for name, value in named.items():
        if name not in known:
            raise ValueError(f"kernel {kernel_name} has no argument {name!r} (its arguments: "
                             f"{', '.join(p.name for p in params)})")
        if name in values:
            raise ValueError(f"kernel {kernel_name}: argument {name!r} given twice")
        values[name] = value
    missing = [p.name for p in params if p.name not in values]
    if missing:
        raise ValueError(f"kernel {kernel_name}: missing argument{'s' if len(missing) > 1 else ''} "
                         f"{', '.join(missing)}")
    for p in params:
        check_arg(kernel_name, p, values[p.name])
    return [values[p.name] for p in params]


def check_arg(kernel_name: str, param: KernelArg, value) -> None:
    """Raise ValueError when `value` cannot be what parameter `param` of the kernel takes."""
    where = f"kernel {kernel_name} argument {param.name} ({param.address} {param.type_name})"
    if param.address in ("global", "constant"):
        if not isinstance(value, cl.MemoryObjectHolder):
            raise ValueError(f"{where}: wants a buffer, got {type(value).__name__}")
        return
    if param.address == "local":
        if not isinstance(value, cl.LocalMemory):
            raise ValueError(f"{where}: wants pyopencl.LocalMemory, got {type(value).__name__}")
        return
    type_name = param.type_name.removeprefix("struct ")
    mirror = structs.STRUCTS.get(type_name)
    if mirror is not None:
        dtype = getattr(value, "dtype", None)
        if dtype is None or dtype.names != mirror.names:
            raise ValueError(f"{where}: wants a structs value of {param.type_name} (fields {', '.join(mirror.names)}), "
                             f"got {type(value).__name__}{'' if dtype is None else f' with fields {dtype.names}'}")
        if dtype.itemsize != mirror.itemsize:
            raise ValueError(f"{where}: {dtype.itemsize} bytes, the struct is {mirror.itemsize}")
        return
    base, want = _scalar(type_name)
    if base is None:
        raise ValueError(f"{where}: a by-value type with no numpy mirror (register the struct in epr.structs)")
    if not isinstance(value, (np.generic, np.ndarray)):
        raise ValueError(f"{where}: wants a numpy value ({want} bytes of kind {_SCALAR_KIND[base]!r}), "
                         f"got {type(value).__name__}")
    if value.nbytes != want or value.dtype.kind != _SCALAR_KIND[base]:
        raise ValueError(f"{where}: wants {want} bytes of kind {_SCALAR_KIND[base]!r}, got {value.dtype} "
                         f"({value.nbytes} bytes)")


@functools.lru_cache(maxsize=None)
def _scalar(type_name: str):
    """(numpy base of an OpenCL scalar or vector type name, its bytes; float3 takes 16), or
    (None, 0) for a type with no mirror. Parsed once per name: launches check every argument."""
    m = re.fullmatch(r"(unsigned )?([a-z]+?)(\d*)", type_name)
    base = m and ("u" if m.group(1) else "") + m.group(2)
    if base not in _SCALAR_BYTES:
        return None, 0
    lanes = int(m.group(3) or 1)
    return base, _SCALAR_BYTES[base] * (4 if lanes == 3 else lanes)
