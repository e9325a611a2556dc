"""Robust losses: a fit that outliers (marker swaps, occlusion spikes, a moving arm) cannot pull.

The plain fit (``loss="linear"``) minimizes ½ Σ_i s_i, with s_i = |r_i|² the squared norm of
sample i's weighted residual (6 rows with poses, 3 with positions; see
:mod:`.identification`). A robust loss minimizes ½ Σ_i a² ρ(s_i / a²) instead: ρ acts on each
sample's squared norm as a whole, as a loss acts on a residual block in Ceres Solver, and the
names and ρ are scipy.optimize.least_squares' (``a`` is its ``f_scale``):

=========== ========================== ==============================================
loss        ρ(z)                       the weight ρ'(z) of a sample at z = s / a²
=========== ========================== ==============================================
linear      z                          1 (the plain fit, the default)
huber       z, or 2 √z - 1 beyond 1    1, or 1 / √z beyond 1
soft_l1     2 (√(1 + z) - 1)           1 / √(1 + z)
cauchy      ln(1 + z)                  1 / (1 + z)
trim        z, or 1 beyond 1           1, or 0 beyond 1 (the sample is left out)
=========== ========================== ==============================================

``trim`` is not a scipy loss: it is the refit without the samples beyond the bound.

The scale ``a²`` is the outlier bound of :func:`~fpik_pin.calibrate`: the 99.9 % quantile of
chi-square (3 or 6 degrees of freedom) x max(1, noise)², where ``noise`` is the residual scale
of the median sample (≈ 1 when the noise stds given are right, whatever a minority of
outliers does). So ``huber`` and ``trim`` down-weight a sample when it lies beyond the bound
the outlier flags use, and only then (``soft_l1`` and ``cauchy`` weigh every sample a little
below 1), and data whose noise is larger than stated are not down-weighted wholesale.

The fit is iteratively reweighted least squares: the plain fit first, then Levenberg-Marquardt
with each sample's rows scaled by √w_i, the weights recomputed at each estimate (a and the
median with them) until they change by less than :data:`WEIGHT_TOL`, at most
:data:`MAX_REWEIGHTS` times. With a fixed scale that is a majorize-minimize iteration for these
concave ρ: each fit lowers the robust cost.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from fpik_pin.calibration.identification import Fit, Samples, levenberg_marquardt, residuals
from fpik_pin.calibration.parameters import Parameterization
from fpik_pin.exceptions import ParameterError

#: The losses ``calibrate(loss=...)`` takes; ``linear`` is the plain fit.
LOSSES = ("linear", "huber", "soft_l1", "cauchy", "trim")
#: 99.9 % quantiles of chi-square with 3 and 6 degrees of freedom (outlier bound per sample).
CHI2_999 = {3: 16.266, 6: 22.458}
#: Medians of chi-square with 3 and 6 degrees of freedom (robust noise scale).
CHI2_MEDIAN = {3: 2.366, 6: 5.348}
#: Reweighting stops when no weight changes by more than this.
WEIGHT_TOL = 1e-3
#: Reweighted fits at most after the plain one.
MAX_REWEIGHTS = 30
#: A sample whose weight is below this counts as down-weighted (in summaries and warnings):
#: it pulls the fit less than half as hard as a plain fit would let it.
DOWN_WEIGHT = 0.5


def check_loss(value: Any) -> str:
    """Validates ``loss``: one of :data:`LOSSES`.

    Raises:
        ParameterError: Anything else (the valid names listed).
    """
    if not isinstance(value, str) or value not in LOSSES:
        raise ParameterError(f"loss must be one of {', '.join(LOSSES)}, got {str(value)[:40]!r}")
    return value


def sample_noise(per_sample: np.ndarray, rows: int) -> float:
    """The residual scale of the median sample (≈ 1 when the noise stds given are right).

    Args:
        per_sample: Each sample's squared weighted residual norm s_i, (N,).
        rows: Residual rows per sample (3 or 6).
    """
    return math.sqrt(float(np.median(per_sample)) / CHI2_MEDIAN[rows])


def outlier_bound(per_sample: np.ndarray, rows: int) -> float:
    """The per-sample bound on s_i beyond which a sample is an outlier (the loss's a²)."""
    return CHI2_999[rows] * max(1.0, sample_noise(per_sample, rows)) ** 2


def rho(loss: str, z: np.ndarray) -> np.ndarray:
    """ρ(z) of ``loss`` (the module docstring's table), z = s / a² >= 0; weight(z) is ρ'(z)."""
    z = np.asarray(z, dtype=float)
    if loss == "huber":
        return np.where(z <= 1.0, z, 2.0 * np.sqrt(np.maximum(z, 1.0)) - 1.0)
    if loss == "soft_l1":
        return 2.0 * (np.sqrt(1.0 + z) - 1.0)
    if loss == "cauchy":
        return np.log1p(z)
    if loss == "trim":
        return np.minimum(z, 1.0)
    return z


def weight(loss: str, z: np.ndarray) -> np.ndarray:
    """ρ'(z) of ``loss``: a sample's weight at z = s / a² (the module docstring's table)."""
    z = np.asarray(z, dtype=float)
    if loss == "huber":
        return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0)))
    if loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + z)
    if loss == "cauchy":
        return 1.0 / (1.0 + z)
    if loss == "trim":
        return (z <= 1.0).astype(float)
    return np.ones_like(z)


