"""Figures of the calibration experiment (PNG: titles, units, legends)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin.calibration import CalibrationResult
from fpik_pin.plots import LOG_FLOOR, save_png, subplots
from fpik_pin.styles import indexed


def plot_residuals(result: CalibrationResult, path: str | Path, title: str) -> Path:
    """Per-sample position and orientation residuals before and after calibration."""
    panels = 1 if result.measure == "position" else 2
    fig, axes = subplots(panels, figsize=(8.0, 2.8 * panels + 0.6), sharex=True)
    axes = np.atleast_1d(axes)
    k = np.arange(len(result.train_index))
    rows = [("position", "position residual [m]")]
    if panels == 2:
        rows.append(("orientation", "orientation residual [rad]"))
    for ax, (key, label) in zip(axes, rows, strict=True):
        for i, (name, res) in enumerate(
            (("before (nominal model)", result.before), ("after (calibrated)", result.after))
        ):
            v = np.maximum(getattr(res, key), LOG_FLOOR)
            ax.semilogy(k, v, marker="o" if i else "s", markersize=3, label=name, **indexed(i))
        if key == "position" and np.any(result.outliers):
            out = np.flatnonzero(result.outliers)
            ax.semilogy(
                out,
                np.maximum(result.after.position[out], LOG_FLOOR),
                "kx",
                markersize=8,
                label="flagged outlier",
            )
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("sample")
    axes[0].set_title(title)
    return save_png(fig, path)


def plot_noise_curve(
    rows: Sequence[dict[str, Any]], path: str | Path, title: str, cases: Sequence[tuple]
) -> Path:
    """Model position RMS at random q (worst seed) against the noise σ, one line per case."""
    fig, ax = subplots(1)
    sigmas = sorted({r["sigma"] for r in rows})
    for i, (method, n, measure) in enumerate(cases):
        worst = []
        for sigma in sigmas:
            vals = [
                r["position_rms"]
                for r in rows
                if (r["method"], r["n"], r["measure"], r["sigma"]) == (method, n, measure, sigma)
            ]
            worst.append(max(vals) if vals else np.nan)
        ax.loglog(
            sigmas,
            worst,
            marker="os^vD<>"[i % 7],
            label=f"{method}, N = {n}, {measure}",
            **indexed(i),
        )
    ax.loglog(sigmas, sigmas, color="0.5", linestyle="-.", label="y = σ")
    ax.set_xlabel("sensor noise σ [m and rad]")
    ax.set_ylabel("model position error RMS at 1000 random q [m] (worst seed)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return save_png(fig, path)


__all__ = ["plot_noise_curve", "plot_residuals"]
