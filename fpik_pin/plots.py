"""Matplotlib figures from tracking results (PNG, readable: titles, units, legends).

Figures only read results; they never run a solver. They use matplotlib's object API with the
Agg canvas (no pyplot, no display, no global state), so they work headless and in threads.
The ``plot_*`` functions write one PNG atomically and return its path; ``error_figure`` and
``joints_figure`` return the figure for :func:`save_png`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import NullLocator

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


def save_png(fig: Figure, path: str | Path, dpi: int = DPI) -> Path:
    """Writes ``fig`` as PNG atomically (a temporary file, then a rename); returns the path."""
    path = Path(path)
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


#: Floor of the comparison figures' log axes [m, rad or rad per grid step].
COMPARISON_FLOOR = 1e-16
#: Joint steps below this are drawn at it [rad] (the interesting range is far above).
STEP_FLOOR = 1e-6
#: Marker of each jump cause on the joint-step figures.
CAUSE_MARKERS = {
    "singular pose": "X",
    "model-mismatch fold": "v",
    "wind-up": "s",
    "branch switch": "o",
    "unclassified": "P",
}


def _family_panels(labels: Sequence[str], figsize: tuple[float, float], **kwargs):
    """A figure with one panel per solver family (2 columns); returns (fig, {family: ax})."""
    groups = styles.group(labels)
    n = len(groups)
    ncols = 2 if n > 1 else 1
    nrows = (n + ncols - 1) // ncols
    # Fixed margins, no constrained layout: that layout costs more than drawing the 13 curves.
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    inch = figsize[1]
    fig.subplots_adjust(
        left=0.085, right=0.99, bottom=0.85 / inch, top=1 - 0.6 / inch, wspace=0.16, hspace=0.32
    )
    grid = fig.subplots(nrows, ncols, squeeze=False, **kwargs)
    axes = grid.ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, groups, dict(zip(groups, axes[:n], strict=False))


def family_figure(
    curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
    title: str,
    ylabel: str,
    floor: float,
    *,
    marks: Mapping[str, Sequence[tuple[float, float, str]]] | None = None,
    ylim_bottom: float | None = None,
) -> Path:
    """Log-scale curves (label -> (x, y)) in one panel per family, the paper FPI in each.

    Args:
        curves: Solver label -> (s, values).
        title: Figure title.
        ylabel: Axis label (with unit).
        floor: Values below are drawn at it; the axis label says so when it happens.
        marks: Solver label -> (s, value, cause) markers (jumps), one marker shape per cause.
        ylim_bottom: Lower end of the shared y-axis.

    Returns:
        The figure (for :func:`save_png`).
    """
    drawn = {lab: (x, np.maximum(y, floor)) for lab, (x, y) in curves.items()}
    same = styles.coincident({lab: y for lab, (_, y) in drawn.items()})
    rows = (len(styles.group(list(curves))) + 1) // 2
    fig, groups, axes = _family_panels(list(curves), (12.0, 1.0 + 3.2 * rows), sharex=True)
    note = styles.floor_note([y for _, y in curves.values()], floor)
    used_causes: set[str] = set()
    for fam, ax in axes.items():
        members = groups[fam]
        shown = (
            members
            if styles.PAPER_FPI in members or styles.PAPER_FPI not in drawn
            else [styles.PAPER_FPI, *members]
        )
        for lab in shown:
            x, y = drawn[lab]
            ax.semilogy(x, y, label=styles.legend_label(lab, same), **styles.style(lab))
            for s, v, cause in (marks or {}).get(lab, []):
                ax.plot(
                    s,
                    max(v, floor),
                    CAUSE_MARKERS.get(cause, "P"),
                    color=styles.style(lab)["color"],
                    markeredgecolor="k",
                    markersize=8,
                    zorder=20,
                )
                used_causes.add(cause)
        ax.set_title(fam, fontsize=10)
        ax.grid(alpha=0.3, which="major")
        ax.yaxis.set_minor_locator(NullLocator())  # minor log ticks cost more than the curves
        # A fixed corner above the curves (loc="best" scans every point: slow on 13 × 1001).
        ax.legend(loc="upper right", fontsize=8, framealpha=0.9, ncols=2)
    # Each panel its own range (the FPI variants differ by tens of %, invisible on a 15-decade
    # axis), with room above the curves for the legend.
    for fam, ax in axes.items():
        ys = [drawn[lab][1] for lab in groups[fam] + [styles.PAPER_FPI] if lab in drawn]
        ys = [y[np.isfinite(y)] for y in ys if len(y)]
        if not ys:
            continue
        hi = max(float(np.max(y)) for y in ys)
        lo = ylim_bottom if ylim_bottom is not None else min(float(np.min(y)) for y in ys)
        lo = min(lo, hi / 10)
        ax.set_ylim(lo / 1.5, hi * (hi / lo) ** 0.5)
    ncols = 2 if len(axes) > 1 else 1
    for i, ax in enumerate(axes.values()):
        if i % ncols == 0:
            ax.set_ylabel(ylabel + (f"\n({note})" if note else ""), fontsize=9)
        if i >= len(axes) - ncols:
            ax.set_xlabel("s [-]")
        ax.tick_params(labelbottom=True)
    if used_causes:
        handles = [
            Line2D(
                [],
                [],
                linestyle="",
                marker=CAUSE_MARKERS.get(c, "P"),
                color="w",
                markeredgecolor="k",
                markersize=8,
                label=f"jump: {c}",
            )
            for c in CAUSE_MARKERS
            if c in used_causes
        ]
        fig.legend(handles=handles, loc="lower center", ncols=len(handles), fontsize=9)
    fig.suptitle(title)
    return fig


def plot_comparison(
    results: Mapping[str, TrackResult],
    path: str | Path,
    title: str,
    *,
    field: str = "position_error",
) -> Path:
    """Each solver's error on a log scale, one panel per family, the paper FPI in each panel.

    ``field``: ``position_error`` or ``orientation_error``. Curves that coincide are marked
    in the legend ("svd (= pinv)"); values below :data:`COMPARISON_FLOOR` are drawn at it and
    the axis says so.
    """
    unit = "[m]" if field == "position_error" else "[rad]"
    curves = {lab: (r.s, np.asarray(getattr(r, field), float)) for lab, r in results.items()}
    fig = family_figure(curves, title, f"{field.replace('_', ' ')} {unit}", COMPARISON_FLOOR)
    return save_png(fig, path)


def plot_joint_steps(
    results: Mapping[str, TrackResult],
    path: str | Path,
    title: str,
    jumps: Mapping[str, Sequence[tuple[float, float, str]]] | None = None,
) -> Path:
    """Joint step per grid point [rad] of each solver, one panel per family.

    Args:
        results: label -> run.
        path: PNG to write.
        title: Figure title.
        jumps: label -> (s, step, cause) of each jump, drawn as a marker per cause.
    """
    curves = {lab: (r.s, r.joint_steps) for lab, r in results.items() if len(r.q)}
    fig = family_figure(
        curves,
        title,
        "max |Δq| per grid point [rad]",
        STEP_FLOOR,
        marks=jumps,
        ylim_bottom=STEP_FLOOR / 2,
    )
    return save_png(fig, path)


def plot_path_diagnostics(
    s_generating: np.ndarray,
    generating: Mapping[str, np.ndarray],
    paths: Mapping[str, tuple[np.ndarray, Mapping[str, np.ndarray]]],
    path: str | Path,
    title: str,
    jumps: Mapping[str, Sequence[float]] | None = None,
) -> Path:
    """Diagnostics along each solver's own path (σ6 of J and J̆, min Re λ(J J̆⁺), null angle).

    Args:
        s_generating: s of the generating path.
        generating: Its diagnostics (same keys as in ``paths``).
        paths: label -> (s, diagnostics with keys ``sigma_exact``, ``sigma_nominal``,
            ``min_re_eig``, ``null_angle_deg``).
        path: PNG to write.
        title: Figure title.
        jumps: label -> s of each jump, drawn as a vertical line in the solver's colour.
    """
    rows = [
        ("sigma_exact", "σ6(J), exact [m/rad]", "log"),
        ("sigma_nominal", "σ6(J̆), nominal [m/rad]", "log"),
        ("min_re_eig", "min Re λ(J J̆⁺) [-]", "symlog"),
        ("null_angle_deg", "angle null(J)-null(J̆) [deg]", "linear"),
    ]
    if all(np.all(np.isnan(d["null_angle_deg"])) for _, d in paths.values()):
        rows = rows[:3]
    fig, axes = subplots(len(rows), (10.0, 2.4 * len(rows) + 1.0), sharex=True)
    axes = np.atleast_1d(axes)
    same = styles.coincident(
        {lab: np.concatenate([d[key] for key, _, _ in rows]) for lab, (_, d) in paths.items()}
    )
    for ax, (key, label, scale) in zip(axes, rows, strict=True):
        floor = COMPARISON_FLOOR if scale == "log" else None
        ax.plot(
            s_generating,
            generating[key] if floor is None else np.maximum(generating[key], floor),
            color="0.55",
            lw=4,
            alpha=0.35,
            label="generating path",
        )
        for lab, (s, d) in paths.items():
            y = d[key] if floor is None else np.maximum(d[key], floor)
            ax.plot(s, y, label=styles.legend_label(lab, same), **styles.style(lab))
            for sj in (jumps or {}).get(lab, []):
                ax.axvline(sj, color=styles.style(lab)["color"], lw=0.8, ls=(0, (2, 2)))
        if scale == "log":
            ax.set_yscale("log")
            note = styles.floor_note([d[key] for _, d in paths.values()], COMPARISON_FLOOR)
            if note:
                label += f"\n({note})"
        elif scale == "symlog":
            ax.set_yscale("symlog", linthresh=1e-2)
            ax.axhline(0.0, color="k", lw=0.8)
        else:
            ax.axhline(90.0, color="k", lw=0.8, ls="--")
        ax.set_ylabel(label, fontsize=9)
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(loc="center left", bbox_to_anchor=(1.0, 0.0), fontsize=8)
    axes[-1].set_xlabel("s [-] (dashed verticals: jumps)")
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
    "family_figure",
    "joints_figure",
    "plot_angles",
    "plot_comparison",
    "plot_eigenvalues",
    "plot_errors",
    "plot_generating",
    "plot_joint_steps",
    "plot_joints",
    "plot_path_diagnostics",
    "plot_tracking",
    "save_png",
]
