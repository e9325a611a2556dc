"""The reproduction report: tables of every run and a verdict on each claim of Section 4.

Everything here is computed from :class:`~fpik_pin.tracking.TrackResult` objects (fresh or
loaded from the saved ``.npz`` files), so the report can be rebuilt without rerunning.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import numpy as np

from fpik_pin.experiments import criteria as crit
from fpik_pin.experiments.runs import (
    FOLD_8DOF,
    RIVAL_NOTES,
    RIVALS,
    SINGULAR,
    SINGULAR_8DOF,
    SINGULAR_8DOF_OWN,
    STUDIES,
    RunSpec,
    cached_arm,
)
from fpik_pin.experiments.scenarios import SCENARIOS
from fpik_pin.experiments.singularity import S_MID
from fpik_pin.experiments.study import (
    StudyAnalysis,
    analyse,
    diagnostics_of,
    jump_table,
    singularity_claim,
    study_table,
)
from fpik_pin.metrics import SETTLING_POINTS, summary
from fpik_pin.tracking import TrackResult


@dataclass
class Claim:
    """One claim of the paper and what our runs say about it.

    Attributes:
        key: Which criterion of ``criteria.CLAIM_CRITERIA`` decides it.
        text: The claim. evidence: our numbers. criterion: the rule, as printed.
        verdict: One of ``criteria.OUTCOMES``.
        cause: For the singularity claims, why the inversion-based solvers jump.
    """

    key: str
    text: str
    evidence: str
    verdict: str
    cause: str = ""

    @property
    def criterion(self) -> str:
        """The rule that decides the verdict (criteria.CLAIM_CRITERIA)."""
        return crit.CLAIM_CRITERIA[self.key]


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    return f"{x:.3g}"


def excursion(result: TrackResult, joints: tuple[int, ...]) -> float:
    """Max |q_i(s) - q_i(0⁻)| over the run for the given 0-based joints [rad]."""
    return float(np.abs(result.q[:, list(joints)] - result.q0[list(joints)]).max())


def analyse_studies(
    results: Mapping[RunSpec, TrackResult], executor: Executor | None = None
) -> dict[str, StudyAnalysis]:
    """:func:`~fpik_pin.experiments.study.analyse` of every singularity study in ``results``.

    The path diagnostics go to ``executor`` when given (they do not depend on it).
    """
    runs = {
        key: {spec.label: r for spec, r in results.items() if spec.scenario == key}
        for key in STUDIES
    }
    futures = {}
    if executor is not None:
        futures = {
            (key, label): executor.submit(diagnostics_of, key, r.q)
            for key, group in runs.items()
            for label, r in group.items()
        }
    out = {}
    for key, group in runs.items():
        if group:
            quick = bool(next(iter(group.values())).meta.get("quick", False))
            diags = {lab: futures[(key, lab)].result() for lab in group} if futures else None
            out[key] = analyse(key, group, quick, diags)
    return out


def claims(
    results: Mapping[RunSpec, TrackResult],
    eigen: tuple[np.ndarray, np.ndarray] | None,
    studies: Mapping[str, StudyAnalysis] | None = None,
) -> list[Claim]:
    """The claims of Section 4 checked against the runs (paper FPI, label "fpi")."""
    by = {(spec.scenario, spec.label): r for spec, r in results.items()}
    out: list[Claim] = []
    s1, s2, s3, s4, s5 = (by.get((k, "fpi")) for k in ("S1", "S2", "S3", "S4", "S5"))
    if s1 is not None:
        start = float(np.linalg.norm(cached_arm("exact").pose12(s1.q0)[9:] - s1.targets[0, 9:]))
        e0, e_end = float(s1.position_error[0]), float(s1.position_error[-1])
        below = np.flatnonzero(s1.position_error < crit.RELAX_FRACTION * e0)
        when = (
            f"below {crit.RELAX_FRACTION:g}× after {below[0]} grid points"
            if below.size
            else "never below"
        )
        ok = e_end < crit.RELAX_FRACTION * e0
        out.append(
            Claim(
                "S1-relax",
                "S1: the inevitable initial tracking error rapidly decreases (Figs. 3, 4)",
                f"position error {_fmt(start)} m at q_ini before any iteration, {_fmt(e0)} m after "
                f"the 60 iterations of s = 0, {_fmt(e_end)} m at the end ({when} of the latter); "
                f"orientation error at the end {_fmt(float(s1.orientation_error[-1]))} rad",
                crit.CONFIRMED if ok else (crit.PARTLY if e_end < e0 else crit.NOT_CONFIRMED),
            )
        )
    if s1 is not None:
        o_rms = summary(s1)["orientation_rms"]
        o_end = float(s1.orientation_error[-1])
        out.append(
            Claim(
                "S1-orientation",
                "S1: the orientation error is small, too (Fig. 4)",
                f"orientation RMS {_fmt(o_rms)} rad after the first {SETTLING_POINTS} grid points, "
                f"{_fmt(o_end)} rad at the end",
                crit.CONFIRMED if o_rms < crit.SMALL_ORIENTATION else crit.NOT_CONFIRMED,
            )
        )
    if s1 is not None and s2 is not None:
        o1, o2 = summary(s1)["orientation_rms"], summary(s2)["orientation_rms"]
        p1, p2 = summary(s1)["position_rms"], summary(s2)["position_rms"]
        out.append(
            Claim(
                "S2-orientation",
                "S2: F_ii = 0.5 (i = 1..9) degrades the orientation precision (Fig. 7)",
                f"orientation RMS {_fmt(o2)} rad vs {_fmt(o1)} rad in S1 (ratio {_fmt(o2 / o1)}); "
                f"position RMS {_fmt(p2)} m vs {_fmt(p1)} m (ratio {_fmt(p2 / p1)})",
                crit.CONFIRMED if o2 >= crit.DEGRADE_FACTOR * o1 else crit.NOT_CONFIRMED,
            )
        )
    if s1 is not None and s3 is not None:
        m1, m3 = excursion(s1, (6, 7)), excursion(s3, (6, 7))
        p1, p3 = summary(s1)["position_rms"], summary(s3)["position_rms"]
        blocked = m3 < crit.BLOCKED_FRACTION * m1
        good = p3 <= crit.GOOD_TRACKING_FACTOR * p1
        out.append(
            Claim(
                "S3-block",
                "S3: W_77 = W_88 = 0.01 blocks q7 and q8 while the tracking stays good (Figs. 9, 10)",
                f"q7/q8 excursion {_fmt(m3)} rad vs {_fmt(m1)} rad in S1; position RMS {_fmt(p3)} m "
                f"vs {_fmt(p1)} m in S1",
                crit.CONFIRMED
                if blocked and good
                else (crit.PARTLY if blocked or good else crit.NOT_CONFIRMED),
            )
        )
    if s4 is not None and s5 is not None:
        p4, p5 = summary(s4)["position_rms"], summary(s5)["position_rms"]
        m4, m5 = excursion(s4, (6, 7)), excursion(s5, (6, 7))
        out.append(
            Claim(
                "S5-degrade",
                "S5: reducing q7, q8 on a trajectory generated by them degrades precision (Figs. 16, 17)",
                f"position RMS {_fmt(p5)} m vs {_fmt(p4)} m in S4 (ratio {_fmt(p5 / p4)}); q7/q8 "
                f"excursion {_fmt(m5)} rad vs {_fmt(m4)} rad",
                crit.CONFIRMED
                if p5 >= crit.DEGRADE_FACTOR * p4 and m5 < m4
                else crit.NOT_CONFIRMED,
            )
        )
    if s5 is not None and eigen is not None:
        lo, hi = eigen
        stable = (
            s5.ok
            and bool(np.all(np.isfinite(s5.q)))
            and float(s5.position_error[-1]) < float(s5.position_error[0])
        )
        zero = float(np.max(np.abs(lo))) < crit.ZERO_EIG_FRACTION * float(np.min(hi))
        structural = s5.q.shape[1] > crit.TASK_RANK
        if stable and zero:
            verdict = crit.TRIVIAL if structural else crit.CONFIRMED
        else:
            verdict = crit.NOT_CONFIRMED
        out.append(
            Claim(
                "S5-eigen",
                "S5: the algorithm stays stable and convergent while min Re λ(J̆ᵀJ) ≈ 0 (Figs. 18, 19)",
                f"status {s5.status}; final error {_fmt(float(s5.position_error[-1]))} m vs initial "
                f"{_fmt(float(s5.position_error[0]))} m; max abs(min Re λ) = "
                f"{_fmt(float(np.max(np.abs(lo))))}, max Re λ in [{_fmt(float(hi.min()))}, "
                f"{_fmt(float(hi.max()))}] m²; J̆ᵀJ is {s5.q.shape[1]}×{s5.q.shape[1]} of rank ≤ "
                f"{crit.TASK_RANK}",
                verdict,
            )
        )
    if studies is None:
        studies = analyse_studies(results)
    for key in STUDIES:
        analysis = studies.get(key)
        if analysis is None or "fpi" not in analysis.paths:
            continue
        evidence, cause, verdict = singularity_claim(analysis)
        out.append(Claim("singularity", _STUDY_TEXT[key], evidence, verdict, cause))
    return out


_CLAIM = "inversion-based solvers jump near a singularity, the FPI does not"
_STUDY_TEXT = {
    SINGULAR: f"Singularity (6-DoF, forced crossing): {_CLAIM}",
    SINGULAR_8DOF: f"Singularity (redundant 8-DoF arm, straight joint path): {_CLAIM}",
    SINGULAR_8DOF_OWN: f"Singularity (redundant 8-DoF arm, the solvers' own path through it): {_CLAIM}",
    FOLD_8DOF: f"Model-mismatch fold (redundant 8-DoF arm, no singular pose): {_CLAIM}",
}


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
            f"| {spec.label} | {m['status']} | {_fmt(m['position_rms'])} | {_fmt(m['position_max'])} | "
            f"{_fmt(m['orientation_rms'])} | {_fmt(m['orientation_max'])} | {_fmt(m['peak_joint_step'])} | "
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
            cells.append(_fmt(summary(r)["position_rms"]) if r is not None else "n/a")
        for key in STUDIES:
            r = by.get((key, label))
            cells.append(_fmt(float(r.joint_steps.max())) if r is not None and len(r.q) else "n/a")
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
            f"min Re λ ranges over [{_fmt(float(lo.min()))}, {_fmt(float(lo.max()))}], max Re λ over "
            f"[{_fmt(float(hi.min()))}, {_fmt(float(hi.max()))}] m². J (the exact Jacobian) is used for "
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
