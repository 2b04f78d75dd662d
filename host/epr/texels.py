"""Packed-texel render targets (cube-map atlases and the eye buffer) and their atomic paths.

A target is one device buffer of `uint64` words. With 64-bit atomics a drawing kernel writes
the words directly in one pass. Without them (or with `atomics="fallback"`), it draws twice
into a two-plane `uint32` buffer (distance, then the payload of the winning distance) and
`resolve_planes` joins the planes into the same words, so both paths give identical buffers.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

MF = cl.mem_flags
ALL_ONES32 = np.uint32(0xFFFFFFFF)


class TexelTarget:
    def __init__(self, device, plan, what: str, option: str):
        self.device = device
        self.plan = plan
        self.what = what
        self.option = option  # what the user lowers when the target does not fit
        self.use64 = plan.use64
        self.passes = plan.passes
        self.capacity = 0
        self.n_texels = 0
        self.words = None
        self.planes = None

    def ensure(self, n_texels: int) -> None:
        """Make room for n_texels (buffers grow, never shrink, so frames reuse them)."""
        self.n_texels = int(n_texels)
        if n_texels <= self.capacity:
            return
        cap = max(int(n_texels), 1)
        max_alloc = self.device.caps.max_alloc_bytes
        if cap * 8 > max_alloc:
            from .errors import InputError
            raise InputError(self.option, f"{self.what} would need {cap * 8 / 2**20:.0f} MiB in one buffer, more "
                             f"than the largest allocation of {self.device.caps.name} "
                             f"({max_alloc / 2**20:.0f} MiB); lower {self.option}")
        self.words = cl.Buffer(self.device.ctx, MF.READ_WRITE, cap * 8)
        if not self.use64:
            self.planes = cl.Buffer(self.device.ctx, MF.READ_WRITE, cap * 8)
        self.capacity = cap

    @property
    def draw_buffer(self):
        """What drawing kernels write: the words, or the fallback's planes."""
        return self.words if self.use64 else self.planes

    def clear(self) -> list:
        """Set every texel in use to empty (all ones). Returns the events."""
        q = self.device.queue
        if self.n_texels == 0:
            return []
        if self.use64:
            return [cl.enqueue_fill_buffer(q, self.words, np.uint64(0xFFFFFFFFFFFFFFFF), 0, self.n_texels * 8)]
        # the payload plane starts at n_texels: clear both planes of the current layout
        return [cl.enqueue_fill_buffer(q, self.planes, ALL_ONES32, 0, self.n_texels * 8)]

    def finish(self) -> list:
        """After the last drawing pass: join the fallback planes into words."""
        if self.use64 or self.n_texels == 0:
            return []
        k = self.device.kernel("cubemap.cl", "resolve_planes", self.plan.options("cubemap"))
        n = self.n_texels
        return [self.device.launch(k, n, planes=self.planes, words=self.words, n_texels=np.uint32(n),
                                   local_size=self.plan.work_group)]

    def read(self, offset: int, count: int) -> np.ndarray:
        out = np.empty(count, np.uint64)
        if count:
            cl.enqueue_copy(self.device.queue, out, self.words, src_offset=offset * 8)
        return out

