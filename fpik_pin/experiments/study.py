"""The singularity studies analysed: diagnostics along each solver's own path, classified jumps.

For every study and solver, :func:`analyse` computes :mod:`~fpik_pin.experiments.pathdiag`'s
diagnostics along the solver's recorded joint path, finds its jumps and names their causes;
:func:`singularity_claim` turns that classification into the verdict on the paper's claim
"inversion-based solvers jump near a singularity, the FPI does not". Everything is recomputed
from saved :class:`~fpik_pin.tracking.TrackResult` objects.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from fpik_pin.experiments import criteria as crit
from fpik_pin.experiments.pathdiag import (
    Jump,
    PathDiagnostics,
    classify,
    jump_threshold,
    path_diagnostics,
)
from fpik_pin.experiments.runs import (
    FOLD_8DOF,
    RIVAL_MODEL,
    SINGULAR,
    SINGULAR_8DOF,
    SINGULAR_8DOF_OWN,
    arms,
    scenario_inputs,
)
from fpik_pin.experiments.singularity import (
    Q_FOLD_8DOF,
    Q_SINGULAR,
    Q_SINGULAR_8DOF,
    S_MID,
)
from fpik_pin.tracking import TrackResult

#: The configuration each study's generating path passes at s = S_MID.
MIDPOINTS = {
    SINGULAR: Q_SINGULAR,
    SINGULAR_8DOF: Q_SINGULAR_8DOF,
    SINGULAR_8DOF_OWN: Q_SINGULAR_8DOF,
    FOLD_8DOF: Q_FOLD_8DOF,
}


@dataclass
class SolverPath:
    """One solver on one study: its path's diagnostics and jumps."""

    label: str
    result: TrackResult
    diag: PathDiagnostics
    jumps: list[Jump]
    closest: float  # smallest |q - q_mid| on its path [rad]

    @property
    def causes(self) -> list[str]:
        """The distinct causes of its jumps, in the order of criteria.CAUSES."""
        found = {j.cause for j in self.jumps}
        return [c for c in crit.CAUSES if c in found]


@dataclass
class StudyAnalysis:
    """Every solver of one study."""

    key: str
    threshold: float
    generating: PathDiagnostics
    paths: dict[str, SolverPath] = field(default_factory=dict)


def diagnostics_of(key: str, q_path: np.ndarray) -> PathDiagnostics:
    """:func:`~fpik_pin.experiments.pathdiag.path_diagnostics` with a study's two models."""
    return path_diagnostics(*arms(key), q_path)


def analyse(
    key: str,
    runs: Mapping[str, TrackResult],
    quick: bool = False,
    diagnostics: Mapping[str, PathDiagnostics] | None = None,
) -> StudyAnalysis:
    """Diagnostics and classified jumps of every run (label -> result) of one study.

    ``diagnostics`` (label -> :func:`diagnostics_of` its path) are computed here when not given.
    """
    inputs = scenario_inputs(key, quick)
    threshold = jump_threshold(inputs["q_generating"])
    out = StudyAnalysis(key, threshold, diagnostics_of(key, inputs["q_generating"]))
    mid = MIDPOINTS[key]
    for label, r in runs.items():
        diag = diagnostics[label] if diagnostics else diagnostics_of(key, r.q)
        jumps = classify(r, diag, threshold, RIVAL_MODEL.get(label, "learned"))
        closest = float(np.linalg.norm(r.q - mid, axis=1).min()) if len(r.q) else np.nan
        out.paths[label] = SolverPath(label, r, diag, jumps, closest)
    return out


def _summary(p: SolverPath) -> str:
    if not p.jumps:
        return f"{p.label}: no jump (peak step {float(p.result.joint_steps.max()):.2g} rad)"
    big = max(p.jumps, key=lambda j: j.step)
    return (
        f"{p.label}: {len(p.jumps)} jump(s), {', '.join(p.causes)}; largest {big.step:.2g} rad at "
        f"s = {big.s:.3f} ({big.cause}: {big.evidence()})"
    )


