"""The reproduction report: tables of every run and a verdict on each claim of Section 4.

Everything here is computed from :class:`~fpik_pin.tracking.TrackResult` objects (fresh or
loaded from the saved ``.npz`` files), so the report can be rebuilt without rerunning.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fpik_pin.experiments.runs import (
    RIVAL_NOTES,
    RIVALS,
    SINGULAR,
    SINGULAR_8DOF,
    STUDIES,
    RunSpec,
    arms,
    cached_arm,
)
from fpik_pin.experiments.scenarios import SCENARIOS
from fpik_pin.experiments.singularity import S_MID, path_sigma6
from fpik_pin.metrics import SETTLING_POINTS, summary
from fpik_pin.tracking import TrackResult

#: "The initial error relaxes": the final error is below this fraction of the initial one.
RELAX_FRACTION = 0.1
#: "q7, q8 blocked": their excursion is below this fraction of the unweighted run's.
BLOCKED_FRACTION = 0.1
#: "Tracking stays good": RMS position error at most this factor above the unweighted run's.
GOOD_TRACKING_FACTOR = 2.0
#: "The orientation error is small": RMS below this [rad] (0.57°).
SMALL_ORIENTATION = 1e-2
#: "min Re λ ≈ 0": |min Re λ| below this fraction of max Re λ.
ZERO_EIG_FRACTION = 1e-10
#: "No jump": the FPI's peak joint step below this fraction of the inversion solvers' smallest.
NO_JUMP_FRACTION = 0.1
INVERSION_BASED = ("pinv", "dls", "svd", "fpi-krylov")


@dataclass
class Claim:
    """One claim of the paper and what our runs say about it."""

    text: str
    evidence: str
    verdict: str  # "confirmed", "not confirmed", "partly"


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    return f"{x:.3g}"


def excursion(result: TrackResult, joints: tuple[int, ...]) -> float:
    """Max |q_i(s) - q_i(0⁻)| over the run for the given 0-based joints [rad]."""
    return float(np.abs(result.q[:, list(joints)] - result.q0[list(joints)]).max())


def claims(
    results: Mapping[RunSpec, TrackResult], eigen: tuple[np.ndarray, np.ndarray] | None
) -> list[Claim]:
    """The claims of Section 4 checked against the runs (paper FPI, label "fpi")."""
    by = {(spec.scenario, spec.label): r for spec, r in results.items()}
    out: list[Claim] = []
    s1, s2, s3, s4, s5 = (by.get((k, "fpi")) for k in ("S1", "S2", "S3", "S4", "S5"))
    if s1 is not None:
        start = float(np.linalg.norm(cached_arm("exact").pose12(s1.q0)[9:] - s1.targets[0, 9:]))
        e0, e_end = float(s1.position_error[0]), float(s1.position_error[-1])
        below = np.flatnonzero(s1.position_error < RELAX_FRACTION * e0)
        when = (
            f"below {RELAX_FRACTION:g}× after {below[0]} grid points"
            if below.size
            else "never below"
        )
        ok = e_end < RELAX_FRACTION * e0
        out.append(
            Claim(
                "S1: the inevitable initial tracking error rapidly decreases (Figs. 3, 4)",
                f"position error {_fmt(start)} m at q_ini before any iteration, {_fmt(e0)} m after "
                f"the 60 iterations of s = 0, {_fmt(e_end)} m at the end ({when} of the latter); "
                f"orientation error at the end {_fmt(float(s1.orientation_error[-1]))} rad",
                "confirmed" if ok else ("partly" if e_end < e0 else "not confirmed"),
            )
        )
    if s1 is not None:
        o_rms = summary(s1)["orientation_rms"]
        o_end = float(s1.orientation_error[-1])
        out.append(
            Claim(
                "S1: the orientation error is small, too (Fig. 4)",
                f"orientation RMS {_fmt(o_rms)} rad after the first {SETTLING_POINTS} grid points, "
                f"{_fmt(o_end)} rad at the end (criterion for 'small': RMS below "
                f"{SMALL_ORIENTATION:g} rad)",
                "confirmed" if o_rms < SMALL_ORIENTATION else "not confirmed",
            )
        )
    if s1 is not None and s2 is not None:
        o1, o2 = summary(s1)["orientation_rms"], summary(s2)["orientation_rms"]
        out.append(
            Claim(
                "S2: F_ii = 0.5 (i = 1..9) degrades the orientation precision (Fig. 7)",
                f"orientation RMS {_fmt(o2)} rad vs {_fmt(o1)} rad in S1 (ratio {_fmt(o2 / o1)})",
                "confirmed" if o2 > o1 else "not confirmed",
            )
        )
    if s1 is not None and s3 is not None:
        m1, m3 = excursion(s1, (6, 7)), excursion(s3, (6, 7))
        p1, p3 = summary(s1)["position_rms"], summary(s3)["position_rms"]
        blocked = m3 < BLOCKED_FRACTION * m1
        good = p3 <= GOOD_TRACKING_FACTOR * p1
        out.append(
            Claim(
                "S3: W_77 = W_88 = 0.01 blocks q7 and q8 while the tracking stays good (Figs. 9, 10)",
                f"q7/q8 excursion {_fmt(m3)} rad vs {_fmt(m1)} rad in S1 (criterion: below "
                f"{BLOCKED_FRACTION:g}×); position RMS {_fmt(p3)} m vs {_fmt(p1)} m in S1 "
                f"(criterion for 'good': at most {GOOD_TRACKING_FACTOR:g}× S1's)",
                "confirmed"
                if blocked and good
                else ("partly" if blocked or good else "not confirmed"),
            )
        )
    if s4 is not None and s5 is not None:
        p4, p5 = summary(s4)["position_rms"], summary(s5)["position_rms"]
        m4, m5 = excursion(s4, (6, 7)), excursion(s5, (6, 7))
        out.append(
            Claim(
                "S5: reducing q7, q8 on a trajectory generated by them degrades precision (Figs. 16, 17)",
                f"position RMS {_fmt(p5)} m vs {_fmt(p4)} m in S4; q7/q8 excursion {_fmt(m5)} rad vs {_fmt(m4)} rad",
                "confirmed" if p5 > p4 and m5 < m4 else "not confirmed",
            )
        )
    if s5 is not None and eigen is not None:
        lo, hi = eigen
        stable = (
            s5.ok
            and bool(np.all(np.isfinite(s5.q)))
            and float(s5.position_error[-1]) < float(s5.position_error[0])
        )
        zero = float(np.max(np.abs(lo))) < ZERO_EIG_FRACTION * float(np.min(hi))
        out.append(
            Claim(
                "S5: the algorithm stays stable and convergent while min Re λ(J̆ᵀJ) ≈ 0 (Figs. 18, 19)",
                f"status {s5.status}; max abs(min Re λ) = {_fmt(float(np.max(np.abs(lo))))}, max Re λ in "
                f"[{_fmt(float(hi.min()))}, {_fmt(float(hi.max()))}] m². Note: J̆ᵀJ is 8×8 of rank ≤ 6, "
                "so two eigenvalues are always 0: min Re λ ≈ 0 holds on every trajectory",
                "confirmed" if stable and zero else "not confirmed",
            )
        )
    for key in STUDIES:
        claim = _singularity_claim(key, {lab: r for (k, lab), r in by.items() if k == key})
        if claim is not None:
            out.append(claim)
    return out


_STUDY_TEXT = {
    SINGULAR: "Singularity (6-DoF, forced crossing): inversion-based solvers jump near a "
    "singularity, the FPI does not",
    SINGULAR_8DOF: "Singularity (redundant 8-DoF arm): inversion-based solvers jump near a "
    "singularity, the FPI does not",
}


_STUDY_SECTIONS = {
    SINGULAR: (
        "6-DoF arm, forced crossing",
        "Both models with q7 = 0.5 rad and q8 = 0.4 rad locked (6 DoF, so the IK solutions are "
        "isolated and a tracking solver cannot steer around the singular pose). The exact arm "
        "follows a straight joint path through a configuration where the sixth singular value of "
        "its Jacobian is ~2e-10 (found numerically, `fpik_pin.experiments.singularity`), reached at "
        "s = 0.5; the targets are its exact poses, so every target is reachable. The last two "
        "columns give the smallest σ6 of the exact arm and of the nominal model along each "
        "solver's own joint path.",
    ),
    SINGULAR_8DOF: (
        "the redundant 8-DoF arm",
        "The same construction on the unlocked arm (σ6 ≈ 9e-10 at s = 0.5). With 8 joints for a "
        "6-dim task a solver need not follow the generating joint path: the σ6 columns show how "
        "close each solver's own path comes to a singular pose. Jumps here are switches to "
        "another branch of the self-motion manifold.",
    ),
}


def _singularity_claim(key: str, runs: Mapping[str, TrackResult]) -> Claim | None:
    if "fpi" not in runs or not any(k in runs for k in INVERSION_BASED):
        return None
    fpi_step = float(runs["fpi"].joint_steps.max())
    inv = {k: runs[k] for k in INVERSION_BASED if k in runs and len(runs[k].q)}
    peaks = {k: float(r.joint_steps.max()) for k, r in inv.items()}
    where = {k: float(r.s[int(np.argmax(r.joint_steps))]) for k, r in inv.items()}
    smallest = min(peaks.values())
    return Claim(
        _STUDY_TEXT[key],
        f"peak joint step per grid point: FPI {_fmt(fpi_step)} rad; "
        + ", ".join(f"{k} {_fmt(v)} (at s = {where[k]:.3f})" for k, v in peaks.items())
        + f" rad (the path crosses the singular pose at s = {S_MID}); criterion: FPI below "
        f"{NO_JUMP_FRACTION:g}× the smallest of them; FPI max position error after the crossing "
        f"{_fmt(after_crossing(runs['fpi'])[0])} m",
        "confirmed" if fpi_step < NO_JUMP_FRACTION * smallest else "not confirmed",
    )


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


def singularity_table(results: Mapping[RunSpec, TrackResult], key: str = SINGULAR) -> str:
    """Markdown table of a singularity study, with σ6 along each solver's own joint path."""
    nominal, exact = arms(key)
    rows = [
        "| solver | status | peak joint step [rad] | at s | max pos error after crossing [m] | "
        "max ori error after [rad] | pos RMS [m] | min σ6 exact on its path | min σ6 nominal on its path |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for spec, r in results.items():
        if spec.scenario != key or not len(r.q):
            continue
        pe, oe = after_crossing(r)
        k = int(np.argmax(r.joint_steps))
        se, sn = path_sigma6(exact, r.q), path_sigma6(nominal, r.q)
        rows.append(
            f"| {spec.label} | {r.status} | {_fmt(float(r.joint_steps[k]))} | {r.s[k]:.3f} | {_fmt(pe)} | "
            f"{_fmt(oe)} | {_fmt(summary(r)['position_rms'])} | {_fmt(float(se.min()))} | "
            f"{_fmt(float(sn.min()))} |"
        )
    return "\n".join(rows)


def render(
    results: Mapping[RunSpec, TrackResult],
    *,
    eigen: tuple[np.ndarray, np.ndarray] | None,
    figures: Mapping[str, str],
    header: Mapping[str, Any],
) -> str:
    """The whole report.md text."""
    lines = [
        "# fpik_pin: reproduction of Section 4",
        "",
        f"- date: {header.get('date')}",
        f"- machine: {header.get('machine')}",
        f"- command: `{header.get('command')}`",
        f"- versions: {header.get('versions')}",
        f"- grid: s from 0 with resolution 1e-3, {header.get('grid_points')} points"
        + (
            " (QUICK RUN: shortened trajectories; the verdicts below are for these short runs "
            "and can differ from the full run's)"
            if header.get("quick")
            else ""
        ),
        f"- steady-state numbers leave out the first {SETTLING_POINTS} grid points (the initial relaxation)",
        "- every run: the nominal model's Jacobian only, one measurement of the exact arm per iteration, "
        "60 iterations at the first 10 grid points then 10",
        f"- total wall time: {header.get('wall_time', 0.0):.1f} s",
        "",
        "## Claims of Section 4",
        "",
        "| claim | our numbers | verdict |",
        "|---|---|---|",
    ]
    for c in claims(results, eigen):
        lines.append(f"| {c.text} | {c.evidence} | **{c.verdict}** |")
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
    lines += ["", "## Singularity studies"]
    for key in STUDIES:
        title, text = _STUDY_SECTIONS[key]
        lines += ["", f"### {key}: {title}", "", text, "", singularity_table(results, key)]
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
    "claims",
    "excursion",
    "render",
    "scenario_table",
    "singularity_table",
]
