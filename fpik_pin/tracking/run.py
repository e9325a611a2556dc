"""A tracking run's inputs checked once.

:class:`Run` and :func:`prepare` (q0, plant, targets, grid, schedule, limits, record). The
verdicts on a solver's proposal (:func:`commanded`, :func:`stop_status`) are
:mod:`fpik_pin.tracking.commit`'s, re-exported here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, NamedTuple

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import ConfigurationError, ParameterError
from fpik_pin.kernels.commit import DIVERGED_Q
from fpik_pin.plant import Plant
from fpik_pin.pose import check_pose_array
from fpik_pin.robot import Robot
from fpik_pin.solvers import Solver
from fpik_pin.tracking.commit import commanded, stop_status
from fpik_pin.tracking.guards import OFF, Guards, check_guards
from fpik_pin.tracking.schedule import Schedule, iteration_counts

#: What the driver does with joint limits: nothing (the paper), or clamp each proposed q.
JointLimits = Literal["ignore", "clamp"]
JOINT_LIMITS: tuple[str, ...] = ("ignore", "clamp")
#: What a run keeps: the grid points (q, measured), or also every iteration's pair.
Record = Literal["grid", "iterations"]
RECORDS: tuple[str, ...] = ("grid", "iterations")


class Run(NamedTuple):
    """One tracking run's inputs, checked, with the solver reset at q0 (see :func:`prepare`)."""

    robot: Robot
    plant: Plant
    solver: Solver
    targets: np.ndarray
    q0: np.ndarray
    s: np.ndarray
    schedule: Schedule | Callable[[int], int]
    counts: list[int]
    joint_limits: str
    limits: np.ndarray  # (lower, upper) concatenated, shape (2 nq,)
    record: str = "grid"
    guards: Guards = OFF  # any other: the generic lane (the compiled one has none)


def check_robot(robot: Any) -> None:
    """Raises ParameterError unless ``robot`` is a :class:`~fpik_pin.robot.Robot`."""
    if not isinstance(robot, Robot):
        raise ParameterError(f"robot must be a fpik_pin Robot, got {type(robot).__name__}")


def check_inputs(robot: Robot, plant: Plant, q0: np.ndarray) -> np.ndarray:
    """q0 checked against the nominal model and the plant's size (a copy).

    Raises:
        ParameterError: ``robot`` is not a Robot.
        ConfigurationError: A bad q0, a plant without ``measure``, or of another size.
    """
    check_robot(robot)
    if not callable(getattr(plant, "measure", None)):
        raise ConfigurationError(
            f"plant must have a measure(q) method (the Plant protocol), got {type(plant).__name__}"
        )
    q0 = robot.check_q(q0)
    try:
        nq = getattr(plant, "nq", None)
    except Exception as exc:  # a property of the caller's plant that fails
        raise ConfigurationError(
            f"{type(plant).__name__}.nq raised {type(exc).__name__}: {str(exc)[:80]}"
        ) from exc
    if not checks.is_whole(nq) or nq != robot.nq:
        raise ConfigurationError(
            f"plant has nq = {nq!r}, the nominal robot {robot.name} has nq = {robot.nq}"
        )
    return q0.copy()


def rangeless_joints(robot: Robot) -> list[str]:
    """Joints whose URDF range is empty (lower == upper): clamping leaves them free.

    A URDF ``<limit>`` without lower/upper reads as [0, 0]; clamping into it would freeze the
    joint, so :class:`Robot` takes its limits as (-inf, inf) (like a continuous joint's) and
    runs say so (:attr:`Robot.rangeless_joints`).
    """
    return list(robot.rangeless_joints)


def check_joint_limits(mode: str, robot: Robot) -> np.ndarray:
    """The (lower, upper) limits a run clamps into, checked for ``mode``, shape (2 nq,).

    Joints without a range (continuous, or an empty URDF range: see :func:`rangeless_joints`)
    have (-inf, inf).

    Raises:
        ParameterError: An unknown mode.
    """
    check_robot(robot)
    checks.choice("joint_limits", mode, JOINT_LIMITS)
    return np.ascontiguousarray(np.concatenate((robot.lower, robot.upper)), dtype=float)


#: At most this many grid points in one run (the bound of generated trajectories too).
MAX_GRID_POINTS = 10_000_000


def prepare(
    robot: Robot,
    plant: Plant,
    targets: np.ndarray,
    q0: np.ndarray,
    solver: Solver | None,
    schedule: Schedule | Callable[[int], int],
    s: np.ndarray | None,
    joint_limits: str = "clamp",
    record: str = "grid",
    *,
    checked: dict[int, np.ndarray] | None = None,
    guards: dict[str, Any] | None = None,
) -> Run:
    """:func:`track`'s inputs checked, defaults filled in, the solver reset at q0.

    ``checked`` maps ``id(targets)`` to an already validated copy: runs that share one
    targets array (a Monte-Carlo over model errors) check it once. ``guards``: the
    Tracker's guards by name (:func:`fpik_pin.tracking.guards.check_guards`); None: none.
    """
    from fpik_pin.solvers import FPISolver

    limits = check_joint_limits(joint_limits, robot)
    checks.choice("record", record, RECORDS)
    try:
        rows = np.shape(targets)[0] if np.ndim(targets) else 0
    except ValueError:  # ragged: check_pose_array names it
        rows = 0
    if rows > MAX_GRID_POINTS:  # before the checked copy and the result arrays are made
        raise ParameterError(
            f"targets has {rows} rows; at most {MAX_GRID_POINTS:g} grid points in one run"
        )
    if checked is None:
        targets = check_pose_array(targets, "targets")
    else:
        if id(targets) not in checked:
            checked[id(targets)] = check_pose_array(targets, "targets")
        targets = checked[id(targets)]
    q = check_inputs(robot, plant, q0)
    checked_guards = OFF if guards is None else check_guards(robot, **guards)
    K = len(targets)
    s = np.arange(K) * 1e-3 if s is None else check_grid(s, K)
    counts = iteration_counts(schedule, K)
    solver = solver if solver is not None else FPISolver()
    if not isinstance(solver, Solver):
        raise ParameterError(f"solver must be a fpik_pin Solver, got {type(solver).__name__}")
    solver.reset(robot, q)
    return Run(
        robot, plant, solver, targets, q, s, schedule, counts, joint_limits, limits, record,
        checked_guards,
    )  # fmt: skip


def check_grid(s: Any, K: int) -> np.ndarray:
    """The grid values s checked: K finite real numbers, strictly increasing (a copy).

    The rule of trajectory files: a grid point is a later point of the path.

    Raises:
        ParameterError: Another shape or dtype, a non-finite entry, or a step that is not
            forward.
    """
    s = checks.finite_array("s", s, (K,), what="grid values").copy()
    steps = np.diff(s)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise ParameterError(
            f"s must increase strictly: s[{k}] = {float(s[k])!r} is not greater than "
            f"s[{k - 1}] = {float(s[k - 1])!r}"
        )
    return s


__all__ = [
    "DIVERGED_Q",
    "JOINT_LIMITS",
    "RECORDS",
    "JointLimits",
    "Record",
    "Run",
    "check_grid",
    "check_inputs",
    "check_joint_limits",
    "check_robot",
    "commanded",
    "prepare",
    "rangeless_joints",
    "stop_status",
]
