"""Which parameters the data identify: the structural base set, then the data's own selection.

The structural base parameters come from the regressor on a rich reference set of random
poses (seeded by :data:`REFERENCE_SEED`, independent of the data), reduced by pivoted QR
(:mod:`.reduction`): what drops out is redundant for any poses. The data's own regressor,
restricted to those, is reduced the same way: what drops out now is identifiable in principle
but not excited by these data. Under a robust loss the data's rows are scaled by √w_i, as in
the weighted fit: a sample the loss leaves out (or nearly) excites nothing, so an outlier
cannot make a parameter look identifiable that only it determines.
"""

from __future__ import annotations

import numpy as np

from fpik_pin.calibration.identification import Samples, regressor, residuals_and_jacobian
from fpik_pin.calibration.parameters import Parameterization
from fpik_pin.calibration.reduction import redundancy, select_columns
from fpik_pin.robot import Robot

#: Seed of the reference poses that define the structural base parameters.
REFERENCE_SEED = 15


def jacobian_factor(
    param: Parameterization,
    x: np.ndarray,
    data: Samples,
    *,
    measured: bool = True,
    weights: np.ndarray | None = None,
) -> np.ndarray:
    """The regressor's triangular factor: the same column geometry, at most P rows.

    ``measured=False``: the prediction's derivative alone (reference poses, no measurement).
    ``weights`` (N,): each sample's weight in the fit (its rows scaled by √w_i).
    """
    if measured:
        _, J = residuals_and_jacobian(param, x, data)
    else:
        J = regressor(param, x, data)
    if weights is not None:
        J = J * np.sqrt(np.asarray(weights, dtype=float))[:, None, None]
    J = J.reshape(-1, len(param))
    return np.linalg.qr(J, mode="r") if J.shape[0] > J.shape[1] else J


def reference_samples(robot: Robot, data: Samples, count: int) -> Samples:
    """``count`` random poses (seeded, unmeasured) with ``data``'s measure and noise stds."""
    rng = np.random.default_rng(REFERENCE_SEED)
    q = np.array([robot.random_configuration(rng) for _ in range(count)])
    n = len(q)
    return Samples(
        q,
        np.broadcast_to(np.eye(3), (n, 3, 3)).copy(),
        np.zeros((n, 3)),
        data.measure,
        data.sigma_position,
        data.sigma_rotation,
    )


def select(
    param: Parameterization,
    x: np.ndarray,
    data: Samples,
    ref: Samples,
    tol: float,
    weights: np.ndarray | None = None,
) -> tuple[list[int], list[int], dict[int, tuple[str, list[int]]]]:
    """(structural base set, the data's selection, reason and partners of every other).

    ``weights``: the robust fit's sample weights (None: every sample at full weight).
    """
    groups = param.priority()
    J_ref = jacobian_factor(param, x, ref, measured=False)
    structural = select_columns(J_ref, groups, tol)
    reasons: dict[int, tuple[str, list[int]]] = {}
    for j in range(len(param)):
        if j in structural.selected:
            continue
        if structural.norms[j] <= tol:
            reasons[j] = ("no effect", [])
        else:
            reasons[j] = ("redundant", [k for k, _ in redundancy(J_ref, structural.selected, j)])
    J = jacobian_factor(param, x, data, weights=weights)
    base = structural.selected
    keep = set(base)
    sub = [[j for j in g if j in keep] for g in groups]
    own = select_columns(J[:, sorted(keep)], _reindex(sub, sorted(keep)), tol)
    chosen = [sorted(keep)[k] for k in own.selected]
    for j in base:
        if j not in chosen:
            reasons[j] = ("not excited", [k for k, _ in redundancy(J, chosen, j)])
    return base, chosen, reasons


def _reindex(groups: list[list[int]], columns: list[int]) -> list[list[int]]:
    where = {c: k for k, c in enumerate(columns)}
    return [[where[j] for j in g] for g in groups if g]


__all__ = ["REFERENCE_SEED", "jacobian_factor", "reference_samples", "select"]
