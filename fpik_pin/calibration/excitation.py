"""Excitation poses: where to measure so that the data identify the model well.

* ``random``: configurations drawn uniformly within the joint limits
  (:meth:`~fpik_pin.robot.Robot.random_configuration`: ±π for unbounded or very wide joints).
* ``d-optimal``: the n poses that maximize log det F, F = Σ J_kᵀ J_k the information matrix
  of the structural base parameters at the nominal model (J_k a pose's regressor block,
  rows weighted by the stated noise levels; only the position rows with ``measure=
  "position"``). D-optimality does not depend on how the parameters are scaled.
* ``i-optimal``: the n poses that minimize the average variance of the predicted tool
  *position* at random poses, tr(F⁻¹ A), A = mean Dᵀ D over seeded random reference poses
  (D the position rows of the prediction's derivative [m per unit]): the criterion of the
  model error at random q that the accuracy goals measure.

Both designs are made the same way (:func:`_design`): a candidate pool of random
configurations within the limits; from each of ``starts`` initial designs (the greedy one,
then random subsets) Fedorov's exchange replaces one pose at a time by the pool's best given
the others (rank-6 updates: each candidate's gain is a 6×6 determinant or trace) until no
swap helps; the best design is then refined by coordinate exchange (each joint of each pose
tried at fresh random values within its limits) and last by a continuous search on all the
poses' joints at once (:func:`_refine`: the criterion's gradient in q, a projected gradient
method within the limits), so the poses are not confined to the pool. The exchanges find
the region; the last step is what makes a design a local optimum in q (without it the
designs stopped 4-5 % of the expected error short of one on the paper arm).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from fpik_pin import checks
from fpik_pin.calibration.data import (
    MEASURES,
    SIGMA_MIN,
    SIGMA_POSITION_MAX,
    SIGMA_ROTATION_MAX,
)
from fpik_pin.calibration.identification import Samples, regressor
from fpik_pin.calibration.parameters import DEFAULT_GROUPS, Parameterization
from fpik_pin.calibration.reduction import RANK_TOL, select_columns
from fpik_pin.exceptions import ParameterError
from fpik_pin.robot import Robot

#: The methods of :func:`excitation_poses`.
EXCITATION_METHODS = ("random", "d-optimal", "i-optimal")
#: Candidate pool size per requested pose (optimal designs), and its minimum.
POOL_PER_POSE = 50
POOL_MIN = 1000
#: Initial designs of the exchange (the greedy one, then random subsets of the pool).
STARTS = 3
#: Exchange passes at most per start; a pass that swaps nothing ends them.
EXCHANGE_PASSES = 10
#: A swap or a coordinate change must improve the criterion by more than this fraction.
EXCHANGE_GAIN = 1e-9
#: Coordinate-exchange sweeps at most, and the random values tried per joint and pose.
COORDINATE_SWEEPS = 4
COORDINATE_TRIALS = 16
#: Continuous refinement (projected gradient, Barzilai-Borwein steps, non-monotone Armijo
#: search): iterations at most, the forward-difference step of the regressor's derivative in
#: q [rad or m], the least projected step [rad or m], the search's memory, slope factor and
#: halvings, and the least gain of the log criterion over that memory (else it stops).
REFINE_ITERATIONS = 300
REFINE_FD_STEP = 1e-6
REFINE_TOL = 1e-7
REFINE_MEMORY = 10
REFINE_ARMIJO = 1e-4
REFINE_BACKTRACKS = 30
REFINE_STALL = 1e-6
#: Reference poses (seeded) of the i-optimal criterion's A.
I_REFERENCE_POSES = 500
I_REFERENCE_SEED = 16
#: Poses whose regressor defines the structural base parameters (the pool's first ones).
SELECTION_POSES = 200
#: Most excitation poses one call makes (a typo guard: the poses' measurements are simulated).
MAX_POSES = 100_000
#: Largest candidate pool: its regressors (6 x parameters each) are held at once.
MAX_POOL = 200_000


class _Model:
    """The regressor blocks of the structural base parameters at the nominal model."""

    def __init__(self, robot, measure, params, sigma_position, sigma_rotation):
        self.robot = robot
        self.param = Parameterization(robot, params)
        self.measure = measure
        self.sp, self.sr = sigma_position, sigma_rotation
        self.selected: list[int] | None = None

    def blocks(self, q: np.ndarray, *, rows: str | None = None) -> np.ndarray:
        """Weighted regressor blocks (C, rows, r) at q (``rows="position"``: unweighted)."""
        n = len(q)
        measure = "position" if rows == "position" else self.measure
        sp, sr = (1.0, 1.0) if rows == "position" else (self.sp, self.sr)
        data = Samples(
            q, np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), np.zeros((n, 3)), measure, sp, sr
        )
        J = regressor(self.param, np.zeros(len(self.param)), data)
        if self.selected is None:  # the structural base set, from the first poses given
            head = J[:SELECTION_POSES].reshape(-1, len(self.param))
            sel = select_columns(head, self.param.priority(), RANK_TOL)
            self.selected = sel.selected
        return J[:, :, self.selected]


def _inverse(M: np.ndarray, eps: float) -> np.ndarray:
    """W with W Wᵀ = (M + eps I)⁻¹ (from the Cholesky factor: M may be nearly singular)."""
    L = np.linalg.cholesky(M + eps * np.eye(len(M)))
    return np.linalg.inv(L).T


def _blocks_times(J: np.ndarray, L: np.ndarray) -> np.ndarray:
    """J_c L for every candidate c, as one matrix product."""
    C, rows, r = J.shape
    return (J.reshape(C * rows, r) @ L).reshape(C, rows, -1)


def _d_gain(J: np.ndarray, W: np.ndarray) -> np.ndarray:
    """The gain log det(F + J_cᵀ J_c) - log det F, per candidate (F⁻¹ = W Wᵀ)."""
    K = _blocks_times(J, W)
    G = np.einsum("cik,cjk->cij", K, K)
    G += np.eye(J.shape[1])
    sign, logdet = np.linalg.slogdet(G)
    return np.where(sign > 0, logdet, -np.inf)


def _i_gain(A: np.ndarray) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """tr(F⁻¹ A) - tr((F + J_cᵀ J_c)⁻¹ A), per candidate (Woodbury)."""
    lam, V = np.linalg.eigh(A)  # singular (the tool's turn moves no point): A = L_A L_Aᵀ
    LA = V * np.sqrt(np.clip(lam, 0.0, None))

    def gain(J: np.ndarray, W: np.ndarray) -> np.ndarray:
        K = _blocks_times(J, np.column_stack((W, W @ (W.T @ LA))))
        r = W.shape[1]
        G = np.einsum("cik,cjk->cij", K[:, :, :r], K[:, :, :r])
        G += np.eye(J.shape[1])
        P = K[:, :, r:]  # J_c F⁻¹ L_A: H = P Pᵀ
        C = np.linalg.cholesky(G)
        Y = np.linalg.solve(C, P)
        return np.einsum("cij,cij->c", Y, Y)

    return gain


class _Criterion:
    """A design criterion: gains, the design's value (larger is better), the least gain used.

    The least gain is relative for the I-criterion: its values scale with 1/σ².
    """

    def __init__(self, method: str, A: np.ndarray | None, eps: float):
        self.method, self.A, self.eps = method, A, eps
        self.gain = _d_gain if method == "d-optimal" else _i_gain(A)

    def value(self, M: np.ndarray) -> float:
        if self.method == "d-optimal":
            return float(np.linalg.slogdet(M + self.eps * np.eye(len(M)))[1])
        W = _inverse(M, self.eps)
        return -float(np.trace(W.T @ self.A @ W))

    def tol(self, M: np.ndarray) -> float:
        if self.method == "d-optimal":
            return EXCHANGE_GAIN
        return EXCHANGE_GAIN * abs(self.value(M))


def _information(J: np.ndarray) -> np.ndarray:
    return np.einsum("cij,cik->jk", J, J)


def _exchange(J, chosen, crit) -> tuple[list[int], float]:
    """Fedorov's exchange from ``chosen`` (pool indices) until no swap helps."""
    chosen = list(chosen)
    M = _information(J[chosen])
    for _ in range(EXCHANGE_PASSES):
        swapped = False
        tol = crit.tol(M)
        for slot in range(len(chosen)):
            current = chosen[slot]
            M_rest = M - J[current].T @ J[current]
            gains = crit.gain(J, _inverse(M_rest, crit.eps))
            gains[[c for k, c in enumerate(chosen) if k != slot]] = -np.inf
            best = int(np.argmax(gains))
            if best != current and gains[best] > gains[current] + tol:
                chosen[slot] = best
                swapped = True
            M = M_rest + J[chosen[slot]].T @ J[chosen[slot]]
        if not swapped:
            break
    return chosen, crit.value(M)


