"""Figures that compare solvers: family panels, one fixed style per solver, labelled floors.

Every solver keeps its style (:mod:`fpik_pin.styles`) across figures, the paper's FPI drawn
most visibly; coincident curves are marked in the legend and log-axis floors are labelled.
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
from fpik_pin.plots import save_png, subplots
from fpik_pin.tracking import TrackResult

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


__all__ = [
    "CAUSE_MARKERS",
    "COMPARISON_FLOOR",
    "STEP_FLOOR",
    "family_figure",
    "plot_comparison",
    "plot_joint_steps",
    "plot_path_diagnostics",
]
