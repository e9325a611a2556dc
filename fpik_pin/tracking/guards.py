"""The online loop's guards: the options that bound commands and judge readings, checked once.

A real arm may want its loop to bound each command's change (``max_step``), to drop readings
that cannot be the arm's pose (a slow sensor's repeated frame, ``repeated``; a glitch beyond a
link-length bound on the tool's move, ``max_innovation``) and to stop when the sensor stops
delivering (``max_lost``), the tracking error passes a bound (``max_position_error``,
``max_orientation_error``) or the readings leave the model's prediction
(``max_model_residual``: a sensor that drifts or slipped, which the loop would otherwise
follow). :class:`Guards` holds them checked (:func:`check_guards`, the one declaration of
their rules); :class:`~fpik_pin.tracking.online.Tracker` and :func:`~fpik_pin.tracking.track`
both take them from here. Every guard is off by default: the paper's runs and every earlier
result are unchanged.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import MeasurementError, ParameterError, TrackingError
from fpik_pin.pose import orientation_angle
from fpik_pin.robot import Robot
from fpik_pin.robot.reach import lever_arms

#: What a run does with a reading that repeats the last accepted one (see ``repeated``).
REPEATED: tuple[str, ...] = ("accept", "drop")
#: A joint move [rad or m] that changes a pose by far more than a reading's rounding.
REPEATED_MOVE = 1e-9
#: Relative slack on the nominal link lengths in ``max_innovation``'s bound (a real arm's
#: links differ from the model's by far less).
LINK_SLACK = 0.1


class Guards(NamedTuple):
    """A run's guards, checked (see :func:`check_guards` for each one's meaning and units)."""

    max_step: np.ndarray | None = None
    max_lost: int | None = None
    repeated: str = "accept"
    max_innovation: float | None = None
    max_position_error: float | None = None
    max_orientation_error: float | None = None
    max_model_residual: float | None = None

    @property
    def off(self) -> bool:
        """Whether every guard has its default (the compiled lane runs only such runs)."""
        return self.repeated == "accept" and all(
            value is None
            for name, value in zip(self._fields, self, strict=True)
            if name != "repeated"
        )

    def options(self) -> dict[str, Any]:
        """The guards as :class:`~fpik_pin.tracking.online.Tracker`'s keyword arguments."""
        return self._asdict()

    def settings(self) -> dict[str, Any]:
        """The guards set (not at their defaults), JSON-ready: a result's record of them."""
        return {
            name: value.tolist() if isinstance(value, np.ndarray) else value
            for name, value, default in zip(self._fields, self, OFF, strict=True)
            if (value is not None if default is None else value != default)
        }


#: No guard: the defaults of the Tracker and of ``track``.
OFF = Guards()


def check_max_step(value: Any, robot: Robot) -> np.ndarray | None:
    """``max_step``: None, one number > 0, or ``robot.nq`` of them [rad or m], as (nq,) or None.

    Raises:
        ParameterError: Anything else (not numbers, not finite, not > 0, another count).
    """
    if value is None:
        return None
    wanted = (
        f"max_step must be None, a number > 0 [rad or m] or {robot.nq} of them (one per joint: "
        f"{', '.join(robot.joint_names)})"
    )
    if checks.is_real(value):
        return np.full(robot.nq, checks.real("max_step", value, above=0.0))
    try:
        bound = checks.real_array("max_step", value)
    except ParameterError:
        raise ParameterError(f"{wanted}, got {value!r:.60}") from None
    if bound.shape != (robot.nq,) or not np.all(np.isfinite(bound)) or not np.all(bound > 0):
        raise ParameterError(f"{wanted}, got {value!r:.60}")
    return bound.copy()


def _bound(name: str, value: Any, below: float | None = None) -> float | None:
    """None, or a finite number > 0 (and < below, when given)."""
    return None if value is None else checks.real(name, value, above=0, below=below)


