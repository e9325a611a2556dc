"""Point IK: iterate toward one target until both tolerances hold, optionally with restarts.

:class:`PointIK` checks its settings once, then per target runs starts (the given q0, then
random configurations within the limits) until one converges or the time budget is spent,
and applies the joint-limit mode ("wrap": converged revolute joints turned into the limits).
Each start's iterations are :mod:`fpik_pin.tracking.point_loop`'s: a solver with a compiled
twin on a noise-free model plant runs the compiled inner loop (per iteration one compiled
call, :func:`fpik_pin.kernels.lockstep.point_step`: measure, test the tolerances and the stall
rule, the solver's kernel, the commit rule; and the two Pinocchio calls; the workspace is
built once and reused by every restart). Any other solver or plant runs the same loop in
Python (``solver.step`` / ``plant.measure``), with the same rules.
"""

from __future__ import annotations

import dataclasses
import math
import operator
import time
from typing import Literal

import numpy as np

from fpik_pin.exceptions import MeasurementError, ParameterError
from fpik_pin.kernels.common import WRAP_MOVED, WRAP_OUTSIDE, pose12_ok, wrap_turns
from fpik_pin.plant import Plant
from fpik_pin.pose import ORTHONORMAL_TOL, check_pose12, orientation_error, position_error
from fpik_pin.robot import Robot
from fpik_pin.solvers import PseudoinverseSolver, Solver
from fpik_pin.tracking import fast
from fpik_pin.tracking.point_loop import (
    STALLED,
    CompiledStarts,
    StartRules,
    generic_start,
)
from fpik_pin.tracking.result import SolveResult
from fpik_pin.tracking.run import Run, check_inputs, check_joint_limits
from fpik_pin.tracking.schedule import MAX_ITERATIONS
from fpik_pin.tracking.sensor import Reader, weights_rotation

#: At most this many extra starts (each draws a configuration and runs up to max_iter).
MAX_RESTARTS = 10**6


def _check_count(name: str, value: object, least: int, most: int = MAX_ITERATIONS) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{name} must be a whole number >= {least}, got {value!r}")
    if value < least:
        raise ParameterError(f"{name} must be >= {least}, got {value}")
    if value > most:
        raise ParameterError(f"{name} must be <= {most:g}, got {value}")
    return int(value)


def _check_tolerance(name: str, value: object) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ParameterError(f"{name} must be a number > 0, got {value!r}")
    if not (np.isfinite(value) and value > 0):
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def _check_patience(value: object) -> int:
    if value is None:
        return 0
    return _check_count("patience", value, 1)


def _check_budget(value: object) -> float | None:
    if value is None:
        return None
    return _check_tolerance("time_budget", value)


#: Status of a start whose solution lies outside the joint limits.
OUTSIDE = "outside the joint limits"
#: Readings taken at a result moved into the limits before its errors count as unknown.
MOVED_READS = 5
#: Point IK's joint-limit mode that wraps converged revolute joints into their limits.
WRAP = "wrap"
POINT_LIMITS = ("ignore", "clamp", WRAP)
PointLimits = Literal["ignore", "clamp", "wrap"]