def singularity_claim(analysis: StudyAnalysis) -> tuple[str, str, str]:
    """(evidence, cause, verdict) of the paper's singularity claim on one study.

    The cause names why the inversion-based solvers jump (or "no jump"); the verdict follows
    from it by ``criteria.CLAIM_CRITERIA["singularity"]``.
    """
    paths = analysis.paths
    inv = [paths[k] for k in crit.INVERSION_BASED if k in paths]
    fpi = paths.get("fpi")
    singular = [p for p in inv if crit.SINGULAR_POSE in p.causes]
    causes = sorted({c for p in inv for c in p.causes}, key=crit.CAUSES.index)
    cause = ", ".join(causes) if causes else "no jump"
    fpi_jumps = fpi is not None and bool(fpi.jumps)
    if fpi_jumps or not singular:
        verdict = crit.NOT_CONFIRMED
    elif len(singular) == len(inv):
        verdict = crit.CONFIRMED
    else:
        verdict = crit.PARTLY
    parts = [_summary(p) for p in ([fpi] if fpi else []) + inv]
    evidence = (
        f"jump: a grid step above {analysis.threshold:.2g} rad ({crit.JUMP_FACTOR:g}× the generating "
        "path's largest); " + "; ".join(parts)
    )
    return evidence, cause, verdict


def _f(x: float, spec: str = ".3g") -> str:
    return "n/a" if x is None or np.isnan(x) else format(x, spec)


def study_table(analysis: StudyAnalysis) -> str:
    """Markdown: per solver, its path's diagnostics and its jumps' causes."""
    rows = [
        "| solver | peak joint step [rad] | at s | jumps | causes | min σ6(J) on its path | "
        "min σ6(J̆) on its path | min det(J J̆ᵀ) normalized | min Re λ(J J̆⁺) | max null-space "
        "angle [deg] | closest to the s = 0.5 pose [rad] | max pos error after s = 0.5 [m] |",
        "|---" * 12 + "|",
    ]
    for label, p in analysis.paths.items():
        r, d = p.result, p.diag
        if not len(r.q):
            continue
        k = int(np.argmax(r.joint_steps))
        after = r.position_error[r.s > S_MID]
        rows.append(
            f"| {label} | {_f(float(r.joint_steps[k]))} | {r.s[k]:.3f} | {len(p.jumps)} | "
            f"{', '.join(p.causes) or '-'} | {_f(float(d.sigma_exact.min()))} | "
            f"{_f(float(d.sigma_nominal.min()))} | {_f(float(d.det_normalized.min()), '+.3g')} | "
            f"{_f(float(d.min_re_eig.min()), '+.3g')} | "
            f"{_f(float(np.nanmax(d.null_angle_deg)) if np.any(np.isfinite(d.null_angle_deg)) else np.nan, '.1f')} | "
            f"{_f(p.closest)} | {_f(float(after.max()) if after.size else np.nan)} |"
        )
    return "\n".join(rows)


def jump_table(analysis: StudyAnalysis) -> str:
    """Markdown: every jump of every solver with its cause and the deciding numbers."""
    rows = [
        "| solver | s | step [rad] | cause | σ6(J) | σ6(model) | min Re λ(J J̆⁺) | null-space "
        "angle [deg] | max abs(q - q0) [rad] | error before → after [m] |",
        "|---" * 10 + "|",
    ]
    for label, p in analysis.paths.items():
        for j in p.jumps:
            rows.append(
                f"| {label} | {j.s:.3f} | {j.step:.3g} | {j.cause} | {_f(j.sigma_exact)} | "
                f"{_f(j.sigma_model)} | {_f(j.min_re_eig, '+.3g')} | {_f(j.null_angle_deg, '.1f')} | "
                f"{j.travel:.3g} | {j.error_before:.2g} → {j.error_after:.2g} |"
            )
    if len(rows) == 2:
        rows.append("| (no jump) |" + " |" * 9)
    return "\n".join(rows)


__all__ = [
    "MIDPOINTS",
    "SolverPath",
    "StudyAnalysis",
    "analyse",
    "diagnostics_of",
    "jump_table",
    "singularity_claim",
    "study_table",
]
