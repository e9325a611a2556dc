"""The online loop: a controller that commands q and reads its sensor at its own rate.

:class:`Tracker` carries what one run needs between two sensor readings: the solver and its
state, the last accepted (q, measurement) pair, the commit rule (finite, divergence, joint
limits), lost readings, the guards (:mod:`fpik_pin.tracking.guards`, each off by default: a
bound on each command's change, drops of repeated or impossible readings, watchdogs on lost
readings and on the tracking error) and a record of the accepted pairs. The tracking driver's
generic lane is built on it; a real control loop uses it directly::

    tracker = fp.Tracker(robot, fp.PseudoinverseSolver())
    tracker.reset(q0, sensor.read())
    while running:
        q_cmd = tracker.step(target)        # the next joint command [rad or m]
        arm.send(q_cmd)
        tracker.observe(sensor.read())      # the pose reached, or None when the reading is lost
"""

from __future__ import annotations

import warnings
from collections import deque
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import (
    ConfigurationError,
    MeasurementError,
    ParameterError,
    StepRejectedError,
)
from fpik_pin.kernels.commit import OK
from fpik_pin.pose import check_pose12
from fpik_pin.robot import Robot
from fpik_pin.solvers import PseudoinverseSolver, Solver
from fpik_pin.tracking import guards as guard
from fpik_pin.tracking.commit import commit_command, stop_status
from fpik_pin.tracking.sensor import (
    check_position_task,
    check_reading,
    is_position_only,
    stand_in_pose12,
    weights_rotation,
)


def check_view(view: Any) -> Any:
    """``view``: None, or anything with an ``update(q, target, measured)`` method.

    Raises:
        ParameterError: Anything else.
    """
    if view is not None and not callable(getattr(view, "update", None)):
        raise ParameterError(
            f"view must have an update(q, target, measured) method, got {type(view).__name__}"
        )
    return view


