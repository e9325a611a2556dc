"""The singularity study: a trajectory of the real arm through a singular configuration.

The paper's central claim is that inversion-based solvers jump near singularities while the FPI
does not. Testing it needs a path that the solvers cannot steer around. The 8-joint arm can: a
redundant solver follows its own joint path on the self-motion manifold and never comes near
the exact arm's singular poses (we tried; docs/paper.md). So the study locks the last two joints
(:data:`LOCKED`, both models alike) and uses the 6-DoF remainder, whose IK solutions are
isolated: a continuous tracking of the path below must pass the singular pose.

:func:`find_singular_configuration` finds a configuration where σ6, the sixth singular value of
the *exact* arm's frame Jacobian, is ≈ 0, by descending σ6 from random starts;
:data:`Q_SINGULAR` is what it finds with the default seed, kept as data so the scenario does not
depend on the search (a test re-runs the search and checks both).

The trajectory: q(s) = Q_SINGULAR + (s - s_mid) A d on the exact arm, with d a fixed unit
direction, so the targets x^N(s) = f(q(s)) are exactly reachable and pass through the singular
pose at s = s_mid.

Two more paths of the redundant arm separate the two phenomena a solver that steps in the row
space of the nominal Jacobian J̆ meets (:func:`row_space_path`: its own path, so it cannot steer
around): one through :data:`Q_SINGULAR_8DOF` (the singular pose, where σ6 of J ≈ 0), one through
:data:`Q_FOLD_8DOF`, a model-mismatch fold (det(J J̆ᵀ) = 0 while σ6 of both models stays ≥ 0.02).
Both cross det(J J̆ᵀ) = 0 once, at s = S_MID, coming from the side where it is positive.
"""

from __future__ import annotations

import functools

import numpy as np

from fpik_pin.paper_arms import paper_arm
from fpik_pin.robot import Robot

#: Joints locked for the study (both models): the remaining 6-DoF arm cannot avoid the pose.
LOCKED = {"joint7": 0.5, "joint8": 0.4}
#: Found by ``find_singular_configuration(singular_arms()[1], np.random.default_rng(0))``.
Q_SINGULAR = np.array(
    [
        0.8605556615083984,
        -1.6660827869938424,
        -3.110433222025779,
        -2.581696415979561,
        1.9660765200676689,
        2.5536155254186887,
    ]
)
#: The same search on the unlocked 8-DoF exact arm (``paper_arm("exact")``, seed 0): the
#: redundant variant of the study, where the solvers can and do steer around the pose.
Q_SINGULAR_8DOF = np.array(
    [
        0.8605556615217174,
        -1.390155442385623,
        -2.3892026495117507,
        -2.7804412665205507,
        2.00109729508621,
        2.7466742426334045,
        0.9223385404505565,
        1.3256501803561627,
    ]
)

#: A model-mismatch fold of the paper arms near Q_SINGULAR_8DOF: det(J J̆ᵀ) = 0 with σ6 of J
#: and J̆ both ≈ 0.024, the largest of the fold points found by
#: ``find_fold_configuration(paper_arm("nominal"), paper_arm("exact"), np.random.default_rng(0))``.
Q_FOLD_8DOF = np.array(
    [
        0.8449657600303587,
        -1.554793075998739,
        -2.244263122583121,
        -2.914429475116813,
        1.8356534373548123,
        2.9510883005216226,
        0.6476969615713887,
        1.4496276034900264,
    ]
)
#: Seed of the task weights y (normal, 6) of both row-space paths: the first seed from 1 whose
#: path crosses det(J J̆ᵀ) = 0 once, at S_MID, through Q_SINGULAR_8DOF and through Q_FOLD_8DOF.
CROSSING_SEED = 2

#: s range of the two row-space paths (the crossing at S_MID; half the grid, to keep
#: ``fpik paper`` short).
ROW_PATH_SPAN = (0.25, 0.75)

#: Direction of the joint path through Q_SINGULAR (unit, drawn once with seed 1).
DIRECTION_SEED = 1
#: Joint travel along the path [rad] over s in [0, 1].
PATH_AMPLITUDE = 0.4
#: Where the path crosses Q_SINGULAR.
S_MID = 0.5


