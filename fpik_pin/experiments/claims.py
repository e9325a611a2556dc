"""The claims of Section 4 checked against the runs: :class:`Claim`, :func:`claims`.

Each claim's verdict follows from its criterion (:mod:`fpik_pin.experiments.criteria`), its
evidence is our numbers; the singularity claims come from the per-study analysis
(:mod:`fpik_pin.experiments.study`). Computed from :class:`~fpik_pin.tracking.TrackResult`
objects alone, fresh or loaded; :mod:`fpik_pin.experiments.report` prints them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from concurrent.futures import Executor
from dataclasses import dataclass

import numpy as np

from fpik_pin.experiments import criteria as crit
from fpik_pin.experiments.runs import (
    FOLD_8DOF,
    SINGULAR,
    SINGULAR_8DOF,
    SINGULAR_8DOF_OWN,
    STUDIES,
    RunSpec,
    cached_arm,
)
from fpik_pin.experiments.study import StudyAnalysis, analyse, diagnostics_of, singularity_claim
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


def fmt(x: float) -> str:
    """A number as the report prints it: 3 significant digits, ``n/a`` for None or NaN."""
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
                f"position error {fmt(start)} m at q_ini before any iteration, {fmt(e0)} m after "
                f"the 60 iterations of s = 0, {fmt(e_end)} m at the end ({when} of the latter); "
                f"orientation error at the end {fmt(float(s1.orientation_error[-1]))} rad",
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
                f"orientation RMS {fmt(o_rms)} rad after the first {SETTLING_POINTS} grid points, "
                f"{fmt(o_end)} rad at the end",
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
                f"orientation RMS {fmt(o2)} rad vs {fmt(o1)} rad in S1 (ratio {fmt(o2 / o1)}); "
                f"position RMS {fmt(p2)} m vs {fmt(p1)} m (ratio {fmt(p2 / p1)})",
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
                f"q7/q8 excursion {fmt(m3)} rad vs {fmt(m1)} rad in S1; position RMS {fmt(p3)} m "
                f"vs {fmt(p1)} m in S1",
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
                f"position RMS {fmt(p5)} m vs {fmt(p4)} m in S4 (ratio {fmt(p5 / p4)}); q7/q8 "
                f"excursion {fmt(m5)} rad vs {fmt(m4)} rad",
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
                f"status {s5.status}; final error {fmt(float(s5.position_error[-1]))} m vs initial "
                f"{fmt(float(s5.position_error[0]))} m; max abs(min Re λ) = "
                f"{fmt(float(np.max(np.abs(lo))))}, max Re λ in [{fmt(float(hi.min()))}, "
                f"{fmt(float(hi.max()))}] m²; J̆ᵀJ is {s5.q.shape[1]}×{s5.q.shape[1]} of rank ≤ "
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


__all__ = ["Claim", "analyse_studies", "claims", "excursion", "fmt"]
