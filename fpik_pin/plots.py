"""Matplotlib figures from tracking results (PNG, readable: titles, units, legends).

Figures only read results; they never run a solver. They use matplotlib's object API with the
Agg canvas (no pyplot, no display, no global state), so they work headless and in threads.
The ``plot_*`` functions write one PNG atomically and return its path; ``error_figure`` and
``joints_figure`` return the figure for :func:`save_png`. Figures that compare solvers (one
style per solver, family panels) are :mod:`fpik_pin.plots_comparison`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatterSciNotation

from fpik_pin import styles
from fpik_pin.atomic import atomic_path
from fpik_pin.tracking import TrackResult

DPI = 110
FIGSIZE = (8.0, 5.0)


#: Errors below this are drawn at this value on the log axes [m or rad].
LOG_FLOOR = 1e-12


def subplots(nrows: int = 1, figsize: tuple[float, float] = FIGSIZE, **kwargs):
    """A headless figure (Agg canvas, constrained layout) with nrows stacked axes."""
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, 1, **kwargs)


_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
_MATHTEXT = re.compile(r"\$\\mathdefault\{(.*)\}\$")


class PlainLogFormatter(LogFormatterSciNotation):
    """matplotlib's log-axis labels (10⁻⁵, 2×10⁻³) as plain text, not mathtext.

    The same ticks and labels, drawn with the axis font: mathtext's parser runs for every
    new label (measured: 7-17 % of the CPU time of ``fpik paper``'s figures).
    """

    def __call__(self, x, pos=None) -> str:
        label = super().__call__(x, pos)
        m = _MATHTEXT.fullmatch(label)
        if m is None:
            return label
        text = m.group(1).replace("\\times", "×")
        text = re.sub(r"\^\{(-?\d+)\}", lambda e: e.group(1).translate(_SUPERSCRIPT), text)
        return "−" + text[1:] if text.startswith("-") else text


def plain_log_labels(fig: Figure) -> None:
    """Gives every log and symlog axis of ``fig`` a :class:`PlainLogFormatter`."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for get, put in (
                (axis.get_major_formatter, axis.set_major_formatter),
                (axis.get_minor_formatter, axis.set_minor_formatter),
            ):
                f = get()
                if type(f) is LogFormatterSciNotation:
                    put(PlainLogFormatter(
                        base=f._base, labelOnlyBase=f.labelOnlyBase,
                        minor_thresholds=f.minor_thresholds, linthresh=f._linthresh,
                    ))  # fmt: skip


def save_png(fig: Figure, path: str | Path, dpi: int = DPI) -> Path:
    """Writes ``fig`` as PNG atomically (a temporary file, then a rename); returns the path.

    Log-axis labels are drawn as plain text (:func:`plain_log_labels`).
    """
    path = Path(path)
    plain_log_labels(fig)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return path


