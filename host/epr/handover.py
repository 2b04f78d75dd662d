"""A frame's cube maps handed over on the device: the atlas buffer itself and where each map is.

Every cube map of a frame lives in one device buffer of uint64 texel words (the atlas; see
DESIGN.md's texel word). `Frame.device_cubemaps` wraps that buffer as a `pyopencl.array.Array`
without copying it, with each reflector's slot: its object, the first texel of its map and its
resolution. Map k's face f is the (res, res) block of words starting at
`offset + f * res * res`, rows t, columns s, faces in GL order (+X, -X, +Y, -Y, +Z, -Z), so a
program on the same OpenCL context reads it in place, or reads back only the maps it wants.

The renderer draws the next frame into the same buffer: these arrays are valid until the next
`render` call of the renderer that made them; reading them later raises `InputError` (a later
frame's texels would be read as this one's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError


@dataclass(frozen=True)
class CubeSlot:
    """Where one reflector's cube map is in the frame's atlas."""

    slot: int      # reflector slot (scene reflector order)
    object: int    # scene object index
    name: str      # object name
    offset: int    # first texel (uint64 word) of face +X
    res: int       # texels a side; 0: no cube map this frame (adaptive: not seen)
    center: tuple  # world position of the cube map's center

    @property
    def n_texels(self) -> int:
        return 6 * self.res * self.res


class DeviceCubemaps:
    """The frame's atlas on the device (no copy) and each cube map's place in it."""

    def __init__(self, renderer, generation: int, buffer, n_texels: int, slots):
        import pyopencl.array as cl_array

        self._renderer = renderer
        self._generation = generation
        self.queue = renderer.device.queue
        self.n_texels = int(n_texels)
        self.slots = list(slots)
        # the whole atlas as one array; the buffer may be larger (it grows, never shrinks)
        self.words = cl_array.Array(self.queue, (self.n_texels,), np.uint64, data=buffer) if self.n_texels else \
            cl_array.empty(self.queue, (0,), np.uint64)

    @property
    def valid(self) -> bool:
        """False once the renderer has drawn a later frame into the same buffer."""
        return self._renderer._generation == self._generation

    def _check(self):
        if not self.valid:
            raise InputError("device_cubemaps", "a later render call of the same renderer has overwritten these "
                                                "buffers; read them (or copy them) before rendering the next frame")

    def _slot(self, k) -> CubeSlot:
        if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or not 0 <= int(k) < len(self.slots):
            raise InputError("slot", f"expected a reflector slot in [0, {len(self.slots)}), got {k!r}")
        return self.slots[int(k)]

    def map(self, k):
        """Slot k's cube map as a (6, res, res) pyopencl array view of the atlas (no copy)."""
        self._check()
        s = self._slot(k)
        return self.words[s.offset:s.offset + s.n_texels].reshape(6, s.res, s.res)

    def read(self, k) -> np.ndarray:
        """Slot k's cube map read back: (6, res, res) uint64 words ((6, 0, 0) if it has none)."""
        self._check()
        s = self._slot(k)
        if s.res == 0:
            return np.zeros((6, 0, 0), np.uint64)
        return self.map(k).get(queue=self.queue)

    def read_all(self) -> list:
        """Every slot's cube map read back, as `Frame.cubemaps` holds them."""
        return [self.read(k) for k in range(len(self.slots))]