class PointIK:
    """Point IK on one robot for many targets: checked once, the workspace built once.

    TRAC-IK's usage: build it, then call :meth:`solve` per target. :func:`solve` and
    :func:`solve_with_restarts` are one-call forms of it.

    Args:
        robot: The nominal model.
        plant: The real arm (``ModelPlant(robot)`` for plain IK).
        solver: Default the pseudoinverse (point IK wants fast convergence).
        tol_position: Position tolerance [m], > 0.
        tol_orientation: Orientation tolerance (geodesic) [rad], > 0; not judged when the
            solver's F weights no rotation entry (a position-only task).
        max_iter: Iterations per start, >= 1.
        joint_limits: ``"ignore"``, ``"clamp"`` each step into the nominal model's joint
            limits (see :func:`~fpik_pin.tracking.track`), or ``"wrap"``: steps are not
            clamped; a converged q has its revolute joints moved by whole turns into their
            limits, and when it still lies outside them the start fails (status
            :data:`OUTSIDE`) and the next one follows. Either of the last two returns a q
            within the limits.
        restarts: Extra starts per target after the given q0, drawn uniformly within the
            joint limits (as ``robot.random_configuration``), >= 0.
        rng: Their random generator (default: seeded with 0, so runs repeat exactly).
        patience: Stop a start early (status ``"stalled"``) when its error, max(position error /
            tol_position, orientation error / tol_orientation), has not fallen by 1 % in this
            many iterations; None: never.
        time_budget: Seconds per target for all its starts together (as TRAC-IK's timeout);
            when it runs out the best result so far is returned (status ``"time budget
            spent"`` if that start was cut short); None: no limit.
    """

    def __init__(
        self,
        robot: Robot,
        plant: Plant,
        solver: Solver | None = None,
        *,
        tol_position: float = 1e-6,
        tol_orientation: float = 1e-6,
        max_iter: int = 500,
        joint_limits: PointLimits = "clamp",
        restarts: int = 0,
        rng: np.random.Generator | None = None,
        patience: int | None = None,
        time_budget: float | None = None,
    ):
        if joint_limits not in POINT_LIMITS:
            raise ParameterError(
                f"joint_limits {joint_limits!r} is not one of: {', '.join(POINT_LIMITS)}"
            )
        self.wrap = joint_limits == WRAP
        check_joint_limits("clamp" if self.wrap else joint_limits, robot)
        if self.wrap:
            joint_limits = "ignore"  # the steps; the limits are enforced on convergence
        check_inputs(robot, plant, robot.middle_configuration())
        self.max_iter = _check_count("max_iter", max_iter, 1)
        self.tol_p = _check_tolerance("tol_position", tol_position)
        self.tol_o = _check_tolerance("tol_orientation", tol_orientation)
        self.restarts = _check_count("restarts", restarts, 0, MAX_RESTARTS)
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise ParameterError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.patience = _check_patience(patience)
        self.time_budget = _check_budget(time_budget)
        self.robot, self.plant, self.joint_limits = robot, plant, joint_limits
        self.solver = solver if solver is not None else PseudoinverseSolver()
        if not isinstance(self.solver, Solver):
            raise ParameterError(
                f"solver must be a fpik_pin Solver, got {type(self.solver).__name__}"
            )
        self._bind_robot()
        self._compiled_starts = CompiledStarts()
        self.compiled_ok: bool | None = None
        self._lane_of: tuple = (None, None, None, None)

    def _bind_robot(self) -> None:
        """The limits and start bounds of ``self.robot`` (again when another robot is set)."""
        robot = self.robot
        self.limits = check_joint_limits("clamp", robot)
        self._lo_limit = self.limits[: robot.nq].copy()
        # Whole turns toward a lower limit: none for a joint without one (no range in the URDF).
        revolute = np.array([t == "revolute" for t in robot.joint_types])
        self._turns = revolute & np.isfinite(self._lo_limit)
        self._hi_limit = self.limits[robot.nq :].copy()
        # robot.random_configuration's bounds, drawn from with the same call.
        lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
        hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
        wide = (hi - lo) > 2 * np.pi
        self._lo, self._hi = np.where(wide, -np.pi, lo), np.where(wide, np.pi, hi)
        self._span = self._hi - self._lo
        self._bound_to = robot

    def _start_rules(self) -> StartRules:
        # Read at each start, so settings changed after construction take effect (an F set
        # since is validated by the solver's reset before this).
        # A position-only task (F = 0 on the rotation) asks for no orientation.
        rotation = weights_rotation(self.solver.F)
        tol_o = self.tol_o if rotation else math.inf
        return StartRules(self.max_iter, self.tol_p, tol_o, self.patience, rotation)

    def solve(self, target: np.ndarray, q0: np.ndarray) -> tuple[SolveResult, int]:
        """Point IK toward ``target`` (pose12) from q0, then from random starts.

        Returns:
            (the first converged result, or the one with the smallest position error when
            none converged; the number of starts used). Its orientation error is NaN when
            the readings were positions only: nothing measured it.
        """
        target = np.asarray(target, dtype=float)
        if target.shape != (12,) or not pose12_ok(target, ORTHONORMAL_TOL):
            target = check_pose12(target, "target")  # raises, naming what is wrong
        start = check_inputs(self.robot, self.plant, q0)
        if self.robot is not self._bound_to:  # a robot set after construction: its limits
            self._bind_robot()
        deadline = None if self.time_budget is None else time.perf_counter() + self.time_budget
        best: SolveResult | None = None
        for attempt in range(self.restarts + 1):
            if attempt:
                # rng.uniform(lo, hi)'s draws (lo + (hi - lo) u), without its broadcasting.
                start = self._lo + self._span * self.rng.random(self._span.size)
            result = self._start(target, start, deadline)
            if result.converged:
                return result, attempt + 1
            if best is None or result.position_error < best.position_error:
                best = result
            if deadline is not None and time.perf_counter() > deadline:
                return self._within(best), attempt + 1
        assert best is not None
        return self._within(best), self.restarts + 1

    def _within(self, result: SolveResult) -> SolveResult:
        """A result that did not converge, moved into the limits when ``wrap`` let it out.

        Unclamped steps may leave the limits (a winding start, a diverging one): its q turns
        by whole turns toward the limits and is then clamped, and its errors are measured
        again there, so "wrap" never returns a q outside the limits, converged or not.
        """
        if not self.wrap or result.converged:
            return result
        moved = np.empty_like(result.q)
        wrap_turns(result.q, self._lo_limit, self._hi_limit, self._turns, moved)
        moved = np.clip(moved, self._lo_limit, self._hi_limit)
        if np.array_equal(moved, result.q):
            return result
        return self._measured_at(result, moved)

    def _measured_at(self, result: SolveResult, q: np.ndarray) -> SolveResult:
        """The result moved to q, its errors measured there (a lost reading taken again).

        Raises:
            MeasurementError: A plant fault, or :data:`MOVED_READS` readings lost.
        """
        reader = Reader(self.plant)
        f = None
        while f is None and reader.measurements < MOVED_READS:
            f = reader.read(q)
        if f is None:
            raise MeasurementError(
                f"the reading at the result moved into the joint limits was lost "
                f"{MOVED_READS} times (the last: {reader.last_drop}); its errors are unknown"
            )
        eo = math.nan if reader.position_only else float(orientation_error(self.target_now, f))
        return dataclasses.replace(
            result, q=q, position_error=float(position_error(self.target_now, f)),
            orientation_error=eo, measurements=result.measurements + reader.measurements,
        )  # fmt: skip

    def _start(self, target, q0, deadline) -> SolveResult:
        self.target_now = target
        result = self._iterate(target, q0, deadline, self.joint_limits)
        if self.wrap and result.converged:
            result = self._wrapped(result)
            if result.status == OUTSIDE:
                # A solution beyond the limits: go on from it clamped into them, where a
                # redundant arm can often slide to one within.
                n = self.robot.nq
                q = np.clip(result.q, self.limits[:n], self.limits[n:])
                again = self._iterate(target, q, deadline, "clamp")
                if again.converged:
                    again = dataclasses.replace(
                        again, iterations=result.iterations + again.iterations,
                        measurements=result.measurements + again.measurements,
                    )  # fmt: skip
                    return again
        return result

    def _iterate(self, target, q0, deadline, joint_limits) -> SolveResult:
        self.solver.reset(self.robot, q0)
        run = Run(self.robot, self.plant, self.solver, target[None, :], q0, np.zeros(1), None,
                  [self.max_iter], joint_limits, self.limits)  # fmt: skip
        # Settings are public: a robot, plant or solver set after construction, or a solver
        # whose kernel changed (None: its parameters now have no twin), is checked anew.
        compiled = self.solver.compiled_step()
        kernel = None if compiled is None else compiled.core
        lane_of = (self.robot, self.plant, self.solver, kernel)
        if any(map(operator.is_not, lane_of, self._lane_of)):
            self.compiled_ok, self._lane_of = fast.fusable(run), lane_of
        rules = self._start_rules()
        if self.compiled_ok:  # (a plant's noise is read by each start: it may change)
            result = self._compiled_starts.run(run, compiled, rules, deadline)
            if result is not None:
                return result
        return generic_start(run, rules, deadline)

    def _wrapped(self, result: SolveResult) -> SolveResult:
        """A converged result with its revolute joints turned into the limits, or a failure."""
        moved = np.empty_like(result.q)
        where = wrap_turns(result.q, self._lo_limit, self._hi_limit, self._turns, moved)
        if where != WRAP_OUTSIDE:
            if where == WRAP_MOVED:
                # The same pose to rounding: measured again, so the errors are at this q.
                moved_result = self._measured_at(result, moved)
                ok = (
                    moved_result.position_error <= self.tol_p
                    and not moved_result.orientation_error > self._start_rules().tol_o
                )  # fmt: skip (NaN: not measured)
                return dataclasses.replace(moved_result, status="converged" if ok else "max_iter")
            return result
        return dataclasses.replace(result, status=OUTSIDE)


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
    joint_limits: PointLimits = "clamp",
    patience: int | None = None,
    time_budget: float | None = None,
) -> SolveResult:
    """Point IK: iterate toward one target pose until both tolerances hold.

    Args:
        robot: The nominal model.
        plant: The real arm (``ModelPlant(robot)`` for plain IK).
        target: Target pose, pose12, shape (12,).
        q0: Start configuration, shape (nq,).
        solver: Default the pseudoinverse (point IK wants fast convergence).
        tol_position: Position tolerance [m], > 0.
        tol_orientation: Orientation tolerance [rad], > 0 (not judged for a position-only
            task, as in :class:`PointIK`).
        max_iter: Iteration budget, >= 1.
        joint_limits: ``"ignore"``, ``"clamp"`` or ``"wrap"`` (see :class:`PointIK`).
        patience: Stop early (status ``"stalled"``) when the error, max(position error /
            tol_position, orientation error / tol_orientation), has not fallen by 1 % in
            this many iterations; None: never.
        time_budget: Stop (status ``"time budget spent"``) after this many seconds; None:
            no limit.

    Returns:
        The final q, errors, iteration count and status.
    """
    point = PointIK(
        robot, plant, solver, tol_position=tol_position, tol_orientation=tol_orientation,
        max_iter=max_iter, joint_limits=joint_limits, patience=patience, time_budget=time_budget,
    )  # fmt: skip
    return point.solve(target, q0)[0]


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
    joint_limits: PointLimits = "clamp",
    patience: int | None = None,
    time_budget: float | None = None,
) -> tuple[SolveResult, int]:
    """Point IK from q0, then from random configurations until one run converges.

    Args:
        robot: The nominal model.
        plant: The real arm (``ModelPlant(robot)`` for plain IK).
        target: Target pose, pose12, shape (12,).
        q0: The first start configuration.
        solver: As in :func:`solve` (default: pseudoinverse).
        restarts: How many extra starts, drawn uniformly within the joint limits
            (``robot.random_configuration``), ≥ 0.
        rng: Their random generator (default: seeded with 0, so runs repeat exactly).
        tol_position: Position tolerance [m].
        tol_orientation: Orientation tolerance (geodesic) [rad].
        max_iter: Iterations per start.
        joint_limits: ``"ignore"``, ``"clamp"`` or ``"wrap"`` (see :class:`PointIK`).
        patience: As in :func:`solve`: a stalled start gives way to the next one.
        time_budget: Seconds for all starts together (as TRAC-IK's timeout); None: no limit.
            When it runs out, the best result so far is returned.

    Returns:
        (the first converged result, or the one with the smallest position error when none
        converged; the number of starts used).

    Raises:
        ParameterError: ``restarts`` < 0.
    """
    point = PointIK(
        robot, plant, solver, tol_position=tol_position, tol_orientation=tol_orientation,
        max_iter=max_iter, joint_limits=joint_limits, restarts=restarts, rng=rng,
        patience=patience, time_budget=time_budget,
    )  # fmt: skip
    return point.solve(target, q0)


__all__ = ["OUTSIDE", "STALLED", "WRAP", "PointIK", "solve", "solve_with_restarts"]
