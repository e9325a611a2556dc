"""Identification: weighted residuals of measured against predicted poses, and Levenberg-Marquardt.

Residual of one sample (``pose``: 6 rows, ``position``: the first 3)::

    r = [(p_measured - p_model) / σ_p,  log3(R_measured R_modelᵀ) / σ_r]

in the sensor's frame. Its Jacobian is exact: the position rows from the prediction's
derivative, the rotation rows through the Jacobian of log3 (``pin.Jlog3``). The step solves
min |J δ + r|² + λ |S δ|² (S: the columns' norms, Marquardt's scaling) by least squares on
J's QR factors, never by normal equations; λ starts at :data:`LAMBDA0`, nearly undamped, and
follows Nielsen's update from the ratio of the actual to the predicted decrease.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from fpik_pin.calibration.parameters import Parameterization

#: Initial damping, relative to the columns' squared norms.
LAMBDA0 = 1e-10
#: Largest damping before the iteration gives up improving.
LAMBDA_MAX = 1e12
#: Convergence: a scaled step shorter than this (relative to 1 + the scaled parameters).
STEP_TOL = 1e-14
#: Convergence: what is left to gain at the current linear rate is below this fraction of
#: the cost.
REMAINING_TOL = 1e-6
#: Stop (not converged) after this many accepted steps in a row that each lower the cost by
#: less than this fraction.
STALL_STEPS = 10
STALL_TOL = 1e-3
#: Geodesic acceleration on (see :func:`levenberg_marquardt`), its finite-difference step
#: (a fraction of the step) and the largest |acceleration| / |step| it is used at.
GEODESIC = True
GEODESIC_H = 0.1
GEODESIC_RATIO = 0.75
#: Convergence: a cost decrease below this fraction of the cost.
COST_TOL = 1e-12
#: Stationarity where the damping gives up: every column's cosine with the residuals,
#: |J_jᵀ r| / (|J_j| |r|), at most this (MINPACK's and scipy's gtol measure).
GRADIENT_TOL = 1e-8
#: Why a run stopped (:attr:`Fit.stop`): each name, whether it counts as converged, and what
#: it means.
STOPS: dict[str, tuple[bool, str]] = {
    "step": (True, "the step became negligible against the parameters"),
    "cost": (True, "the cost decrease became negligible (or the cost reached 0)"),
    "rate": (True, "what is left to gain at the current linear rate is negligible"),
    "gradient": (True, "no damped step lowers the cost, and the gradient is zero: a minimum"),
    "nothing": (True, "no parameter to fit"),
    "damping": (False, "no damped step lowers the cost, but the gradient is not zero: a stall"),
    "slow": (False, f"{STALL_STEPS} accepted steps in a row each gained too little"),
    "iterations": (False, "max_iter steps without meeting a convergence test"),
    "reweighting": (False, "the robust loss's refits ended before its weights settled"),
}


@dataclass
class Samples:
    """Measured data, validated (see :mod:`fpik_pin.calibration.data`).

    Attributes:
        q: Joint coordinates (N, nq).
        R: Measured rotations (N, 3, 3) (unused with ``measure="position"``).
        p: Measured positions (N, 3) [m].
        measure: ``"pose"`` or ``"position"``.
        sigma_position: Position noise std [m]. sigma_rotation: rotation noise std [rad].
    """

    q: np.ndarray
    R: np.ndarray
    p: np.ndarray
    measure: str
    sigma_position: float
    sigma_rotation: float

    @property
    def rows(self) -> int:
        """Residual rows per sample (6 or 3)."""
        return 6 if self.measure == "pose" else 3

    def subset(self, index: np.ndarray) -> Samples:
        """The samples at ``index``."""
        return Samples(
            self.q[index],
            self.R[index],
            self.p[index],
            self.measure,
            self.sigma_position,
            self.sigma_rotation,
        )


def _log3_rows(E: np.ndarray) -> np.ndarray:
    return np.array([pin.log3(e) for e in E]).reshape(-1, 3)


def residuals(param: Parameterization, x: np.ndarray, data: Samples) -> np.ndarray:
    """Weighted residuals, shape (N, rows)."""
    R, pos = param.predict(x, data.q)
    r_pos = (data.p - pos) / data.sigma_position
    if data.measure == "position":
        return r_pos
    E = np.einsum("nij,nkj->nik", data.R, R)
    return np.concatenate((r_pos, _log3_rows(E) / data.sigma_rotation), axis=1)


def residuals_and_jacobian(
    param: Parameterization, x: np.ndarray, data: Samples
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted residuals (N, rows) and their Jacobian (N, rows, P)."""
    R, pos, D = param.predict_with_jacobian(x, data.q)
    r_pos = (data.p - pos) / data.sigma_position
    J_pos = -D[:, :3] / data.sigma_position
    if data.measure == "position":
        return r_pos, J_pos
    E = np.einsum("nij,nkj->nik", data.R, R)
    r_rot = _log3_rows(E)
    # E' = E exp(-δθ): d log3 / dδθ = -Jlog3(E).
    JL = np.array([pin.Jlog3(e) for e in E]).reshape(-1, 3, 3)
    J_rot = -np.einsum("nij,njk->nik", JL, D[:, 3:]) / data.sigma_rotation
    r = np.concatenate((r_pos, r_rot / data.sigma_rotation), axis=1)
    return r, np.concatenate((J_pos, J_rot), axis=1)