def weights(loss: str, per_sample: np.ndarray, rows: int) -> np.ndarray:
    """Each sample's weight ρ'(s_i / a²) under ``loss``, a² the outlier bound here, (N,)."""
    return weight(loss, np.asarray(per_sample, dtype=float) / outlier_bound(per_sample, rows))


def robust_fit(
    param: Parameterization,
    x0: np.ndarray,
    data: Samples,
    free: Sequence[int],
    *,
    loss: str,
    max_iter: int,
    prior: np.ndarray | None,
    start: np.ndarray | None = None,
) -> tuple[Fit, np.ndarray | None]:
    """The fit under ``loss`` and the weights it ended with (None for ``linear``).

    ``start``: the weights of the first fit (default: the plain fit first), e.g. those a fit on
    other columns ended with. ``iterations`` of the returned fit counts the
    Levenberg-Marquardt steps of every fit; its ``stop`` is ``"reweighting"`` when
    :data:`MAX_REWEIGHTS` refits end with the weights still moving (not converged).
    """
    if loss == "linear":
        return levenberg_marquardt(param, x0, data, free, max_iter=max_iter, prior=prior), None
    fit = levenberg_marquardt(
        param, x0, data, free, max_iter=max_iter, prior=prior, sample_weights=start
    )
    rows = data.rows
    need = len(free) / rows  # samples' worth of equations the free parameters need
    steps = fit.iterations
    w = np.ones(len(data.q)) if start is None else start
    seen: list[np.ndarray] = []
    for _ in range(MAX_REWEIGHTS):
        s = np.sum(residuals(param, fit.x, data) ** 2, axis=1)
        new = weights(loss, s, rows)
        if np.max(np.abs(new - w)) <= WEIGHT_TOL:
            break
        if float(new.sum()) <= need or any(np.array_equal(new, old) for old in seen):
            break  # too little left to fit, or a trimmed set that cycles: keep this fit
        seen.append(new)
        fit = levenberg_marquardt(
            param, fit.x, data, free, max_iter=max_iter, prior=prior, sample_weights=new
        )
        steps += fit.iterations
        w = new
    else:
        if fit.converged:  # each refit converged, the weights never did
            fit.stop = "reweighting"
    fit.iterations = steps
    return fit, w


__all__ = [
    "CHI2_999",
    "CHI2_MEDIAN",
    "DOWN_WEIGHT",
    "LOSSES",
    "MAX_REWEIGHTS",
    "WEIGHT_TOL",
    "check_loss",
    "outlier_bound",
    "rho",
    "robust_fit",
    "sample_noise",
    "weight",
    "weights",
]
