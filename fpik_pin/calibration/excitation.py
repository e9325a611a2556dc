"""Excitation poses: where to measure so that the data identify the model well.

* ``random``: configurations drawn uniformly within the joint limits
  (:meth:`~fpik_pin.robot.Robot.random_configuration`: ±π for unbounded or very wide joints).
* ``d-optimal``: from a pool of such random configurations, the n that maximize
  log det(JᵀJ), J the regressor of the structural base parameters at the nominal model:
  greedy selection (each step adds the pose with the largest gain
  log det(I + J_c M⁻¹ J_cᵀ)), then exchange passes (Fedorov) over the chosen poses until
  no swap raises the determinant.
  D-optimality does not depend on how the parameters are scaled.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from fpik_pin.calibration.identification import Samples, regressor
from fpik_pin.calibration.parameters import DEFAULT_GROUPS, Parameterization
from fpik_pin.calibration.reduction import RANK_TOL, select_columns
from fpik_pin.exceptions import ParameterError
from fpik_pin.robot import Robot

#: The methods of :func:`excitation_poses`.
EXCITATION_METHODS = ("random", "d-optimal")
#: Candidate pool size per requested pose (d-optimal), and its minimum.
POOL_PER_POSE = 25
POOL_MIN = 500
#: Exchange passes at most; a pass that swaps nothing ends them.
EXCHANGE_PASSES = 10
#: A swap must raise log det by more than this.
EXCHANGE_GAIN = 1e-9


def _regressors(
    robot: Robot, q: np.ndarray, measure: str, params: Iterable[str] | str
) -> np.ndarray:
    """Per-pose regressor blocks of the structural base parameters, (C, rows, r)."""
    param = Parameterization(robot, params)
    n = len(q)
    data = Samples(
        q, np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), np.zeros((n, 3)), measure, 1.0, 1.0
    )
    J = regressor(param, np.zeros(len(param)), data)
    sel = select_columns(J.reshape(-1, len(param)), param.priority(), RANK_TOL)
    return J[:, :, sel.selected]


def _gains(J: np.ndarray, Minv: np.ndarray) -> np.ndarray:
    G = (J @ Minv) @ J.transpose(0, 2, 1)
    G += np.eye(J.shape[1])
    sign, logdet = np.linalg.slogdet(G)
    return np.where(sign > 0, logdet, -np.inf)


#: Most excitation poses one call makes (a typo guard: the poses' measurements are simulated).
MAX_POSES = 100_000
#: Largest d-optimal candidate pool: its regressors (6 x parameters each) are held at once.
MAX_POOL = 200_000


def excitation_poses(
    robot: Robot,
    n: int,
    method: str = "random",
    *,
    rng: np.random.Generator | None = None,
    measure: str = "pose",
    params: Iterable[str] | str = DEFAULT_GROUPS,
    candidates: int | None = None,
) -> np.ndarray:
    """Configurations (n of them) within the joint limits for calibration measurements.

    Args:
        robot: The nominal model.
        n: How many poses (>= 1).
        method: ``"random"`` or ``"d-optimal"``.
        rng: The only source of randomness (default: seed 0).
        measure: ``"pose"`` or ``"position"``: what will be measured (d-optimal).
        params: The parameter groups to identify (d-optimal).
        candidates: Size of the d-optimal pool (default max(25 n, 500)).

    Returns:
        Joint coordinates, shape (n, nq).

    Raises:
        ParameterError: Bad n, method, measure or pool size.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_POSES:
        raise ParameterError(f"n must be an integer from 1 to {MAX_POSES}, got {n!r}")
    if method not in EXCITATION_METHODS:
        raise ParameterError(
            f"excitation method {method!r} unknown; methods: {', '.join(EXCITATION_METHODS)}"
        )
    if measure not in ("pose", "position"):
        raise ParameterError(f"measure {measure!r} unknown; choose pose or position")
    rng = rng if rng is not None else np.random.default_rng(0)
    if method == "random":
        return np.array([robot.random_configuration(rng) for _ in range(n)])
    size = candidates if candidates is not None else max(POOL_PER_POSE * n, POOL_MIN)
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < n:
        raise ParameterError(f"candidates must be an integer >= n = {n}, got {candidates!r}")
    if size > MAX_POOL:  # the pool's regressors are held at once: bounded before they are made
        raise ParameterError(
            f"the d-optimal pool would have {size} candidates; at most {MAX_POOL} (fewer poses "
            "or a smaller candidates=)"
        )
    pool = np.array([robot.random_configuration(rng) for _ in range(size)])
    J = _regressors(robot, pool, measure, params)
    r = J.shape[2]
    info = np.einsum("cij,cik->jk", J, J) / size
    eps = 1e-8 * max(float(np.trace(info)) / max(r, 1), 1e-300)
    M = eps * np.eye(r)
    chosen: list[int] = []
    for _ in range(n):
        gains = _gains(J, np.linalg.inv(M))
        gains[chosen] = -np.inf
        best = int(np.argmax(gains))
        chosen.append(best)
        M += J[best].T @ J[best]
    for _ in range(EXCHANGE_PASSES):  # exchange: replace a pose by the best one given the rest
        swapped = False
        for slot in range(n):
            current = chosen[slot]
            M_rest = M - J[current].T @ J[current]
            gains = _gains(J, np.linalg.inv(M_rest))
            others = [c for k, c in enumerate(chosen) if k != slot]
            gains[others] = -np.inf
            best = int(np.argmax(gains))
            if gains[best] > gains[current] + EXCHANGE_GAIN:
                chosen[slot] = best
                swapped = True
            M = M_rest + J[chosen[slot]].T @ J[chosen[slot]]
        if not swapped:
            break
    return pool[chosen]


__all__ = ["EXCITATION_METHODS", "excitation_poses"]