def regressor(param: Parameterization, x: np.ndarray, data: Samples) -> np.ndarray:
    """The weighted derivative of the prediction alone, (N, rows, P).

    The residuals' Jacobian at zero residual (where Jlog3 is the identity), with the
    measurements ignored: what poses tell about the parameters, before anything is measured
    there (reference poses, candidate excitation poses).
    """
    _, _, D = param.predict_with_jacobian(x, data.q)
    J = D[:, : data.rows].copy()
    J[:, :3] /= data.sigma_position
    if data.rows == 6:
        J[:, 3:] /= data.sigma_rotation
    return J


@dataclass
class Fit:
    """How a Levenberg-Marquardt run went.

    Attributes:
        x: The parameters at the end (all P; only ``free`` ones changed).
        cost: ½|r|² at the end. cost0: at the start.
        iterations: Steps tried. stop: Which test ended the run (a name of :data:`STOPS`).
        history: The cost after each accepted step.
    """

    x: np.ndarray
    cost: float
    cost0: float
    iterations: int
    stop: str
    history: list[float] = field(default_factory=list)

    @property
    def converged(self) -> bool:
        """Whether the test that ended the run is a convergence test (:data:`STOPS`)."""
        return STOPS[self.stop][0]


def gradient_cosine(J: np.ndarray, r: np.ndarray) -> float:
    """max_j |J_jᵀ r| / (|J_j| |r|): 0 at a stationary point, whatever the scale (0 for r = 0)."""
    norms = np.linalg.norm(J, axis=0) * np.linalg.norm(r)
    g = np.abs(J.T @ r)
    cos = np.divide(g, norms, out=np.zeros_like(g), where=norms > 0)
    return float(np.max(cos, initial=0.0))


