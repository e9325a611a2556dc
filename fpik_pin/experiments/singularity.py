"""The singularity study: a trajectory of the real arm through a singular configuration.

The paper's central claim is that inversion-based solvers jump near singularities while the FPI
does not. To test it we need a singular configuration of the *exact* arm: σ6, the sixth
singular value of its frame Jacobian, ≈ 0. :func:`find_singular_configuration` finds one by
descending σ6 from random starts; :data:`Q_SINGULAR` is the configuration it finds with the
default seed, kept as data so the scenario does not depend on the search (a test re-runs the
search and checks both).

The trajectory: q(s) = Q_SINGULAR + (s - s_mid) A d on the exact arm, with d a fixed unit
direction, so the target poses x^N(s) = f(q(s)) are exactly reachable and pass through the
singular pose at s = s_mid.
"""

from __future__ import annotations

import numpy as np

from fpik_pin.robot import Robot

#: Found by ``find_singular_configuration(paper_arm("exact"), np.random.default_rng(0))``.
Q_SINGULAR = np.array(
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
#: Direction of the joint path through Q_SINGULAR (unit, drawn once with seed 1).
DIRECTION_SEED = 1
#: Joint travel along the path [rad] over s in [0, 1].
PATH_AMPLITUDE = 0.4
#: Where the path crosses Q_SINGULAR.
S_MID = 0.5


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


def path_direction() -> np.ndarray:
    """The unit joint direction d of the path through :data:`Q_SINGULAR`."""
    d = np.random.default_rng(DIRECTION_SEED).normal(size=Q_SINGULAR.size)
    return d / np.linalg.norm(d)


def singular_trajectory(exact: Robot, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q(s) (K, 8), targets (K, 12)) of the real arm's path through the singularity."""
    q = Q_SINGULAR[None, :] + ((s - S_MID) * PATH_AMPLITUDE)[:, None] * path_direction()[None, :]
    return q, np.array([exact.pose12(qk) for qk in q])


def path_sigma6(robot: Robot, q_path: np.ndarray) -> np.ndarray:
    """σ6 of ``robot`` at each configuration of a solver's joint path, shape (K,)."""
    return np.array([sigma6(robot, q) for q in q_path])


__all__ = [
    "PATH_AMPLITUDE",
    "Q_SINGULAR",
    "S_MID",
    "find_singular_configuration",
    "path_direction",
    "path_sigma6",
    "sigma6",
    "singular_trajectory",
]
