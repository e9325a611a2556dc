"""Point IK: iterate toward one target until both tolerances hold, optionally with restarts."""

from __future__ import annotations

import numpy as np

from fpik_pin.exceptions import MeasurementError, ParameterError
from fpik_pin.kernels.common import OK
from fpik_pin.plant import Plant
from fpik_pin.pose import check_pose12, orientation_error, position_error
from fpik_pin.robot import Robot
from fpik_pin.solvers import PseudoinverseSolver, Solver
from fpik_pin.tracking.driver import (
    JointLimits,
    Run,
    check_inputs,
    check_joint_limits,
    commanded,
    stop_status,
)
from fpik_pin.tracking.result import SolveResult
from fpik_pin.tracking.sensor import Reader, first_reading


def _check_count(name: str, value: object, least: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{name} must be a whole number >= {least}, got {value!r}")
    if value < least:
        raise ParameterError(f"{name} must be >= {least}, got {value}")
    return int(value)


def _check_tolerance(name: str, value: object) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ParameterError(f"{name} must be a number > 0, got {value!r}")
    if not (np.isfinite(value) and value > 0):
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def _wrappable(robot: Robot, limits: np.ndarray) -> np.ndarray | None:
    """Revolute joints whose range spans a full turn or more (e.g. UR's ±2π), or None."""
    n = robot.nq
    span = limits[n:] - limits[:n]
    revolute = np.array([kind == "revolute" for kind in robot.joint_types])
    full = revolute & np.isfinite(span) & (span >= 2 * np.pi)
    return full if full.any() else None


def _wrap(q: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Entries of q outside their range moved by whole turns into it (the others kept)."""
    n, turn = len(q), 2 * np.pi
    lower, upper = limits[:n], limits[n:]
    q = np.asarray(q, dtype=float)
    q = np.where(q > upper, q - turn * np.ceil((q - upper) / turn), q)
    return np.where(q < lower, q + turn * np.ceil((lower - q) / turn), q)


def solve(
    robot: Robot,
    plant: Plant,
    target: np.ndarray,
    q0: np.ndarray,
    solver: Solver | None = None,
    *,
    tol_position: float = 1e-6,
    tol_orientation: float = 1e-6,
    max_iter: int = 500,
    joint_limits: JointLimits = "clamp",
) -> SolveResult:
    """Point IK: iterate toward one target pose until both tolerances hold.

    Args:
        robot: The nominal model.
        plant: The real arm (``ModelPlant(robot)`` for plain IK).
        target: Target pose, pose12, shape (12,).
        q0: Start configuration, shape (nq,).
        solver: Default the pseudoinverse (point IK wants fast convergence).
        tol_position: Position tolerance [m], > 0.
        tol_orientation: Orientation tolerance [rad], > 0.
        max_iter: Iteration budget, >= 1.
        joint_limits: ``"clamp"`` (default): q0 and every step are clamped into the nominal
            model's joint limits (see :func:`~fpik_pin.tracking.track`), so the answer is
            within them; revolute joints whose range spans a full turn or more (UR arms:
            ±2π) are first moved by whole turns into the range (the same pose, where a
            clamp would pin them to a limit). ``"ignore"``: no limits.

    Returns:
        The final q, errors, iteration count and status.
    """
    limits = check_joint_limits(joint_limits, robot)
    target = check_pose12(target, "target")
    q = check_inputs(robot, plant, q0)
    wrap = None
    if joint_limits == "clamp":  # a start is a guess: start within the limits, too
        q = np.clip(q, limits[: robot.nq], limits[robot.nq :])
        wrap = _wrappable(robot, limits)
    max_iter = _check_count("max_iter", max_iter, 1)
    tol_position = _check_tolerance("tol_position", tol_position)
    tol_orientation = _check_tolerance("tol_orientation", tol_orientation)
    solver = solver if solver is not None else PseudoinverseSolver()
    if not isinstance(solver, Solver):
        raise ParameterError(f"solver must be a fpik_pin Solver, got {type(solver).__name__}")
    solver.reset(robot, q)
    run = Run(robot, plant, solver, target[None, :], q, np.zeros(1), None, [max_iter],
              joint_limits, limits)  # fmt: skip
    reader = Reader(plant)
    f = first_reading(reader, q)

    def reached(pose: np.ndarray) -> bool:
        return bool(
            position_error(target, pose) <= tol_position
            and orientation_error(target, pose) <= tol_orientation
        )

    it = 0
    status = "max_iter"
    while it < max_iter:
        if reached(f):
            status = "converged"
            break
        proposal = solver.step(robot, q, f, target).q
        if wrap is not None:  # a turn more or less is the same pose: stay off the limit
            proposal = np.where(wrap, _wrap(proposal, limits), proposal)
        q_new, code, _ = commanded(proposal, q, run)
        it += 1
        if code != OK:
            status = stop_status(code)
            break
        try:
            f_new = reader.read(q_new)
        except MeasurementError as exc:
            status = f"plant fault: {exc}"
            break
        if f_new is not None:
            q, f = q_new, f_new
    else:
        if reached(f):
            status = "converged"
    return SolveResult(
        q=q,
        position_error=float(position_error(target, f)),
        orientation_error=float(orientation_error(target, f)),
        iterations=it,
        measurements=reader.measurements,
        status=status,
    )


def solve_with_restarts(
    robot: Robot,
    plant: Plant,
    target: np.ndarray,
    q0: np.ndarray,
    solver: Solver | None = None,
    *,
    restarts: int = 0,
    rng: np.random.Generator | None = None,
    tol_position: float = 1e-6,
    tol_orientation: float = 1e-6,
    max_iter: int = 500,
    joint_limits: JointLimits = "clamp",
) -> tuple[SolveResult, int]:
    """Point IK from q0, then from random configurations until one run converges.

    Args:
        robot: The nominal model.
        plant: The real arm (``ModelPlant(robot)`` for plain IK).
        target: Target pose, pose12, shape (12,).
        q0: The first start configuration.
        solver: As in :func:`solve` (default: pseudoinverse).
        restarts: How many extra starts, drawn by ``robot.random_configuration``, ≥ 0.
        rng: Their random generator (default: seeded with 0, so runs repeat exactly).
        tol_position: Position tolerance [m].
        tol_orientation: Orientation tolerance (geodesic) [rad].
        max_iter: Iterations per start.
        joint_limits: ``"clamp"`` (default) or ``"ignore"`` (as in :func:`solve`).

    Returns:
        (the first converged result, or the one with the smallest position error when none
        converged; the number of starts used).

    Raises:
        ParameterError: ``restarts`` < 0.
    """
    restarts = _check_count("restarts", restarts, 0)
    if rng is not None and not isinstance(rng, np.random.Generator):
        raise ParameterError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    rng = rng if rng is not None else np.random.default_rng(0)
    best: SolveResult | None = None
    start = np.asarray(q0, dtype=float)
    for attempt in range(restarts + 1):
        if attempt:
            start = robot.random_configuration(rng)
        result = solve(
            robot,
            plant,
            target,
            start,
            solver,
            tol_position=tol_position,
            tol_orientation=tol_orientation,
            max_iter=max_iter,
            joint_limits=joint_limits,
        )
        if result.converged:
            return result, attempt + 1
        if best is None or result.position_error < best.position_error:
            best = result
    assert best is not None
    return best, restarts + 1


__all__ = ["solve", "solve_with_restarts"]
