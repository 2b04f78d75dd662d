"""Knobs the point-path tests pin, so they test EPR's points whatever the per-device defaults."""

from __future__ import annotations

from epr.config import RenderConfig
from epr.plan import KernelPlan
from epr.tuning import DIRECT_SMALL


def batch_config(technique: str = "epr") -> RenderConfig:
    """RenderConfig as the kernel-level batches build their kernels: this run's defaults (which
    --epr-config may change), with direct_centers, which the plan chooses per device, at the points
    path's 64 where the run left it to the device."""
    cfg = RenderConfig(technique=technique)
    return cfg if "direct_centers" in cfg.tuning else cfg.with_(direct_centers=DIRECT_SMALL)


def batch_plan(device, is_epr=True) -> KernelPlan:
    """The kernel plan of batch_config on `device` (its options build the batches' kernels)."""
    return KernelPlan.resolve(batch_config("epr" if is_epr else "vir"), device)


def points_path() -> dict:
    """Render knobs for a test of EPR's points: direct_centers at most 64 (this run's own where it
    set a smaller one, e.g. 0), so that not every pair of a small scene is written by the count (on
    CPU devices it writes every pair it can by default)."""
    dc = RenderConfig().tuning.get("direct_centers")
    return {"direct_centers": DIRECT_SMALL if dc is None else min(dc, DIRECT_SMALL)}