def check_guards(
    robot: Robot,
    *,
    max_step: Any = None,
    max_lost: int | None = None,
    repeated: str = "accept",
    max_innovation: float | None = None,
    max_position_error: float | None = None,
    max_orientation_error: float | None = None,
    max_model_residual: float | None = None,
) -> Guards:
    """The guards checked for ``robot``: the one place their rules are declared.

    Args:
        robot: The nominal model (``max_step``'s count and the link lengths).
        max_step: None (no bound), or the largest change of a joint between two consecutive
            commands [rad or m]: one number for every joint, or one per joint. Each command
            is moved toward the solver's (clamped) proposal by at most this from the last
            command sent (q0 after a reset), whether its reading came or not: a bound on the
            commanded joint speed, max_step / the loop's period. Off the limits at q0,
            commands go back into them by at most max_step at a time.
        max_lost: None (a run goes on through any number of lost readings, from its last
            accepted state), or how many readings in a row may be lost; the one after raises
            a :class:`~fpik_pin.exceptions.MeasurementError` (0: any lost reading does). A
            watchdog on a sensor that stopped delivering.
        repeated: ``"accept"`` or ``"drop"``: a reading equal, bit for bit, to the last
            accepted one although the command moved (some joint by more than
            :data:`REPEATED_MOVE`) is then lost: a sensor slower than the loop that hands out
            its last frame again. Taken as the pose at the new command, such frames wrecked
            the run (a frame every 2.5 steps: pinv's error grew to 27 m on the paper arm,
            7 mm when dropped). A real sensor's noise makes two true readings differ.
        max_innovation: None (any finite reading with a rotation is taken), or a distance
            [m]: a reading whose position moved from the last accepted one by more than this
            plus the farthest the tool can move between their joint values is lost (a marker
            swap or a reflection in a motion-capture system). The farthest move is a bound
            from the nominal model's link lengths, with :data:`LINK_SLACK` on them: the sum
            over joints of each joint's change times the chain's length beyond it (its
            travel, for a prismatic joint), so it does not trust the model's directions and a
            large step never locks the loop out. Set it above the sensor's noise.
        max_position_error: None, or a bound [m] on the tracking error: the distance of an
            accepted reading's position from the target of the command it followed. A reading
            beyond it is accepted (the state is the arm's) and then raises a
            :class:`~fpik_pin.exceptions.TrackingError`: a watchdog on a loop that diverges (a
            solver that blows up, a model far off, a sensor bumped out of its registration).
            Set it above the run's largest legitimate error: the start's (q0's pose against
            the first target) and the lag behind a moving target, plus the sensor's noise.
        max_orientation_error: The same bound on the geodesic angle [rad] between the reading's
            rotation and the target's, below π (the angle is at most π: a bound of π or more
            could never fire); needs readings with a rotation (a position-only sensor's have
            none: it is then refused).
        max_model_residual: None, or a bound [m] on the distance of an accepted reading's
            position from the nominal model's tool position at the joint values it was taken
            at; beyond it raises a :class:`~fpik_pin.exceptions.TrackingError`. The loop
            follows its sensor, so a sensor that drifts or slipped (a bumped camera, a marker
            that moved on the tool) takes the arm with it while the tracking error stays
            small: this is the check that sees it. It is for a model that predicts the arm
            well, e.g. a calibrated one: set it above the model's error (a calibration's
            hold-out residual) plus the sensor's noise.

    Raises:
        ParameterError: A value outside the rules above, naming it.
    """
    return Guards(
        check_max_step(max_step, robot),
        None if max_lost is None else checks.whole("max_lost", max_lost),
        checks.choice("repeated", repeated, REPEATED),
        _bound("max_innovation", max_innovation),
        _bound("max_position_error", max_position_error),
        _bound("max_orientation_error", max_orientation_error, below=math.pi),
        _bound("max_model_residual", max_model_residual),
    )