def levenberg_marquardt(
    param: Parameterization,
    x0: np.ndarray,
    data: Samples,
    free: Sequence[int],
    *,
    max_iter: int = 100,
    prior: np.ndarray | None = None,
    sample_weights: np.ndarray | None = None,
) -> Fit:
    """Minimizes ½|r(x)|² over the parameters ``free`` (the others stay at x0).

    With ``prior`` (P,) (inverse prior stds, 0 for none), r also holds the rows prior_j x_j:
    a Gaussian prior centred on the nominal model (Tikhonov regularization). With
    ``sample_weights`` (N,) (>= 0), sample i's rows are scaled by √w_i (a reweighted fit of
    :mod:`.robust`).
    """
    x = np.array(x0, dtype=float)
    free = list(free)
    w = None if prior is None else np.asarray(prior, dtype=float)[free]
    sw = None if sample_weights is None else np.sqrt(np.asarray(sample_weights, dtype=float))

    def stacked(x: np.ndarray) -> np.ndarray:
        r = residuals(param, x, data)
        r = (r if sw is None else r * sw[:, None]).reshape(-1)
        return r if w is None else np.concatenate((r, w * x[free]))

    def linearize(x: np.ndarray) -> tuple[np.ndarray, ...]:
        # J = Q R: the step depends on r only through Qᵀ r, so each damping trial solves a
        # (2P × P) problem instead of one as tall as the data.
        r, J = residuals_and_jacobian(param, x, data)
        if sw is not None:
            r, J = r * sw[:, None], J * sw[:, None, None]
        r, J = r.reshape(-1), J.reshape(r.size, -1)[:, free]
        if w is not None:
            r, J = np.concatenate((r, w * x[free])), np.vstack((J, np.diag(w)))
        P = J.shape[1]
        if J.shape[0] > P:  # the triangular factor of [J r] holds R and Qᵀ r
            T = np.linalg.qr(np.column_stack((J, r)), mode="r")
            R, Qr = T[:P, :P], T[:P, P]
        else:
            R, Qr = J, r
        return R, Qr, np.linalg.norm(J, axis=0), J, r

    R, Qr, scale, J, r = linearize(x)
    cost = 0.5 * float(r @ r)
    cost0 = cost
    scale[scale == 0] = 1.0
    lam, nu = LAMBDA0, 2.0
    slow, last_decrease = 0, 0.0
    history = [cost]
    stop = "iterations" if free else "nothing"
    it = 0
    while it < max_iter and free:
        it += 1
        A = np.vstack((R, np.diag(np.sqrt(lam) * scale)))
        zeros = np.zeros(len(free))
        step, *_ = np.linalg.lstsq(A, np.concatenate((-Qr, zeros)), rcond=None)
        predicted = 0.5 * (float(Qr @ Qr) - float(np.sum((Qr + R @ step) ** 2)))
        trial = x.copy()
        trial[free] += step
        if GEODESIC:
            # Geodesic acceleration (Transtrum & Sethna 2012): the residuals' second derivative
            # along the step, by one finite difference, bends the step along a curved valley.
            probe = x.copy()
            probe[free] += GEODESIC_H * step
            r_h = stacked(probe)
            curvature = (2.0 / GEODESIC_H) * ((r_h - r) / GEODESIC_H - J @ step)
            try:
                accel = -np.linalg.solve(A.T @ A, J.T @ curvature)
            except np.linalg.LinAlgError:
                accel = np.zeros_like(step)
            if np.linalg.norm(accel * scale) <= GEODESIC_RATIO * np.linalg.norm(step * scale):
                trial[free] += 0.5 * accel
        r_new = stacked(trial)
        cost_new = 0.5 * float(r_new @ r_new)
        small = np.linalg.norm(step * scale) <= STEP_TOL * (1.0 + np.linalg.norm(x[free] * scale))
        if np.isfinite(cost_new) and cost_new < cost:
            decrease = cost - cost_new
            # Nielsen's damping update from the gain ratio (actual / predicted decrease).
            rho = decrease / predicted if predicted > 0 else 0.0
            lam = max(lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), LAMBDA0)
            nu = 2.0
            x = trial
            cost = cost_new
            history.append(cost)
            if small or decrease <= COST_TOL * cost_new or cost == 0.0:
                stop = "step" if small else "cost"
                break
            # Linear convergence: the decreases shrink by `ratio` per step, so what is left
            # to gain is about decrease * ratio / (1 - ratio).
            ratio = decrease / last_decrease if last_decrease > 0 else 1.0
            last_decrease = decrease
            if ratio < 1.0 and decrease * ratio / (1.0 - ratio) <= REMAINING_TOL * cost:
                stop = "rate"
                break
            slow = slow + 1 if decrease <= STALL_TOL * cost_new else 0
            if slow >= STALL_STEPS:
                stop = "slow"  # creeping along a flat valley: not converged
                break
            R, Qr, scale, J, r = linearize(x)
            scale[scale == 0] = 1.0
        else:
            if small:
                stop = "step"
                break
            lam *= nu
            nu *= 2.0
            if lam > LAMBDA_MAX:
                # No damped step lowers the cost: a minimum only if the gradient vanishes.
                stop = "gradient" if gradient_cosine(J, r) <= GRADIENT_TOL else "damping"
                break
    return Fit(x, cost, cost0, it, stop, history)


__all__ = [
    "GRADIENT_TOL",
    "LAMBDA0",
    "STOPS",
    "Fit",
    "Samples",
    "gradient_cosine",
    "levenberg_marquardt",
    "regressor",
    "residuals",
    "residuals_and_jacobian",
]
