"""The noise study's report: the goal and solver tables, the figure, the paper section's text.

Everything here is computed from :class:`~fpik_pin.experiments.noise.CaseRun` rows (fresh
from :func:`~fpik_pin.experiments.noise.noise_study` or loaded), which
:mod:`fpik_pin.experiments.noise` runs; that module re-exports these names.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fpik_pin.atomic import atomic_path
from fpik_pin.solvers import SecantSolver

if TYPE_CHECKING:
    from fpik_pin.experiments.noise import CaseRun


def _cell(runs: list[CaseRun], key: str, solver: str, sigma: float) -> list[CaseRun]:
    return [r for r in runs if r.case == key and r.solver == solver and r.sigma == sigma]


def _spread(values: list[float], fmt: str = "{:.2g}") -> str:
    arr = np.asarray(values, dtype=float)
    if not np.any(np.isfinite(arr)):  # e.g. a run that stopped before settling
        return "nan"
    if arr.size == 1 or np.nanmin(arr) == np.nanmax(arr):
        return fmt.format(float(np.nanmedian(arr)))
    return f"{fmt.format(float(np.nanmedian(arr)))} [{fmt.format(float(np.nanmin(arr)))}, " + (
        f"{fmt.format(float(np.nanmax(arr)))}]"
    )


def goal_table(runs: list[CaseRun], solver: str = SecantSolver.name) -> str:
    """Markdown: per case and σ, ``solver``'s numbers against the oracle's and pinv's.

    Errors are RMS after settling; under noise they are also given in units of σ. A cell with
    several probe seeds shows the median and [min, max].
    """
    lines = [
        "| case | σ | meas. pos. RMS [m] | TRUE pos. RMS [m] (/σ) | TRUE ori. RMS [rad] | "
        "oracle TRUE pos. /σ | pinv TRUE pos. /σ | peak step [rad] (/oracle) | "
        "travel [rad] (/oracle) | warnings | probes |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    keys = list(dict.fromkeys(r.case for r in runs))
    sigmas = sorted({r.sigma for r in runs})
    for key in keys:
        for sigma in sigmas:
            mine = _cell(runs, key, solver, sigma)
            if not mine:
                continue
            oracle = _cell(runs, key, "oracle", sigma)
            pinv = _cell(runs, key, "pinv", sigma)
            o = oracle[0] if oracle else None
            scale = sigma if sigma > 0 else 1.0

            def rel(attr: str, o=o, mine=mine) -> str:
                if o is None:
                    return ""
                return " (" + _spread([getattr(m, attr) / getattr(o, attr) for m in mine]) + ")"

            tp = [m.true_position_rms for m in mine]
            tp_txt = _spread(tp) + (f" ({_spread([v / scale for v in tp])})" if sigma else "")
            bad = [m.status for m in mine if m.status != "ok"]
            lines.append(
                f"| {key} | {sigma:g} | {_spread([m.position_rms for m in mine])} | {tp_txt} | "
                f"{_spread([m.true_orientation_rms for m in mine])} | "
                f"{_spread([p.true_position_rms / scale for p in oracle]) if oracle and sigma else ''} | "
                f"{_spread([p.true_position_rms / scale for p in pinv]) if pinv and sigma else ''} | "
                f"{_spread([m.peak_joint_step for m in mine])}{rel('peak_joint_step')} | "
                f"{_spread([m.joint_travel for m in mine])}{rel('joint_travel')} | "
                f"{max(m.warnings for m in mine)}{' ' + bad[0] if bad else ''} | "
                f"{_spread([m.probes for m in mine], '{:.0f}')} |"
            )
    return "\n".join(lines)


#: Line styles per solver, so that equal curves stay distinguishable.
_STYLES = ("o-", "s--", "^-.", "v:", "D-", "x--", "P-.", "*:", "h-", "<--", ">-.", "p:")


def noise_figure(runs: list[CaseRun], path=None):
    """TRUE steady-state position RMS vs σ, one panel per case, one line per solver (log-log).

    Returns:
        The matplotlib Figure (also written as PNG to ``path`` when given).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    keys = list(dict.fromkeys(r.case for r in runs))
    solvers = list(dict.fromkeys(r.solver for r in runs))
    sigmas = sorted({r.sigma for r in runs if r.sigma > 0})
    cols = min(3, len(keys))
    rows = -(-len(keys) // cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(5.2 * cols, 4.0 * rows), dpi=110, squeeze=False, sharex=True
    )
    for ax, key in zip(axes.flat, keys, strict=False):
        for i, name in enumerate(solvers):
            ys = []
            for sigma in sigmas:
                cell = _cell(runs, key, name, sigma)
                ys.append(np.median([c.true_position_rms for c in cell]) if cell else np.nan)
            ax.loglog(sigmas, ys, _STYLES[i % len(_STYLES)], label=name, markersize=5)
        ax.loglog(sigmas, 2.5 * np.asarray(sigmas), "k:", linewidth=1, label="goal 2.5σ")
        ax.set_title(key)
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylabel("TRUE position RMS [m]")
        ax.set_xlabel("sensor noise σ [m and rad]")
    for ax in list(axes.flat)[len(keys) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, ncol=2, loc="upper left")
    fig.suptitle("Steady-state TRUE position error (exact model at the recorded q) vs noise")
    fig.tight_layout()
    if path is not None:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
    plt.close(fig)
    return fig


def solver_table(runs: list[CaseRun]) -> str:
    """Markdown: solvers × (case, σ): TRUE steady-state position RMS in units of σ."""
    keys = list(dict.fromkeys(r.case for r in runs))
    solvers = list(dict.fromkeys(r.solver for r in runs))
    sigmas = sorted({r.sigma for r in runs if r.sigma > 0})
    cols = [(k, sg) for k in keys for sg in sigmas]
    lines = [
        "| solver | " + " | ".join(f"{k} σ={sg:g}" for k, sg in cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    for name in solvers:
        cells = []
        for key, sigma in cols:
            cell = _cell(runs, key, name, sigma)
            if not cell:
                cells.append("")
                continue
            value = np.median([c.true_position_rms for c in cell]) / sigma
            bad = any(c.status != "ok" or c.warnings for c in cell)
            cells.append(f"{value:.3g}{' (!)' if bad else ''}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def section_text(runs: list[CaseRun], out) -> tuple[str, str]:
    """The ``fpik paper`` noise section from its runs (in :func:`~fpik_pin.experiments.noise.section_jobs` order).

    Returns:
        (markdown of the section, the figure's file name, written in ``out``).
    """
    cases = list(dict.fromkeys(r.case for r in runs))
    name = "noise_true_error.png"
    noise_figure(runs, Path(out) / name)
    text = "\n".join(
        [
            "## Sensor noise: TRUE error of every solver",
            "",
            f"ModelPlant noise σ on position [m] and rotation [rad]; cases {', '.join(cases)}. "
            "Each cell: steady-state TRUE position RMS (exact model at the recorded q vs the "
            "target) divided by σ; (!) marks a run with warnings or that stopped. The issue's "
            "goal for the secant solver is ≤ 2.5.",
            "",
            solver_table(runs),
            "",
            f"![TRUE error vs noise]({name})",
            "",
        ]
    )
    return text, name


__all__ = ["goal_table", "noise_figure", "section_text", "solver_table"]
