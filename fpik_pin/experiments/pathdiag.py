"""Diagnostics along a solver's own joint path, and the cause of each jump it takes.

Analysis only (any numpy.linalg is fine here: no solver runs this). At every grid point q_k of
a run, with J the exact arm's and J̆ the nominal model's frame Jacobian (6 × n,
LOCAL_WORLD_ALIGNED):

* σ6(J), σ6(J̆): the smallest task singular values [m/rad, mixed units];
* det(J J̆ᵀ) normalized by sqrt(det(J Jᵀ) det(J̆ J̆ᵀ)): scale-free, ±1 on a 6-DoF arm, and on a
  redundant arm the signed product of the cosines of the principal angles between null(J) and
  null(J̆); it crosses 0 exactly where a vector of row(J̆) lies in null(J): the model-mismatch
  fold where a solver stepping in row(J̆) must move infinitely fast;
* min Re λ(J J̆⁺): at 0 or below the measured-feedback iteration e ← (I - J J̆⁺) e of pinv, CGLS
  or DLS is locally repelling (the eigenvalues do not depend on the units of the rows);
* the largest principal angle between null(J) and null(J̆) [deg] (NaN on a 6-DoF arm).

:func:`find_jumps` splits a run's joint steps into jumps and :func:`classify` names each jump's
cause by the rules of :mod:`~fpik_pin.experiments.criteria`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fpik_pin.experiments import criteria as crit
from fpik_pin.robot import Robot
from fpik_pin.tracking import TrackResult


@dataclass(frozen=True)
class PathDiagnostics:
    """Per grid point diagnostics of one joint path (arrays of shape (K,))."""

    sigma_exact: np.ndarray
    sigma_nominal: np.ndarray
    det_normalized: np.ndarray
    min_re_eig: np.ndarray
    null_angle_deg: np.ndarray


def jacobians(robot: Robot, q_path: np.ndarray) -> np.ndarray:
    """Frame Jacobians (K, 6, n) of ``robot`` along a joint path (K, n)."""
    return np.array([robot.jacobian6(q) for q in q_path]).reshape(len(q_path), 6, robot.nq)


def path_diagnostics(nominal: Robot, exact: Robot, q_path: np.ndarray) -> PathDiagnostics:
    """The diagnostics of the module docstring at every configuration of ``q_path``."""
    q_path = np.asarray(q_path, dtype=float).reshape(-1, nominal.nq)
    if not len(q_path):
        empty = np.zeros(0)
        return PathDiagnostics(empty, empty, empty, empty, empty)
    J, Jn = jacobians(exact, q_path), jacobians(nominal, q_path)
    _, sJ, VJ = np.linalg.svd(J)
    _, sN, VN = np.linalg.svd(Jn)
    cross = np.linalg.det(J @ np.swapaxes(Jn, 1, 2))
    scale = np.sqrt(np.prod(sJ, axis=1) ** 2 * np.prod(sN, axis=1) ** 2)
    ndet = np.divide(cross, scale, out=np.zeros_like(cross), where=scale > 0)
    eig = np.linalg.eigvals(J @ np.linalg.pinv(Jn))
    n = nominal.nq
    if n > 6:
        cos = np.linalg.svd(VJ[:, 6:] @ np.swapaxes(VN[:, 6:], 1, 2), compute_uv=False)
        angle = np.degrees(np.arccos(np.clip(cos.min(axis=1), -1.0, 1.0)))
    else:
        angle = np.full(len(q_path), np.nan)
    return PathDiagnostics(sJ[:, -1], sN[:, -1], ndet, eig.real.min(axis=1), angle)


@dataclass(frozen=True)
class Jump:
    """One jump of a run and why it happened.

    Attributes:
        start, peak, end: Grid indices of the first, the largest and the last jump step.
        s: s at the largest step. step: its largest joint change [rad].
        cause: One of :data:`~fpik_pin.experiments.criteria.CAUSES`.
        sigma_exact, sigma_model: Smallest σ6 of J and of the solver's model in the approach.
        min_re_eig: Smallest min Re λ(J J̆⁺) in the approach (NaN when the model is not J̆).
        null_angle_deg: Largest null(J)-null(J̆) angle in the approach [deg].
        travel: max |q - q0| after the jump [rad].
        error_before, error_after: Position error before and after the jump [m].
    """

    start: int
    peak: int
    end: int
    s: float
    step: float
    cause: str
    sigma_exact: float
    sigma_model: float
    min_re_eig: float
    null_angle_deg: float
    travel: float
    error_before: float
    error_after: float

    def evidence(self) -> str:
        """The deciding numbers, one line."""
        parts = [
            f"{name} ≥ {value:.2g}"
            for name, value in (("σ6(J)", self.sigma_exact), ("σ6(model)", self.sigma_model))
            if not np.isnan(value)
        ]
        if not np.isnan(self.min_re_eig):
            parts.append(f"min Re λ(J J̆⁺) down to {self.min_re_eig:+.2g}")
        if not np.isnan(self.null_angle_deg):
            parts.append(f"null-space angle up to {self.null_angle_deg:.0f}°")
        parts.append(f"|q - q0| {self.travel:.2g} rad")
        parts.append(f"error {self.error_before:.2g} → {self.error_after:.2g} m")
        return ", ".join(parts)


def jump_threshold(q_generating: np.ndarray) -> float:
    """The jump threshold [rad]: JUMP_FACTOR × the generating path's largest grid step."""
    steps = np.abs(np.diff(np.asarray(q_generating, dtype=float), axis=0)).max(axis=1)
    return crit.JUMP_FACTOR * float(steps.max()) if steps.size else np.inf


