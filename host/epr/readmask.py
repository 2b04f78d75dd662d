"""The read mask: which cube-map texels the eye's reflections read this frame.

The composite reads one texel per mirror pixel (nearest lookup), and which one depends only on
the eye pass and the frame's cube-map layout, so `EyeStage.lookups` can choose them all before
any cube map is drawn and mark them here. Each face of the mask then becomes a summed-area table
(`read_sat_rows`, `read_sat_cols` in cubemap.cl), so EPR's `count_points` can tell in four reads
whether a (triangle, cube map) pair's box holds any read texel and drop the pair when it does
not (no direct writes, and its points skip that map; its spacing stays what it would be, so the
maps that are read get the same points), and the splat can skip windows that hold none. Every
read texel still gets every word that could win it, so the image is the same bits with the mask
or without; only texels no pixel reads are left out (which is why a frame whose cube maps are
read back draws them whole).
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl


MF = cl.mem_flags
SAT_COLS = 16  # columns a work item of read_sat_cols takes (cubemap.cl)


class ReadMask:
    def __init__(self, device, plan):
        self.device = device
        self.plan = plan
        self.capacity = 0
        self.buffer = None
        if plan.read_mask and plan.technique == "epr":  # built with the renderer's other programs
            for name in ("read_sat_rows", "read_sat_cols"):
                device.kernel("cubemap.cl", name, plan.options("cubemap"))

    def begin(self, n_texels: int) -> tuple[cl.Buffer, list]:
        """A zeroed mask of n_texels (uint32 each) for cube_lookups to mark; the fill's events
        (not waited for)."""
        n = max(int(n_texels), 1)
        if n > self.capacity:  # half the atlas's bytes, whose size TexelTarget.ensure has checked
            self.buffer = cl.Buffer(self.device.ctx, MF.READ_WRITE, 4 * n)
            self.capacity = n
        ev = cl.enqueue_fill_buffer(self.device.queue, self.buffer, np.uint32(0), 0, 4 * n)
        return self.buffer, [ev]

    def build(self, layout, cube_table) -> list:
        """Turn the marked mask into per-face summed-area tables; the events (not waited for).
        cube_table: per reflector slot its (atlas offset, res), as the lookups had it (slots without
        a map: res 0, which the kernels skip)."""
        res = int(layout.res.max()) if len(layout.res) else 0
        if res == 0:
            return []
        opts = self.plan.options("cubemap")
        ev = []
        for name, lines in (("read_sat_rows", 6 * res), ("read_sat_cols", 6 * -(-res // SAT_COLS))):
            k = self.device.kernel("cubemap.cl", name, opts)
            ev.append(self.device.launch(k, (lines, len(layout.res)), read=self.buffer, cube=cube_table,
                                         local_size=self.plan.work_group))
        return ev
