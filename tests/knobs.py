"""Knobs the point-path tests pin, so they test EPR's points whatever the per-device defaults."""

from __future__ import annotations

from epr.config import DIRECT_SMALL, RenderConfig


def batch_config() -> RenderConfig:
    """RenderConfig as the kernel-level batches build their kernels: this run's defaults (which
    --epr-config may change), with direct_centers, which a Renderer resolves per device, at the
    points path's 64 where the run left it to the device."""
    cfg = RenderConfig()
    return cfg if cfg.direct_centers is not None else cfg.with_(direct_centers=DIRECT_SMALL)


def points_path() -> dict:
    """Render knobs for a test of EPR's points: direct_centers at most 64 (this run's own where it
    set a smaller one, e.g. 0), so that not every pair of a small scene is written by the count (on
    CPU devices it writes every pair it can by default)."""
    dc = RenderConfig().direct_centers
    return {"direct_centers": DIRECT_SMALL if dc is None else min(dc, DIRECT_SMALL)}