def find_jumps(steps: np.ndarray, threshold: float) -> list[tuple[int, int, int]]:
    """(start, peak, end) grid indices of each run of consecutive steps above ``threshold``."""
    big = np.flatnonzero(np.asarray(steps) > threshold)
    if not big.size:
        return []
    groups = np.split(big, np.flatnonzero(np.diff(big) > 1) + 1)
    return [(int(g[0]), int(g[np.argmax(steps[g])]), int(g[-1])) for g in groups]


def classify(
    result: TrackResult,
    diag: PathDiagnostics,
    threshold: float,
    model: str,
) -> list[Jump]:
    """Every jump of a run with its cause (rules tested in the order of criteria.CAUSES).

    Args:
        result: The run.
        diag: :func:`path_diagnostics` of ``result.q``.
        threshold: Jump threshold [rad] (:func:`jump_threshold`).
        model: What the solver steps with: "nominal" (J̆), "exact" (J), or anything else
            (learned or unknown: its model is not recorded, so the fold rule does not apply).
    """
    steps = result.joint_steps
    jumps = []
    for start, peak, end in find_jumps(steps, threshold):
        lo = max(0, start - 1 - crit.JUMP_WINDOW)
        idx = np.arange(lo, peak) if peak > 0 else np.zeros(0, dtype=int)
        sig_e = float(diag.sigma_exact[idx].min()) if idx.size else np.nan
        own = diag.sigma_exact if model == "exact" else diag.sigma_nominal
        sig_m = float(own[idx].min()) if idx.size and model in ("nominal", "exact") else np.nan
        eig = float(diag.min_re_eig[idx].min()) if idx.size and model == "nominal" else np.nan
        angles = diag.null_angle_deg[idx]
        ang = float(np.nanmax(angles)) if np.any(np.isfinite(angles)) else np.nan
        travel = float(np.abs(result.q[end] - result.q0).max())
        before = float(result.position_error[start - 1]) if start > 0 else 0.0
        after = float(result.position_error[end])
        sigmas = [v for v in (sig_e, sig_m) if not np.isnan(v)]
        if sigmas and min(sigmas) < crit.SIGMA_SINGULAR:
            cause = crit.SINGULAR_POSE
        elif not np.isnan(eig) and eig <= crit.FOLD_EIG:
            cause = crit.FOLD
        elif travel > crit.WINDUP_TRAVEL:
            cause = crit.WIND_UP
        elif after <= crit.BRANCH_ERROR_FACTOR * max(before, 1e-12):
            cause = crit.BRANCH_SWITCH
        else:
            cause = crit.UNCLASSIFIED
        jumps.append(
            Jump(
                start,
                peak,
                end,
                float(result.s[peak]),
                float(steps[peak]),
                cause,
                sig_e,
                sig_m,
                eig,
                ang,
                travel,
                before,
                after,
            )
        )
    return jumps


__all__ = [
    "Jump",
    "PathDiagnostics",
    "classify",
    "find_jumps",
    "jacobians",
    "jump_threshold",
    "path_diagnostics",
]
