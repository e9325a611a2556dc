"""How good can a calibration be? The Cramér-Rao bound and the best design, measured.

Two questions behind issue 15's accuracy goals, answered with the linearized model at the
true parameters (the exact arm expressed as corrections of the nominal one, found by a
noise-free calibration):

* :func:`efficiency`: is the estimator efficient? Its model error is compared with that of
  the linearized maximum-likelihood (weighted least-squares) estimate at the truth from the
  *same* noisy data, and with the Cramér-Rao bound F⁻¹ (F the Fisher information of the
  poses): the expected RMS of the model error at the test poses and, from draws of the
  bound's Gaussian, the probability that an efficient estimator meets a bound.
* :func:`design_bound`: how well can n poses do at all? The continuous I-optimal design over
  a large pool (Yu's monotone multiplicative algorithm) and, by convexity of
  φ(M) = tr(M⁻¹ A), the lower bound φ* ≥ 2 φ(M) - max_x tr(J_x M⁻¹ A M⁻¹ J_xᵀ) on the
  average position variance at random poses of *any* design (exact n-pose designs included),
  the max taken over the pool and a fresh random set.

Noise levels are equal in m and rad (σ), as in the benchmark; results are in units of σ.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from fpik_pin.calibration import CalibrationResult, CalibrationWarning, calibrate, check_samples
from fpik_pin.calibration.identification import Samples, regressor, residuals_and_jacobian
from fpik_pin.calibration.parameters import Parameterization
from fpik_pin.calibration.reduction import RANK_TOL, select_columns
from fpik_pin.robot import Robot

#: Poses and seed of the noise-free calibration that expresses the exact arm.
TRUTH_POSES, TRUTH_SEED = 60, 99
#: Draws from the Cramér-Rao Gaussian (probabilities of meeting a bound).
DRAWS, DRAW_SEED = 1000, 7
#: The design bound's pool, its check set and the multiplicative algorithm's iterations.
POOL, CHECK, DESIGN_ITERATIONS = 2000, 10000, 200


def true_parameters(
    nominal: Robot, exact: Robot, params: str = "placements,tool", measure: str = "pose"
) -> np.ndarray:
    """The exact arm as corrections of ``nominal`` (every parameter's value)."""
    rng = np.random.default_rng(TRUTH_SEED)
    q = np.array([nominal.random_configuration(rng) for _ in range(TRUTH_POSES)])
    X = np.array([exact.pose12(qk) for qk in q])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        result = calibrate(nominal, q, X, params=params, measure=measure)
    return np.array([p.value for p in result.parameters])


def _prediction_rows(param: Parameterization, x: np.ndarray, q: np.ndarray) -> np.ndarray:
    _, _, D = param.predict_with_jacobian(x, q)
    return D


def efficiency(
    nominal: Robot,
    result: CalibrationResult,
    q: np.ndarray,
    measured: np.ndarray,
    x_true: np.ndarray,
    test_q: np.ndarray,
    *,
    bounds: dict[str, float],
    params: str = "placements,tool",
) -> dict[str, Any]:
    """The linearized ML estimate and the Cramér-Rao bound for one calibration's data.

    Args:
        nominal: The nominal model.
        result: The calibration (its identified columns are the base parameters used).
        q: Its joint coordinates (N, nq).
        measured: Its measurements (the rows it was given).
        x_true: :func:`true_parameters`.
        test_q: The comparison configurations.
        bounds: ``rms``, ``max`` (position) and ``orientation_rms`` bounds [σ].
        params: The parameter groups of the calibration.

    Returns:
        ``linearized_rms`` / ``_max`` / ``linearized_orientation_rms`` [σ] (same noise),
        ``crb_rms`` / ``crb_orientation_rms`` (expected, [σ]), ``p_rms``, ``p_max``,
        ``p_orientation`` (probability an efficient estimator meets each bound).
    """
    param = Parameterization(nominal, params)
    sp, sr = result.sigma_position, result.sigma_rotation
    data: Samples = check_samples(
        nominal, q, measured, measure=result.measure, sigma_position=sp, sigma_rotation=sr
    )
    chosen = [k for k, p in enumerate(result.parameters) if p.identified]
    r, J = residuals_and_jacobian(param, x_true, data)
    r, J = r.reshape(-1), J.reshape(r.size, -1)[:, chosen]
    delta, *_ = np.linalg.lstsq(J, -r, rcond=None)
    D = _prediction_rows(param, x_true, test_q)[:, :, chosen]
    Dp, Dr = D[:, :3] / sp, D[:, 3:] / sr
    lin_p = np.linalg.norm(Dp @ delta, axis=1)
    lin_r = np.linalg.norm(Dr @ delta, axis=1)
    R = np.linalg.qr(J, mode="r")
    W = np.linalg.inv(R)  # F⁻¹ = W Wᵀ
    crb_p = np.einsum("nij,jk->nik", Dp, W)
    crb_r = np.einsum("nij,jk->nik", Dr, W)
    Z = np.random.default_rng(DRAW_SEED).standard_normal((len(chosen), DRAWS))
    P = np.linalg.norm(np.einsum("nik,kd->dni", crb_p, Z), axis=2)  # (draws, poses)
    O = np.linalg.norm(np.einsum("nik,kd->dni", crb_r, Z), axis=2)
    rms, mx = np.sqrt(np.mean(P**2, axis=1)), P.max(axis=1)
    orms = np.sqrt(np.mean(O**2, axis=1))
    return {
        "linearized_rms": float(np.sqrt(np.mean(lin_p**2))),
        "linearized_max": float(lin_p.max()),
        "linearized_orientation_rms": float(np.sqrt(np.mean(lin_r**2))),
        "crb_rms": float(np.sqrt(np.mean(np.sum(crb_p**2, axis=(1, 2))))),
        "crb_orientation_rms": float(np.sqrt(np.mean(np.sum(crb_r**2, axis=(1, 2))))),
        "p_rms": float(np.mean(rms <= bounds["rms"])),
        "p_max": float(np.mean(mx <= bounds["max"])),
        "p_orientation": float(np.mean(orms <= bounds["orientation_rms"])),
    }


def _blocks(param: Parameterization, q: np.ndarray, measure: str, cols=None) -> np.ndarray:
    n = len(q)
    data = Samples(
        q, np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), np.zeros((n, 3)), measure, 1.0, 1.0
    )
    J = regressor(param, np.zeros(len(param)), data)
    return J if cols is None else J[:, :, cols]