def _coordinate(model, q, J, crit, rng, lo, hi) -> np.ndarray:
    """Coordinate exchange: per pose, the best of its joints moved to random values."""
    q, J = q.copy(), J.copy()
    M = _information(J)
    nq = q.shape[1]
    for _ in range(COORDINATE_SWEEPS):
        changed = False
        for s in rng.permutation(len(q)):
            M_rest = M - J[s].T @ J[s]
            W = _inverse(M_rest, crit.eps)
            trial = np.repeat(q[s][None], nq * COORDINATE_TRIALS + 1, axis=0)
            for j in range(nq):
                rows = slice(1 + j * COORDINATE_TRIALS, 1 + (j + 1) * COORDINATE_TRIALS)
                trial[rows, j] = rng.uniform(lo[j], hi[j], COORDINATE_TRIALS)
            Jt = model.blocks(trial)
            g = crit.gain(Jt, W)
            b = int(np.argmax(g))
            if b > 0 and g[b] > g[0] + crit.tol(M):
                q[s], J[s] = trial[b], Jt[b]
                changed = True
            M = M_rest + J[s].T @ J[s]
        if not changed:
            break
    return q


def _log_loss(model, q, crit, *, gradient):
    """The criterion as a loss to minimize (-log det F or log tr(F⁻¹A)) and its q-gradient.

    The gradient comes from the regressor's forward differences in each joint:
    d loss / dq_kj = -2 Σ (J_k G) ∘ ∂J_k/∂q_j with G = F⁻¹ (D) or F⁻¹AF⁻¹ / tr(F⁻¹A) (I).
    The gradient is None where the loss is not finite.
    """
    n, nq = q.shape
    J = model.blocks(q)
    F = _information(J) + crit.eps * np.eye(J.shape[2])
    try:
        Fi = np.linalg.inv(F)
    except np.linalg.LinAlgError:
        return np.inf, None
    if crit.method == "d-optimal":
        sign, logdet = np.linalg.slogdet(F)
        loss, G = (-logdet if sign > 0 else np.inf), Fi
    else:
        FA = Fi @ crit.A
        t = float(np.trace(FA))
        loss, G = (np.log(t) if t > 0 else np.inf), FA @ Fi / max(t, 1e-300)
    if not gradient or not np.isfinite(loss):
        return float(loss), None
    JG = J @ G
    grad = np.empty((n, nq))
    per = max(1, MAX_POOL // n)  # shifted poses in batches no larger than the largest pool
    for j0 in range(0, nq, per):
        cols = np.arange(j0, min(j0 + per, nq))
        shifted = np.repeat(q[None], len(cols), axis=0)
        shifted[np.arange(len(cols)), :, cols] += REFINE_FD_STEP
        dJ = model.blocks(shifted.reshape(-1, nq)).reshape(len(cols), *J.shape) - J[None]
        grad[:, cols] = -2.0 * np.einsum("kab,jkab->kj", JG, dJ) / REFINE_FD_STEP
    return float(loss), grad


def _refine(model, q, crit, lo, hi) -> np.ndarray:
    """Every pose refined at once within [lo, hi]: the best design the search saw.

    The spectral projected gradient (Birgin, Martínez & Raydan 2000) on the log criterion:
    Barzilai-Borwein step lengths, each step projected into the limits and accepted by a
    non-monotone Armijo test against the last REFINE_MEMORY losses.
    """
    x = np.clip(q, lo, hi)
    f, g = _log_loss(model, x, crit, gradient=True)
    if g is None:
        return q
    recent, best = [f], [f]  # the last losses (the search's ceiling) and the best so far
    best_x = x
    span = float(np.max(hi - lo))
    alpha = 0.1 * span / max(float(np.max(np.abs(g))), 1e-300)
    for _ in range(REFINE_ITERATIONS):
        d = np.clip(x - alpha * g, lo, hi) - x
        if float(np.max(np.abs(d))) <= REFINE_TOL:
            break
        slope = float(np.sum(g * d))
        lam = 1.0
        for _ in range(REFINE_BACKTRACKS):
            x_new = np.clip(x + lam * d, lo, hi)  # inside to the last bit
            f_new, g_new = _log_loss(model, x_new, crit, gradient=True)
            if g_new is not None and f_new <= max(recent) + REFINE_ARMIJO * lam * slope:
                break
            lam *= 0.5
        else:
            break
        s, y = x_new - x, g_new - g
        sy = float(np.sum(s * y))
        alpha = min(max(float(np.sum(s * s)) / sy, 1e-12 * span), span) if sy > 0 else span
        x, f, g = x_new, f_new, g_new
        recent = [*recent[-(REFINE_MEMORY - 1) :], f]
        if f < best[-1]:
            best_x = x
        best.append(min(f, best[-1]))
        if len(best) > REFINE_MEMORY and best[-REFINE_MEMORY - 1] - best[-1] <= REFINE_STALL:
            break  # the log criterion gained less than REFINE_STALL in REFINE_MEMORY steps
    return best_x


def _greedy(J: np.ndarray, n: int, eps: float) -> list[int]:
    M = np.zeros((J.shape[2],) * 2)
    chosen: list[int] = []
    for _ in range(n):
        gains = _d_gain(J, _inverse(M, eps))
        gains[chosen] = -np.inf
        best = int(np.argmax(gains))
        chosen.append(best)
        M += J[best].T @ J[best]
    return chosen


def _limits(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The sampling range of :meth:`Robot.random_configuration` (±π where unbounded/wide)."""
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    wide = (hi - lo) > 2 * np.pi
    return np.where(wide, -np.pi, lo), np.where(wide, np.pi, hi)


def _design(model: _Model, method: str, n: int, size: int, starts: int, rng) -> np.ndarray:
    robot = model.robot
    pool = np.array([robot.random_configuration(rng) for _ in range(size)])
    J = model.blocks(pool)
    r = J.shape[2]
    info = _information(J) / size
    eps = 1e-8 * max(float(np.trace(info)) / max(r, 1), 1e-300)
    A = None
    if method == "i-optimal":
        ref_rng = np.random.default_rng(I_REFERENCE_SEED)
        ref = np.array([robot.random_configuration(ref_rng) for _ in range(I_REFERENCE_POSES)])
        D = model.blocks(ref, rows="position")
        A = _information(D) / len(ref)
    crit = _Criterion(method, A, eps)
    d_crit = _Criterion("d-optimal", None, eps)
    best, best_value = None, -np.inf
    greedy = _greedy(J, n, eps)
    for k in range(starts):
        start = greedy if k == 0 else list(rng.choice(size, n, replace=False))
        if method == "i-optimal":  # the D-optimal exchange first: tr(F⁻¹A) needs F regular
            start, _ = _exchange(J, start, d_crit)
        chosen, v = _exchange(J, start, crit)
        if v > best_value:
            best, best_value = chosen, v
    lo, hi = _limits(robot)
    q = _coordinate(model, pool[best], J[best], crit, rng, lo, hi)
    return _refine(model, q, crit, lo, hi)


def excitation_poses(
    robot: Robot,
    n: int,
    method: str = "random",
    *,
    rng: np.random.Generator | None = None,
    measure: str = "pose",
    params: Iterable[str] | str = DEFAULT_GROUPS,
    candidates: int | None = None,
    starts: int = STARTS,
    sigma_position: float = 1e-4,
    sigma_rotation: float = 1e-4,
) -> np.ndarray:
    """Configurations (n of them) within the joint limits for calibration measurements.

    Args:
        robot: The nominal model.
        n: How many poses (>= 1).
        method: ``"random"``, ``"d-optimal"`` or ``"i-optimal"`` (see the module).
        rng: The only source of randomness (default: seed 0).
        measure: ``"pose"`` or ``"position"``: what will be measured (optimal designs).
        params: The parameter groups to identify (optimal designs).
        candidates: Size of the candidate pool (default max(50 n, 1000)).
        starts: Initial designs of the exchange (>= 1).
        sigma_position: Position noise std [m], in [1e-15, 1000]: weighs the position rows
            (optimal designs).
        sigma_rotation: Rotation noise std [rad], in [1e-15, π]: weighs the rotation rows.

    Returns:
        Joint coordinates, shape (n, nq).

    Raises:
        ParameterError: Bad n, method, measure, pool size, starts or noise levels.
    """
    checks.robot("robot", robot)
    n = checks.whole("n", n, 1, MAX_POSES)
    checks.choice("method", method, EXCITATION_METHODS)
    checks.choice("measure", measure, MEASURES)
    checks.real("sigma_position", sigma_position, least=SIGMA_MIN, most=SIGMA_POSITION_MAX)
    checks.real("sigma_rotation", sigma_rotation, least=SIGMA_MIN, most=SIGMA_ROTATION_MAX)
    starts = checks.whole("starts", starts, 1)
    if rng is not None:
        checks.generator("rng", rng)
    rng = rng if rng is not None else np.random.default_rng(0)
    if method == "random":
        return np.array([robot.random_configuration(rng) for _ in range(n)])
    size = max(POOL_PER_POSE * n, POOL_MIN)
    if candidates is not None:
        size = checks.whole("candidates", candidates, n)
    if size > MAX_POOL:  # the pool's regressors are held at once: bounded before they are made
        raise ParameterError(
            f"the {method} pool would have {size} candidates; at most {MAX_POOL} (fewer poses "
            "or a smaller candidates=)"
        )
    model = _Model(robot, measure, params, float(sigma_position), float(sigma_rotation))
    return _design(model, method, n, int(size), int(starts), rng)


__all__ = ["EXCITATION_METHODS", "excitation_poses"]
