"""The reproduction report: tables of every run, the claims' verdicts, the studies, as markdown.

Everything here is computed from :class:`~fpik_pin.tracking.TrackResult` objects (fresh or
loaded from the saved ``.npz`` files), so the report can be rebuilt without rerunning. The
verdicts themselves are :mod:`fpik_pin.experiments.claims`' (re-exported here).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from fpik_pin.experiments import criteria as crit
from fpik_pin.experiments.claims import Claim, analyse_studies, claims, excursion, fmt
from fpik_pin.experiments.runs import (
    FOLD_8DOF,
    RIVAL_NOTES,
    RIVALS,
    SINGULAR,
    SINGULAR_8DOF,
    SINGULAR_8DOF_OWN,
    STUDIES,
    RunSpec,
)
from fpik_pin.experiments.scenarios import SCENARIOS
from fpik_pin.experiments.singularity import S_MID
from fpik_pin.experiments.study import StudyAnalysis, jump_table, study_table
from fpik_pin.metrics import SETTLING_POINTS, summary
from fpik_pin.tracking import TrackResult

_STUDY_SECTIONS = {
    SINGULAR: (
        "6-DoF arm, forced crossing",
        "Both models with q7 = 0.5 rad and q8 = 0.4 rad locked (6 DoF, so the IK solutions are "
        "isolated and a tracking solver cannot steer around the singular pose). The exact arm "
        "follows a straight joint path through a configuration where the sixth singular value of "
        "its Jacobian is ~2e-10 (found numerically, `fpik_pin.experiments.singularity`), reached at "
        "s = 0.5; the targets are its exact poses, so every target is reachable. On a 6-DoF arm "
        "det(J J̆ᵀ) = det J · det J̆, so the normalized det is ±1 and there is no fold apart from "
        "the singular pose itself.",
    ),
    SINGULAR_8DOF: (
        "the redundant 8-DoF arm, straight joint path",
        "The same construction on the unlocked arm (σ6 ≈ 9e-10 at s = 0.5). With 8 joints for a "
        "6-dim task a solver need not follow the generating joint path, and none does: the "
        "columns below are measured along each solver's own path.",
    ),
    SINGULAR_8DOF_OWN: (
        "the redundant 8-DoF arm, the solvers' own path through the singular pose",
        "A joint path through the same singular pose whose every step lies in the row space of "
        "the nominal Jacobian (`singularity.row_space_path`): the path pinv, CGLS, DLS and the FPI "
        "take themselves when they track its exact poses, so they cannot steer around the pose "
        "(s from 0.25 to 0.75). "
        "det(J J̆ᵀ) is positive before s = 0.5 and changes sign there (the singular pose is also "
        "a zero of det(J J̆ᵀ)), nowhere else.",
    ),
    FOLD_8DOF: (
        "the redundant 8-DoF arm, the solvers' own path through a model-mismatch fold",
        "The same construction through a fold point (`singularity.Q_FOLD_8DOF`, s from 0.25 to "
        "0.75): det(J J̆ᵀ) = 0 at "
        "s = 0.5 while σ6 of both Jacobians stays ≥ 0.02 along the whole path. No singular pose is "
        "near: any jump here is caused by the mismatch between the models.",
    ),
}


def after_crossing(result: TrackResult) -> tuple[float, float]:
    """Max position [m] and orientation [rad] errors after the path's singular point."""
    mask = result.s > S_MID
    if not np.any(mask):
        return float("nan"), float("nan")
    return float(result.position_error[mask].max()), float(result.orientation_error[mask].max())


