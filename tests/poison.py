"""The read-mask check shared by the lookup tests: poison what the mask leaves unmarked and look again."""

from __future__ import annotations

import numpy as np

import epr


def check_unmarked_texels_are_unread(device, renderer, frame, background, min_unread: float) -> None:
    """Mark the texels `renderer`'s lookups read (its read mask), poison every unmarked texel of its
    finished maps (a near red surface) and look again: the image bits of `frame` stay. Poisoning the
    marked texels too must change the image (the poison shows where it is read). At least
    `min_unread` of the texels must be unmarked (a mask that marks everything proves nothing)."""
    import pyopencl as cl
    e, layout = renderer.eye, renderer.eye.layout
    buf, _ = renderer.read_mask.begin(layout.n_texels)
    e.lookups(layout, buf)
    marks = np.empty(layout.n_texels, np.uint32)
    cl.enqueue_copy(device.queue, marks, buf)
    words = renderer.atlas.read(0, layout.n_texels)
    poison = epr.encode(np.float32(1e-4), np.uint32(0xFF0000FF))
    unread = marks == 0
    assert unread.sum() > min_unread * layout.n_texels and (~unread).sum() > 0
    cl.enqueue_copy(device.queue, renderer.atlas.words, np.where(unread, poison, words))
    e.lookups(layout)
    e.composite(renderer.atlas, background)
    np.testing.assert_array_equal(e.read_image().view(np.uint32), frame.image.view(np.uint32))
    cl.enqueue_copy(device.queue, renderer.atlas.words, np.where(unread, words, poison))
    e.lookups(layout)
    e.composite(renderer.atlas, background)
    assert not np.array_equal(e.read_image(), frame.image)