def plot_tracking(result: TrackResult, path: str | Path, title: str) -> Path:
    """X1, X2, X3 of the tool: target (nominal trajectory) vs measured (realized) over s."""
    fig, axes = subplots(3, (8.0, 7.0), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(result.s, result.targets[:, 9 + i], "k--", lw=1.5, label="nominal $x^N$ (target)")
        ax.plot(
            result.s,
            result.measured[:, 9 + i],
            color="tab:orange",
            lw=1.2,
            label="realized (measured)",
        )
        ax.set_ylabel(f"$X_{i + 1}$ [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=9)
    axes[-1].set_xlabel("s [-]")
    fig.suptitle(title)
    return save_png(fig, path)


def plot_errors(result: TrackResult, path: str | Path, title: str) -> Path:
    """Position error [m] and orientation error [rad] over s, log scale."""
    fig, ax = subplots(figsize=FIGSIZE)
    floor = 1e-16
    ax.semilogy(result.s, np.maximum(result.position_error, floor), label="position error [m]")
    ax.semilogy(
        result.s,
        np.maximum(result.orientation_error, floor),
        label="orientation error (geodesic) [rad]",
    )
    ax.semilogy(
        result.s,
        np.maximum(result.orientation_error_frobenius, floor),
        ":",
        label="orientation error (paper: |ΔR| Frobenius) [-]",
    )
    note = styles.floor_note(
        [result.position_error, result.orientation_error, result.orientation_error_frobenius], floor
    )
    ax.set_xlabel("s [-]")
    ax.set_ylabel("error [m] / [rad]" + (f"\n({note})" if note else ""))
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="best", fontsize=9)
    return save_png(fig, path)


def plot_joints(
    result: TrackResult, path: str | Path, title: str, names: Sequence[str] | None = None
) -> Path:
    """Joint coordinates q_i(s) [rad] of the solution."""
    fig, ax = subplots(figsize=FIGSIZE)
    names = names or [f"$q_{i + 1}$" for i in range(result.q.shape[1])]
    for i in range(result.q.shape[1]):
        ax.plot(result.s, result.q[:, i], label=names[i])
    ax.set_xlabel("s [-]")
    ax.set_ylabel("joint coordinate [rad]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=9)
    return save_png(fig, path)


def plot_generating(
    s: np.ndarray, q: np.ndarray, moving: Sequence[int], path: str | Path, title: str
) -> Path:
    """The joint coordinates that generate the nominal trajectory (Fig. 11)."""
    fig, ax = subplots(figsize=FIGSIZE)
    for i in moving:
        ax.plot(s, q[:, i], label=f"$q_{i + 1}$ (generating)")
    ax.set_xlabel("s [-]")
    ax.set_ylabel("joint coordinate [rad]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    return save_png(fig, path)


def plot_angles(result: TrackResult, path: str | Path, title: str) -> Path:
    """Per iteration: the angle of the counter-rotation N and of the abstract rotation [rad]."""
    diag = result.diagnostics
    k = diag["grid_index"]
    # Spread each grid point's iterations across its s interval so they are all visible.
    s_step = float(result.s[1] - result.s[0]) if len(result.s) > 1 else 1.0
    frac = np.zeros_like(k)
    starts = np.flatnonzero(np.r_[True, np.diff(k) != 0])
    counts = np.diff(np.r_[starts, len(k)])
    for start, count in zip(starts, counts, strict=True):
        frac[start : start + count] = np.arange(count) / count
    x = result.s[0] + (k + frac) * s_step
    fig, (ax1, ax2) = subplots(2, (8.0, 6.0), sharex=True)
    ax1.plot(x, diag["n_angle"], lw=0.6, color="tab:blue", label="counter-rotation N")
    ax1.set_ylabel("angle of N [rad]")
    ax1.grid(alpha=0.3)
    ax1.legend(loc="best")
    ax2.semilogy(
        x,
        np.maximum(np.abs(diag["abstract_angle"]), 1e-18),
        lw=0.6,
        color="tab:red",
        label="abstract rotation (λ_a φ)",
    )
    note = styles.floor_note([np.abs(diag["abstract_angle"])], 1e-18)
    ax2.set_ylabel("abstract angle [rad]" + (f"\n({note})" if note else ""))
    ax2.set_xlabel("s [-] (iterations spread over each grid step)")
    ax2.grid(alpha=0.3, which="both")
    ax2.legend(loc="best")
    fig.suptitle(title)
    return save_png(fig, path)


def plot_eigenvalues(
    s: np.ndarray, lo: np.ndarray, hi: np.ndarray, path: str | Path, title: str
) -> Path:
    """Min and max Re λ(J̆ᵀ J) along a run (Fig. 19), min on a symmetric-log axis."""
    fig, (ax1, ax2) = subplots(2, (8.0, 6.0), sharex=True)
    ax1.plot(s, lo, ".", ms=2, label="min Re λ")
    ax1.set_yscale("symlog", linthresh=1e-16)
    ax1.set_ylabel("min Re λ [m²]")
    ax1.grid(alpha=0.3)
    ax1.legend(loc="best")
    ax2.plot(s, hi, color="tab:green", label="max Re λ")
    ax2.set_ylabel("max Re λ [m²]")
    ax2.set_xlabel("s [-]")
    ax2.grid(alpha=0.3)
    ax2.legend(loc="best")
    fig.suptitle(title)
    return save_png(fig, path)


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
        note = styles.floor_note([err], LOG_FLOOR)
        ax.set_ylabel(label + (f"\n({note})" if note else ""))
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


__all__ = [
    "LOG_FLOOR",
    "error_figure",
    "joints_figure",
    "plot_angles",
    "plot_eigenvalues",
    "plot_errors",
    "plot_generating",
    "plot_joints",
    "plot_tracking",
    "save_png",
]