@functools.lru_cache(maxsize=1)
def singular_arms() -> tuple[Robot, Robot]:
    """(nominal, exact) paper arms with :data:`LOCKED` joints locked: 6 DoF each."""
    return (
        paper_arm("nominal").with_locked_joints(LOCKED),
        paper_arm("exact").with_locked_joints(LOCKED),
    )


def sigma6(robot: Robot, q: np.ndarray) -> float:
    """The sixth singular value of the frame Jacobian (LOCAL_WORLD_ALIGNED, 6 × nq)."""
    return float(np.linalg.svd(robot.jacobian6(q), compute_uv=False)[5])


def find_singular_configuration(
    robot: Robot,
    rng: np.random.Generator,
    *,
    trials: int = 20,
    iterations: int = 400,
    tol: float = 1e-9,
    fd_step: float = 1e-6,
) -> tuple[np.ndarray, float]:
    """Searches a configuration where σ6 ≈ 0 by normalized descent from random starts.

    Args:
        robot: The arm (nq ≥ 6).
        rng: Random generator for the starts.
        trials: Random starts at most.
        iterations: Descent steps per start.
        tol: Stop once σ6 < tol.
        fd_step: Central-difference step of the σ6 gradient [rad].

    Returns:
        (q, σ6(q)) of the best configuration found.
    """
    best_q, best = None, np.inf
    eye = np.eye(robot.nq)
    for _ in range(trials):
        q = rng.uniform(-np.pi, np.pi, robot.nq)
        value, step = sigma6(robot, q), 0.1
        for _ in range(iterations):
            grad = np.array(
                [
                    (sigma6(robot, q + fd_step * e) - sigma6(robot, q - fd_step * e))
                    / (2 * fd_step)
                    for e in eye
                ]
            )
            norm = np.linalg.norm(grad)
            if norm == 0:
                break
            candidate = q - step * min(1.0, 10 * value) * grad / norm
            cand_value = sigma6(robot, candidate)
            if cand_value < value:
                q, value, step = candidate, cand_value, step * 1.2
            else:
                step *= 0.5
            if value < tol:
                break
        if value < best:
            best_q, best = q, value
        if best < tol:
            break
    return best_q, float(best)


def path_direction(n: int) -> np.ndarray:
    """The unit joint direction d (n components) of the path through the singular pose."""
    d = np.random.default_rng(DIRECTION_SEED).normal(size=n)
    return d / np.linalg.norm(d)