class GuardAttribute:
    """A guard as an attribute of its holder (a Tracker: ``robot``, ``_guards``, ``position_only``).

    Read from the holder's :class:`Guards`; checked when set, which replaces them whole.

    Raises:
        ParameterError: A value :func:`check_guards` refuses, or an orientation bound for a
            run whose readings are positions only (it would never be judged).
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, holder: Any, owner: type | None = None) -> Any:
        return self if holder is None else getattr(holder._guards, self.name)

    def __set__(self, holder: Any, value: Any) -> None:
        options = {**holder._guards.options(), self.name: value}
        guards = check_guards(holder.robot, **options)
        if guards.max_orientation_error is not None and getattr(holder, "position_only", False):
            raise ParameterError(
                "max_orientation_error needs readings with a rotation, but this run's are "
                "positions only (3 values): leave it None and bound max_position_error [m]"
            )
        holder._guards = guards


def check_orientation_judged(guards: Guards) -> None:
    """A position-only sensor's readings have no rotation an orientation bound could judge.

    Raises:
        MeasurementError: ``max_orientation_error`` is set (as for a task that weights the
            rotation: the readings lack what the run was set up to use).
    """
    if guards.max_orientation_error is not None:
        raise MeasurementError(
            "max_orientation_error needs readings with a rotation, but the sensor gives "
            "positions only (3 values): leave it None and bound max_position_error [m]"
        )


def repeats(f: np.ndarray, q_at: np.ndarray, last_f: np.ndarray, last_q: np.ndarray) -> bool:
    """Whether reading f at q_at is the last accepted one (last_f at last_q) again, moved."""
    return bool(np.array_equal(f, last_f) and np.max(np.abs(q_at - last_q)) > REPEATED_MOVE)


def link_bound(robot: Robot) -> np.ndarray:
    """Each joint's lever on the tool [m per rad or m], with :data:`LINK_SLACK` on it."""
    return lever_arms(robot) * (1.0 + LINK_SLACK)


def innovation(
    f: np.ndarray, q_at: np.ndarray, last_f: np.ndarray, last_q: np.ndarray, lever: np.ndarray
) -> float:
    """How far [m] f's position moved beyond the farthest the tool can between the two q."""
    moved = np.abs(q_at - last_q)
    # inf * 0 is NaN: a joint beyond an unbounded prismatic one counts only when it moved.
    farthest = float(np.sum(moved * lever, where=moved > 0))
    return float(np.linalg.norm(f[9:] - last_f[9:])) - farthest


def check_error(guards: Guards, f: np.ndarray, target: np.ndarray, position_only: bool) -> None:
    """The tracking-error watchdog on an accepted reading f against its command's target.

    Raises:
        TrackingError: An error beyond ``max_position_error`` or ``max_orientation_error``.
    """
    bound = guards.max_position_error
    if bound is not None:
        error = float(np.linalg.norm(f[9:] - target[9:]))
        if not error <= bound:
            raise TrackingError(
                f"tracking error {error:.3g} m, beyond max_position_error = {bound:g} m: the "
                "loop diverges, or the model or the sensor is far off (the reading is accepted)",
                "position",
                error,
                bound,
            )
    bound = guards.max_orientation_error
    if bound is not None and not position_only:
        error = orientation_angle(target, f)
        if not error <= bound:
            raise TrackingError(
                f"tracking error {error:.3g} rad, beyond max_orientation_error = {bound:g} rad: "
                "the loop diverges, or the model or the sensor is far off (the reading is accepted)",
                "orientation",
                error,
                bound,
            )


def check_residual(guards: Guards, f: np.ndarray, q_at: np.ndarray, robot: Robot) -> None:
    """The model watchdog on an accepted reading f, taken at q_at, against the model's pose.

    Raises:
        TrackingError: A distance beyond ``max_model_residual`` (kind ``"model"``).
    """
    bound = guards.max_model_residual
    if bound is None:
        return
    residual = float(np.linalg.norm(f[9:] - robot.pose12(q_at)[9:]))
    if not residual <= bound:
        raise TrackingError(
            f"reading {residual:.3g} m from the model's tool position at its joint values, "
            f"beyond max_model_residual = {bound:g} m: the sensor drifted or slipped, or the "
            "model is not this arm's (the reading is accepted)",
            "model",
            residual,
            bound,
        )


__all__ = [
    "LINK_SLACK",
    "OFF",
    "REPEATED",
    "REPEATED_MOVE",
    "GuardAttribute",
    "Guards",
    "check_error",
    "check_guards",
    "check_max_step",
    "check_orientation_judged",
    "check_residual",
    "innovation",
    "link_bound",
    "repeats",
]
