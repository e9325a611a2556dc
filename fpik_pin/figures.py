"""Figures of one tracking run: errors and joint positions over s, as PNG files.

Built on matplotlib's object API with the Agg canvas (no pyplot, no display, no global state),
so they work headless and in threads.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fpik_pin.tracking import TrackResult

#: Errors below this are drawn at this value on the log axes [m or rad].
LOG_FLOOR = 1e-12


def _title(result: TrackResult) -> str:
    name = result.robot.get("name", "robot") if isinstance(result.robot, dict) else "robot"
    return f"{name}: {result.solver}"


def error_figure(result: TrackResult, warmup: int = 0) -> Figure:
    """Position and orientation error against s.

    Args:
        result: The run.
        warmup: Grid points of initial relaxation, shaded (the paper's: 10).

    Returns:
        A figure with two log-scale panels: position error [m] and orientation error [rad].
    """
    fig = Figure(figsize=(8, 6), layout="constrained")
    FigureCanvasAgg(fig)
    ax_p, ax_o = fig.subplots(2, 1, sharex=True)
    s = result.s
    panels = (
        (ax_p, result.position_error, "position error [m]", "|p_target - p_measured|"),
        (ax_o, result.orientation_error, "orientation error [rad]", "angle of R_targetᵀ R_meas."),
    )
    for ax, err, label, legend in panels:
        ax.semilogy(s, np.maximum(err, LOG_FLOOR), color="C0", lw=1.2, label=legend)
        if 0 < warmup < len(s):
            ax.axvspan(s[0], s[warmup], color="0.85", label=f"first {warmup} grid points")
        if len(err):
            k = int(np.argmax(err[warmup:] if warmup < len(err) else err))
            k += warmup if warmup < len(err) else 0
            ax.plot(s[k], max(err[k], LOG_FLOOR), "o", color="C3", label=f"max {err[k]:.3g}")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    ax_o.set_xlabel("s")
    fig.suptitle(f"{_title(result)}: tracking error ({result.status})")
    return fig


def joints_figure(
    result: TrackResult,
    reference: np.ndarray | None = None,
    names: Sequence[str] | None = None,
) -> Figure:
    """Joint positions against s (what a controller would be sent).

    Args:
        result: The run.
        reference: Optional nominal joint path of the same shape as ``result.q`` (a generated
            joint motion), drawn dashed.
        names: Joint names for the legend (default from the result, else q1..qn).

    Returns:
        The figure: one line per joint [rad or m].
    """
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    nq = result.q.shape[1] if result.q.ndim == 2 else 0
    if names is None:
        names = (result.robot or {}).get("joint_names") or [f"q{i + 1}" for i in range(nq)]
    for i in range(nq):
        ax.plot(result.s, result.q[:, i], color=f"C{i % 10}", lw=1.2, label=names[i])
        if reference is not None and len(reference) == len(result.s):
            ax.plot(result.s, reference[:, i], "--", color=f"C{i % 10}", lw=0.8, alpha=0.7)
    if reference is not None:
        ax.plot([], [], "--", color="0.4", lw=0.8, label="nominal joint path")
    ax.set_xlabel("s")
    ax.set_ylabel("joint position [rad or m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
    ax.set_title(f"{_title(result)}: joint positions")
    return fig


def save_png(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Writes ``fig`` as PNG atomically (``path.tmp``, then a rename).

    Returns:
        The path written.
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        fig.savefig(tmp, format="png", dpi=dpi)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


__all__ = ["LOG_FLOOR", "error_figure", "joints_figure", "save_png"]