class Tracker:
    """One run's state between sensor readings (see the module doc for the loop).

    Args:
        robot: The nominal model (the only model the solver sees).
        solver: Default: the pseudoinverse with measured feedback. It holds the run's
            state (a learned model, filters), so two Trackers stepped in turn need a solver
            each (``copy.deepcopy``): one shared changed both runs (measured: the secant's
            error 4e-9 m alone, 1e-4 m shared; the FPI sized for another arm commanded
            made-up joint values). :meth:`step` raises once the solver was reset for another
            run (another Tracker's reset, :func:`~fpik_pin.tracking.track`, point IK).
        joint_limits: ``"clamp"`` (default: every command is clamped into the URDF limits) or
            ``"ignore"``.
        record: Keep the accepted (q, measurement) pairs (:attr:`history`): True, every one,
            about 0.45 KB a pair (8 joints) without bound (a loop at 1 kHz: 1.6 GB an hour);
            or a whole number N >= 1, the last N pairs only.
        max_step: None (default), or the largest change of a joint between two consecutive
            commands [rad or m], one number or one per joint (:meth:`step` bounds it).
        max_lost: None (default), or how many readings in a row may be lost before
            :meth:`observe` raises a :class:`~fpik_pin.exceptions.MeasurementError`.
        repeated: ``"accept"`` (default) or ``"drop"``: a reading equal, bit for bit, to the
            last accepted one although the command moved is lost (a slow sensor's frame).
        max_innovation: None (default), or a distance [m]: a reading whose position moved
            farther than this beyond a link-length bound on the tool's move is lost.
        max_position_error: None (default), or a bound [m] on the tracking error (an accepted
            reading's position against its command's target): :meth:`observe` raises a
            :class:`~fpik_pin.exceptions.TrackingError` beyond it.
        max_orientation_error: The same [rad], on the angle between the rotations (< π).
        max_model_residual: None (default), or a bound [m] on an accepted reading's distance
            from the model's tool position at its joint values (a sensor that drifted):
            :meth:`observe` raises a :class:`~fpik_pin.exceptions.TrackingError` beyond it.

            These are the guards, each off by default: the paper's runs and earlier results
            stay as they were, and the error bounds have no default that fits every task (a
            run's start error and lag are the user's: a fixed bound would stop legitimate
            runs or catch nothing). Their rules, in full:
            :func:`fpik_pin.tracking.guards.check_guards`. Each is an attribute too, checked
            when set and in force from the next step or reading: e.g. a bound on the error
            armed once the arm has reached the path.
        view: Anything with ``update(q, target, measured)``, told after every reading, e.g.
            a :class:`fpik_pin.viz.stream.LiveView` (a live meshcat scene at a bounded rate).

    Attributes:
        q: The last q whose measurement was accepted [rad or m].
        measured: That measurement, pose12.
        steps: Commands issued. dropped: Readings lost (None, non-finite, not a rotation, or
            dropped by a guard).
        lost_in_a_row: Readings lost since the last accepted one. last_drop: Why the last
            reading was lost ("" before any).
        last_info: The last step's diagnostics (the solver's, plus ``step_norm``).
    """

    max_step = guard.GuardAttribute()
    max_lost = guard.GuardAttribute()
    repeated = guard.GuardAttribute()
    max_innovation = guard.GuardAttribute()
    max_position_error = guard.GuardAttribute()
    max_orientation_error = guard.GuardAttribute()
    max_model_residual = guard.GuardAttribute()

    def __init__(
        self,
        robot: Robot,
        solver: Solver | None = None,
        *,
        joint_limits: str = "clamp",
        record: bool | int = False,
        max_step: Any = None,
        max_lost: int | None = None,
        repeated: str = "accept",
        max_innovation: float | None = None,
        max_position_error: float | None = None,
        max_orientation_error: float | None = None,
        max_model_residual: float | None = None,
        view: Any = None,
    ):
        if not isinstance(robot, Robot):
            raise ParameterError(f"robot must be a fpik_pin Robot, got {type(robot).__name__}")
        self.robot = robot
        self.solver = solver if solver is not None else PseudoinverseSolver()
        if not isinstance(self.solver, Solver):
            raise ParameterError(f"solver must be a fpik_pin Solver, got {type(solver).__name__}")
        self.joint_limits = joint_limits
        self._bind()
        # True: every pair; N: the last N (a long-running loop's memory stays bounded).
        if isinstance(record, bool):
            self._record, self._keep = record, None
        else:
            self._record, self._keep = True, checks.whole("record", record, 1)
        self._guards = guard.check_guards(
            robot,
            max_step=max_step,
            max_lost=max_lost,
            repeated=repeated,
            max_innovation=max_innovation,
            max_position_error=max_position_error,
            max_orientation_error=max_orientation_error,
            max_model_residual=max_model_residual,
        )
        self.view = check_view(view)
        self._target: np.ndarray | None = None
        #: Readings are positions only (3 values): the task must not weight the rotation.
        self.position_only = False
        self.q: np.ndarray | None = None
        self.measured: np.ndarray | None = None
        self._pending: np.ndarray | None = None

    def _bind(self) -> None:
        """What ``robot`` and ``joint_limits`` decide: the clamp's limits, free and turning joints.

        Again at a (re)start when either was set after construction (the commit rule reads
        the limits unchecked).
        """
        from fpik_pin.tracking.run import check_joint_limits, rangeless_joints

        robot, mode = self.robot, self.joint_limits
        self._limits = check_joint_limits(mode, robot)
        self._clamp = mode == "clamp"
        #: Joints whose URDF range is empty: clamping leaves them free (reset warns once).
        self._free = rangeless_joints(robot) if self._clamp else []
        #: Continuous joints wind on without bound: divergence is judged on their step.
        turning = np.array([kind == "continuous" for kind in robot.joint_types])
        self._turning = turning if turning.any() else None
        self._lever: np.ndarray | None = None  # the links' bound, made when first needed
        self._bound = (robot, mode)

    def reset(self, q0: np.ndarray, measured: np.ndarray) -> None:
        """Starts a run at q0, whose measured pose is ``measured``.

        ``measured`` is a pose12, or a position [m] of a position-only sensor (which needs
        F = 0 on the rotation entries).

        A reset that raises leaves no run: :meth:`step` then raises until a reset succeeds.
        The first one warns (UserWarning) of joints the clamp leaves free (no URDF range).

        Raises:
            ConfigurationError: A bad q0.
            MeasurementError: ``measured`` is not a usable pose12 (a run cannot start
                without one).
        """
        self._stop()  # a refused reset must not leave the earlier run to step on from
        self._rebind()
        q0 = self.robot.check_q(q0).copy()
        # Each run's own sensor: an earlier run's (or a refused) position-only reading is not kept.
        self.position_only = is_position_only(measured)
        f, why = check_reading(measured)
        if f is None:
            raise MeasurementError(f"the first measurement (at q0) failed: {why}; cannot start")
        self.solver.reset(self.robot, q0)
        self.start(q0, f)
        if self._free:  # once: track's results say it in their warnings instead
            warnings.warn(
                f"joints {', '.join(self._free)} of {self.robot.name} have no range in the "
                "URDF (lower >= upper): not clamped",
                UserWarning,
                stacklevel=2,
            )
            self._free = []
        where = self.robot.outside_limits(q0) if self.joint_limits == "clamp" else None
        if where is not None:  # a unit slip, or limits the arm does not have: say it
            warnings.warn(
                f"q0 of {self.robot.name} is outside the joint limits: {where}; the next "
                "command is clamped into them",
                UserWarning,
                stacklevel=2,
            )

    def start(self, q0: np.ndarray, measured: np.ndarray) -> None:
        """:meth:`reset` for a solver already reset at q0 and a checked first reading.

        Raises:
            ConfigurationError: A bad q0. MeasurementError: ``measured`` is not a usable reading.
        """
        self._stop()
        self._rebind()
        q0 = self.robot.check_q(q0).copy()  # the caller may refill its array
        if is_position_only(measured):
            self.position_only = True
        measured, why = check_reading(measured)
        if measured is None:
            raise MeasurementError(f"the first measurement (at q0) failed: {why}; cannot start")
        self._guards = guard.check_guards(self.robot, **self._guards.options())  # robot may be new
        if self.position_only:
            self.switch_to_positions()
        self.q, self.measured = q0, measured
        self._pending = None
        self._sent = q0.copy()  # the last command: where the arm is asked to be
        self._run_token = self.solver.run_token  # another reset of the solver ends this run
        self.steps = 0
        self.dropped = 0
        self.lost_in_a_row = 0
        self.last_drop = ""
        self.last_info: dict[str, float] = {}
        self._history: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=self._keep)
        if self._record:
            self._history.append((q0.copy(), measured.copy()))

    def _rebind(self) -> None:
        """:meth:`_bind` again when ``robot`` or ``joint_limits`` was set since."""
        robot, mode = self._bound
        if self.robot is not robot or self.joint_limits != mode:
            self._bind()

    def _stop(self) -> None:
        """No run: the state a failed (re)start leaves."""
        self.q = self.measured = self._pending = None

    def _checked_target(self, target: np.ndarray) -> np.ndarray:
        """A checked pose12 target; a position-only one gets a stand-in identity rotation."""
        if np.shape(target) != (3,):
            return check_pose12(target, "target")
        if weights_rotation(self.solver.F):
            raise ParameterError(
                f"a position-only target (3 values) needs a solver that weights no rotation "
                f"entry, but {self.solver.name}'s F does: give it F = 0 on the 9 rotation "
                "entries (F=[0]*9+[1]*3), or a pose12 target"
            )
        if self._guards.max_orientation_error is not None:  # its rotation would be made up
            raise ParameterError(
                "a position-only target (3 values) has no rotation for max_orientation_error "
                "to judge: give a pose12 target, or leave max_orientation_error None"
            )
        return stand_in_pose12(checks.finite_array("target", target, (3,), what="positions [m]"))

    def step(self, target: np.ndarray, *, checked: bool = False) -> np.ndarray:
        """The next joint command toward ``target`` (pose12), from the last accepted state.

        Args:
            target: The target pose x^N, pose12; or a position only (3 values [m]) when the
                solver's F weights no rotation entry.
            checked: The target was validated already (the driver checks a trajectory once).

        A command whose reading never came (no :meth:`observe` since) is superseded: the
        solver's state is rolled back as for a lost reading.

        Returns:
            The command q [rad or m] (a copy), within the limits when clamping, and within
            ``max_step`` of the last command when given.

        Raises:
            ConfigurationError: No run (before :meth:`reset`), or the solver was reset for
                another run since.
            ParameterError: A target that is not a pose12, or a position-only target for a
                solver whose F weights the rotation.
            StepRejectedError: The proposal is non-finite or diverged (beyond ±DIVERGED_Q; a
                continuous joint's angle less whole turns, so it may wind on); the
                Tracker's q and reading are unchanged, the solver's state keeps the step
                (as the compiled lane's, where a rejected step ends the run).
        """
        if self.q is None:
            raise ConfigurationError("Tracker.step before reset: call reset(q0, measured) first")
        if self.solver.run_token is not self._run_token:
            raise ConfigurationError(
                f"solver {self.solver.name} was reset for another run since this Tracker's "
                "reset (a solver holds one run's state): give each Tracker its own solver "
                "(copy.deepcopy(solver)), or reset this Tracker"
            )
        if not checked:
            target = self._checked_target(target)
        if self._pending is not None:  # the last command's reading never came: superseded
            self.solver.rollback()
        self.solver.checkpoint()  # a lost reading rolls the step back (observe)
        result = self.solver.step(self.robot, self.q, self.measured, target)
        command, code, norm = commit_command(
            self.solver.name, result.q, self.q, self._limits, self._clamp, self._turning
        )
        if code != OK:
            raise StepRejectedError(stop_status(code), code)
        bound = self._guards.max_step
        if bound is not None:
            # From the last command (the arm's goal even when its reading was lost).
            np.clip(command, self._sent - bound, self._sent + bound, out=command)
            norm = float(np.linalg.norm(command - self.q))
        self._sent = command.copy()
        self.steps += 1
        self.last_info = {**result.info, "step_norm": norm}
        self._pending = command
        self._target = target
        return command.copy()

    def observe(self, measured: Any, at: np.ndarray | None = None) -> bool:
        """The reading taken after the last command: accepted, or lost (None or unusable).

        A lost reading keeps the last accepted state and rolls the solver's state back to
        before the step (:meth:`~fpik_pin.solvers.base.Solver.rollback`): the next step is
        the one a run that never took the lost step would take.

        Args:
            measured: The reading: a pose12, or a position (3 values [m]); None when lost.
            at: The joint values [rad or m] the reading was taken at, when they are not the
                last command's: the encoders' at the sensor's timestamp, or the earlier
                command a late reading belongs to. The next step starts from this pair; a
                reading paired with a command it does not belong to (a sensor one step
                late) makes the solvers' feedback wrong, and they drift away. Non-finite
                values lose the reading.

        Returns:
            Whether the reading was accepted.

        Raises:
            MeasurementError: Not a pose12 at all (a broken sensor, not a lost reading), a
                position-only reading for a task or a bound that needs the rotation, or
                more than ``max_lost`` readings lost in a row (the reading is counted first).
            TrackingError: The accepted reading's tracking error is beyond
                ``max_position_error`` or ``max_orientation_error``, or its distance from
                the model's prediction beyond ``max_model_residual`` (the state is this
                reading's; every later one beyond raises again).
            ConfigurationError: ``at`` of another size than the arm's q.
        """
        if self._pending is None:
            raise ConfigurationError("Tracker.observe without a command: call step(target) first")
        guards = self._guards
        if is_position_only(measured) and not self.position_only:
            self.switch_to_positions()
        q_at = self._pending if at is None else self._reading_q(at)
        f, why = check_reading(measured)
        self._pending = None
        if f is not None and not np.isfinite(q_at).all():
            f, why = None, "the joint values it was taken at were not finite"
        if (
            f is not None
            and guards.repeated == "drop"
            and guard.repeats(f, q_at, self.measured, self.q)
        ):
            f, why = None, "it repeated the last accepted reading while the command moved"
        if f is not None and guards.max_innovation is not None:
            if self._lever is None:
                self._lever = guard.link_bound(self.robot)
            off = guard.innovation(f, q_at, self.measured, self.q, self._lever)
            if not off <= guards.max_innovation:
                why = (
                    f"its position moved {off:.3g} m farther than the arm can between the two "
                    f"readings' joint values, more than max_innovation = "
                    f"{guards.max_innovation:g} m"
                )
                f = None
        if f is None:
            if self.solver.run_token is self._run_token:  # else the run is over: step raises
                self.solver.rollback()
            self.last_drop = why
            self.dropped += 1
            self.lost_in_a_row += 1
        else:
            self.lost_in_a_row = 0
            self.q, self.measured = q_at, f
            if self._record:
                self._history.append((q_at.copy(), f.copy()))
        if self.view is not None:  # last: a view that raises leaves the run's state right
            self.view.update(q_at, self._target, f)
        if guards.max_lost is not None and self.lost_in_a_row > guards.max_lost:
            raise MeasurementError(
                f"{self.lost_in_a_row} readings lost in a row (the last: {why}), more than "
                f"max_lost = {guards.max_lost}: the sensor has stopped delivering; the tracker "
                "holds the state of its last accepted reading"
            )
        if f is not None:
            guard.check_residual(guards, f, q_at, self.robot)
            guard.check_error(guards, f, self._target, self.position_only)
        return f is not None

    def switch_to_positions(self) -> None:
        """The sensor gives positions only from now on (3 values, or a stand-in rotation).

        Raises:
            MeasurementError: The solver's F weights the rotation, or an orientation bound
                is set: the readings lack what the run was set up to use (nothing changes).
        """
        check_position_task(self.solver.F, self.solver.name)
        guard.check_orientation_judged(self._guards)
        self.position_only = True

    def _reading_q(self, at: Any) -> np.ndarray:
        """``at`` as a copy of the arm's q (see :meth:`observe`)."""
        q = checks.real_array("at", at, ConfigurationError).astype(float, copy=True)
        if q.shape != self.q.shape:
            raise ConfigurationError(
                f"at must hold the arm's {self.q.size} joint values, got shape {q.shape}"
            )
        return q

    @property
    def guards(self) -> guard.Guards:
        """The guards in force: checked at the last (re)start, from the attributes."""
        return self._guards

    @property
    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """The accepted (q, measured) pairs kept: shapes (M, nq) and (M, 12).

        Every pair since the reset, or the last ``record`` of them.
        """
        n = self.robot.nq
        if not self._history:
            return np.zeros((0, n)), np.zeros((0, 12))
        qs, fs = zip(*self._history, strict=True)
        return np.array(qs).reshape(-1, n), np.array(fs).reshape(-1, 12)


__all__ = [
    "Tracker",
    "check_view",
]