def singular_trajectory(
    exact: Robot, s: np.ndarray, q_singular: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(q(s) (K, n), targets (K, 12)) of the real arm's path through a singular pose.

    Args:
        exact: The real arm (the locked 6-DoF one, or the 8-DoF one with Q_SINGULAR_8DOF).
        s: Grid values.
        q_singular: The singular configuration (default :data:`Q_SINGULAR`).
    """
    q_sing = Q_SINGULAR if q_singular is None else np.asarray(q_singular, dtype=float)
    d = path_direction(q_sing.size)
    q = q_sing[None, :] + ((s - S_MID) * PATH_AMPLITUDE)[:, None] * d[None, :]
    return q, np.array([exact.pose12(qk) for qk in q])


def path_sigma6(robot: Robot, q_path: np.ndarray) -> np.ndarray:
    """σ6 of ``robot`` at each configuration of a solver's joint path, shape (K,)."""
    return np.array([sigma6(robot, q) for q in q_path])


def fold_measure(nominal: Robot, exact: Robot, q: np.ndarray) -> float:
    """det(J J̆ᵀ) / sqrt(det(J Jᵀ) det(J̆ J̆ᵀ)) at q: 0 on the model-mismatch fold."""
    J, Jn = exact.jacobian6(q), nominal.jacobian6(q)
    scale = np.sqrt(np.linalg.det(J @ J.T) * np.linalg.det(Jn @ Jn.T))
    return float(np.linalg.det(J @ Jn.T) / scale) if scale > 0 else 0.0


def find_fold_configuration(
    nominal: Robot,
    exact: Robot,
    rng: np.random.Generator,
    *,
    trials: int = 60,
    center: np.ndarray | None = None,
) -> tuple[np.ndarray, float]:
    """A fold point (det(J J̆ᵀ) = 0) where the smaller σ6 of J and J̆ is largest.

    Folds of the paper arms lie near their singular poses (at random configurations the
    normalized det(J J̆ᵀ) is 0.4-1), so each trial draws a point 0.1-0.6 rad from ``center``
    and a direction, scans ±0.5 rad for a sign change and bisects it.

    Args:
        nominal: The nominal model (J̆).
        exact: The exact arm (J).
        rng: Random generator.
        trials: Random lines.
        center: Where to look (default :data:`Q_SINGULAR_8DOF`).

    Returns:
        (q, min(σ6(J), σ6(J̆)) at q); q is None if no line crossed a fold.
    """
    center = Q_SINGULAR_8DOF if center is None else np.asarray(center, dtype=float)
    best_q, best = None, -1.0
    ts = np.linspace(-0.5, 0.5, 41)
    for _ in range(trials):
        u = rng.normal(size=center.size)
        q = center + rng.uniform(0.1, 0.6) * u / np.linalg.norm(u)
        d = rng.normal(size=center.size)
        d /= np.linalg.norm(d)
        f = np.sign([fold_measure(nominal, exact, q + t * d) for t in ts])
        for c in np.flatnonzero(np.diff(f)):
            a, b = ts[c], ts[c + 1]
            for _ in range(40):
                m = 0.5 * (a + b)
                a, b = (
                    (m, b) if np.sign(fold_measure(nominal, exact, q + m * d)) == f[c] else (a, m)
                )
            qf = q + 0.5 * (a + b) * d
            value = min(sigma6(nominal, qf), sigma6(exact, qf))
            if value > best:
                best_q, best = qf, value
    return best_q, float(best)


def crossing_weights() -> np.ndarray:
    """The task weights y of both row-space paths (seed :data:`CROSSING_SEED`)."""
    return np.random.default_rng(CROSSING_SEED).normal(size=6)


def _row_space_rate(nominal: Robot, q: np.ndarray, y: np.ndarray) -> np.ndarray:
    v = nominal.jacobian6(q).T @ y
    return PATH_AMPLITUDE * v / np.linalg.norm(v)


def row_space_path(nominal: Robot, q_mid: np.ndarray, y: np.ndarray, s: np.ndarray) -> np.ndarray:
    """A joint path through ``q_mid`` at s = S_MID whose every step lies in row(J̆).

    dq/ds = PATH_AMPLITUDE · J̆(q)ᵀ y / |J̆(q)ᵀ y| (RK4 on the grid, from S_MID both ways): the
    path a solver that steps in the nominal model's row space (pinv, CGLS, DLS, the FPI) takes
    itself when it tracks the exact arm's poses along it, so it cannot steer around ``q_mid``.

    Args:
        nominal: The nominal model (J̆).
        q_mid: Configuration the path passes at s = S_MID.
        y: Fixed task-space weights (6,) of the row-space direction.
        s: Increasing grid values containing S_MID.

    Returns:
        q(s), shape (len(s), n).
    """
    s = np.asarray(s, dtype=float)
    mid = int(np.argmin(np.abs(s - S_MID)))
    q = np.empty((len(s), nominal.nq))
    q[mid] = q_mid
    for order in (range(mid + 1, len(s)), range(mid - 1, -1, -1)):
        for k in order:
            prev = k - 1 if k > mid else k + 1
            h, x = s[k] - s[prev], q[prev]
            k1 = _row_space_rate(nominal, x, y)
            k2 = _row_space_rate(nominal, x + 0.5 * h * k1, y)
            k3 = _row_space_rate(nominal, x + 0.5 * h * k2, y)
            k4 = _row_space_rate(nominal, x + h * k3, y)
            q[k] = x + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6
    return q


__all__ = [
    "CROSSING_SEED",
    "LOCKED",
    "PATH_AMPLITUDE",
    "Q_FOLD_8DOF",
    "Q_SINGULAR",
    "Q_SINGULAR_8DOF",
    "S_MID",
    "crossing_weights",
    "find_fold_configuration",
    "find_singular_configuration",
    "fold_measure",
    "path_direction",
    "path_sigma6",
    "row_space_path",
    "sigma6",
    "singular_arms",
    "singular_trajectory",
]