def scenario_table(results: Mapping[RunSpec, TrackResult], key: str) -> str:
    """Markdown table of every rival on one scenario."""
    rows = [
        "| solver | status | pos RMS [m] | pos max [m] | ori RMS [rad] | ori max [rad] | peak joint step [rad] | measurements | wall [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for spec, r in results.items():
        if spec.scenario != key:
            continue
        m = summary(r)
        rows.append(
            f"| {spec.label} | {m['status']} | {fmt(m['position_rms'])} | {fmt(m['position_max'])} | "
            f"{fmt(m['orientation_rms'])} | {fmt(m['orientation_max'])} | {fmt(m['peak_joint_step'])} | "
            f"{m['measurements']} | {m['wall_time']:.2f} |"
        )
    return "\n".join(rows)


def main_table(results: Mapping[RunSpec, TrackResult]) -> str:
    """Solvers × scenarios: steady-state RMS position error [m] (and the singular run's peak step)."""
    keys = [*SCENARIOS, *STUDIES]
    by = {(spec.scenario, spec.label): r for spec, r in results.items()}
    head = (
        "| solver | "
        + " | ".join(f"{k} pos RMS [m]" for k in keys)
        + " | "
        + " | ".join(f"{k}: peak step [rad]" for k in STUDIES)
        + " |"
    )
    rows = [head, "|---" * (len(keys) + len(STUDIES) + 1) + "|"]
    for label in RIVALS:
        cells = []
        for key in keys:
            r = by.get((key, label))
            cells.append(fmt(summary(r)["position_rms"]) if r is not None else "n/a")
        for key in STUDIES:
            r = by.get((key, label))
            cells.append(fmt(float(r.joint_steps.max())) if r is not None and len(r.q) else "n/a")
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def render(
    results: Mapping[RunSpec, TrackResult],
    *,
    eigen: tuple[np.ndarray, np.ndarray] | None,
    figures: Mapping[str, str],
    header: Mapping[str, Any],
    studies: Mapping[str, StudyAnalysis] | None = None,
) -> str:
    """The whole report.md text (``studies``: :func:`analyse_studies`, computed if not given)."""
    return render_header(header) + render_body(
        results, eigen=eigen, figures=figures, studies=studies
    )


def render_header(header: Mapping[str, Any]) -> str:
    """The report's title and header lines (how, where and how fast it was made)."""
    lines = [
        "# fpik_pin: reproduction of Section 4",
        "",
        f"- date: {header.get('date')}",
        f"- machine: {header.get('machine')}",
        f"- command: `{header.get('command')}`",
        f"- versions: {header.get('versions')}",
        f"- grid: s from 0 with resolution 1e-3, {header.get('grid_points')} points (the two "
        "row-space paths: s from 0.25 to 0.75)"
        + (
            " (QUICK RUN: shortened trajectories; the verdicts below are for these short runs "
            "and can differ from the full run's)"
            if header.get("quick")
            else ""
        ),
        f"- steady-state numbers leave out the first {SETTLING_POINTS} grid points (the initial relaxation)",
        "- every run: the nominal model's Jacobian only, one measurement of the exact arm per iteration, "
        "60 iterations at the first 10 grid points then 10",
        f"- total wall time: {header.get('wall_time', 0.0):.1f} s (load average "
        f"{header.get('load', 'n/a')}; with another job on the cores the wall time grows)",
    ]
    if header.get("timing"):
        lines.append(f"- time: {header['timing']}")
    return "\n".join(lines) + "\n"


def render_body(
    results: Mapping[RunSpec, TrackResult],
    *,
    eigen: tuple[np.ndarray, np.ndarray] | None,
    figures: Mapping[str, str],
    studies: Mapping[str, StudyAnalysis] | None = None,
) -> str:
    """The report after its header: claims, tables, studies (see :func:`render`)."""
    if studies is None:
        studies = analyse_studies(results)
    lines = [
        "",
        "## Claims of Section 4",
        "",
        "Each verdict follows from the criterion next to it; the criteria were fixed before the "
        "runs and live in one place (`fpik_pin.experiments.criteria`). Outcomes: "
        + ", ".join(f"**{o}**" for o in crit.OUTCOMES)
        + " (true on every possible run, so not a test of the method).",
        "",
        "| claim | our numbers | cause of the jumps | criterion | verdict |",
        "|---|---|---|---|---|",
    ]
    for c in claims(results, eigen, studies):
        lines.append(
            f"| {c.text} | {c.evidence} | {c.cause or '-'} | {c.criterion} | **{c.verdict}** |"
        )
    lines += ["", "## All solvers at a glance", "", main_table(results)]
    warned = [(spec, r.warnings) for spec, r in results.items() if r.warnings]
    lines += ["", "## Warnings", ""]
    if warned:
        lines += [
            "Runs that finished but show signs of trouble (`fpik_pin.tracking.run_warnings`):",
            "",
        ]
        lines += [f"- `{spec.name}`: " + "; ".join(ws) for spec, ws in warned]
    else:
        lines.append("No run shows error growth, joint wind-up or a joint beyond its limits.")
    lines += ["", "## Solvers", ""]
    lines += [f"- `{label}`: {RIVAL_NOTES[label]}" for label in RIVALS]
    for key, sc in SCENARIOS.items():
        lines += [
            "",
            f"## {key}: {sc.title} (Section {sc.section})",
            "",
            scenario_table(results, key),
        ]
        figs = [f"[{name}]({name})" for name in figures.get(key, [])]
        if figs:
            lines += ["", "Figures: " + ", ".join(figs)]
    lines += [
        "",
        "## Singularity studies",
        "",
        "Every column is measured along each solver's OWN joint path q_k (grid points after their "
        "iterations), with J the exact arm's and J̆ the nominal model's frame Jacobian: σ6 (the "
        "smallest task singular value [m/rad]), det(J J̆ᵀ) / sqrt(det(J Jᵀ) det(J̆ J̆ᵀ)) (scale-free; "
        "on the redundant arm the signed product of the cosines of the angles between null(J) and "
        "null(J̆)), the smallest real part of the eigenvalues of J J̆⁺ (at or below 0 the "
        "measured-feedback iteration e ← (I - J J̆⁺) e of the nominal-Jacobian solvers repels), "
        "and the largest principal angle between null(J) and null(J̆). J serves this analysis "
        "only (`fpik_pin.experiments.pathdiag`); no solver sees it.",
        "",
        "A jump's cause is the first of these rules that holds (`fpik_pin.experiments.criteria`):",
        "",
        *[f"{i}. **{cause}**: {rule}" for i, (cause, rule) in enumerate(crit.cause_rules(), 1)],
    ]
    for key in STUDIES:
        title, text = _STUDY_SECTIONS[key]
        lines += ["", f"### {key}: {title}", "", text]
        analysis = studies.get(key)
        if analysis is not None:
            lines += [
                "",
                study_table(analysis),
                "",
                f"Jumps (steps above {analysis.threshold:.2g} rad) and the numbers that decide "
                "their cause (over the approach):",
                "",
                jump_table(analysis),
            ]
        figs = [f"[{name}]({name})" for name in figures.get(key, [])]
        if figs:
            lines += ["", "Figures: " + ", ".join(figs)]
    if eigen is not None:
        lo, hi = eigen
        lines += [
            "",
            "## Fig. 19: eigenvalues of J̆ᵀ(q) J(q) along S5",
            "",
            f"min Re λ ranges over [{fmt(float(lo.min()))}, {fmt(float(lo.max()))}], max Re λ over "
            f"[{fmt(float(hi.min()))}, {fmt(float(hi.max()))}] m². J (the exact Jacobian) is used for "
            "this diagnostic only.",
        ]
    return "\n".join(lines) + "\n"


__all__ = [
    "Claim",
    "after_crossing",
    "analyse_studies",
    "claims",
    "excursion",
    "render",
    "render_body",
    "render_header",
    "scenario_table",
]