def design_bound(
    nominal: Robot,
    n: int,
    *,
    measure: str = "pose",
    params: str = "placements,tool",
    seed: int = 0,
) -> dict[str, float]:
    """The best average position variance at random poses that n poses can reach [σ].

    Returns:
        ``continuous`` (√(φ(M)/n) of the continuous design found), ``bound`` (√(φ*/n) from
        below, the max over the pool and the check set), ``check_ratio`` (the check set's max
        over the pool's: near 1 when the pool covers the space), ``support`` (poses with
        weight above 1e-3 / pool).
    """
    param = Parameterization(nominal, params)
    rng = np.random.default_rng(seed)
    pool = np.array([nominal.random_configuration(rng) for _ in range(POOL)])
    J = _blocks(param, pool, measure)
    cols = select_columns(J[:200].reshape(-1, len(param)), param.priority(), RANK_TOL).selected
    J = J[:, :, cols]
    ref_rng = np.random.default_rng(seed + 1)
    ref = np.array([nominal.random_configuration(ref_rng) for _ in range(1000)])
    Dp = _blocks(param, ref, "position", cols)
    A = np.einsum("nij,nik->jk", Dp, Dp) / len(ref)
    w = np.full(POOL, 1.0 / POOL)

    lam, V = np.linalg.eigh(A)  # A is singular (the tool's turn moves no point): A = L_A L_Aᵀ
    LA = V * np.sqrt(np.clip(lam, 0.0, None))
    C, rows, r = J.shape
    flat = J.reshape(C * rows, r)

    def sensitivity(w: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        # M = Σ w_c J_cᵀ J_c; d_c = tr(J_c M⁻¹ A M⁻¹ J_cᵀ) = |J_c M⁻¹ L_A|² (A = L_A L_Aᵀ)
        Jw = flat * np.repeat(np.sqrt(w), rows)[:, None]
        M = Jw.T @ Jw
        K = np.linalg.solve(M, LA)
        d = np.sum((flat @ K).reshape(C, -1) ** 2, axis=1)
        return float(np.sum(K * LA)), d, K

    for _ in range(DESIGN_ITERATIONS):
        phi, d, _ = sensitivity(w)
        w = w * np.sqrt(d / phi)
        w /= w.sum()
    phi, d, K = sensitivity(w)
    check = np.array([nominal.random_configuration(rng) for _ in range(CHECK)])
    d_check = np.concatenate(
        [
            np.sum((Jc @ K) ** 2, axis=(1, 2))
            for Jc in (_blocks(param, chunk, measure, cols) for chunk in np.array_split(check, 5))
        ]
    )
    d_max = max(float(d.max()), float(d_check.max()))
    lower = max(2.0 * phi - d_max, 0.0)
    return {
        "continuous": float(np.sqrt(phi / n)),
        "bound": float(np.sqrt(lower / n)),
        "check_ratio": float(d_check.max() / d.max()),
        "support": int(np.sum(w > 1e-3 / POOL)),
    }


__all__ = ["design_bound", "efficiency", "true_parameters"]
