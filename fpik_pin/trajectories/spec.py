"""A trajectory from a spec: a generated one or a file, checked against the arm's reach."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import TrajectoryError
from fpik_pin.robot import Robot
from fpik_pin.robot.reach import reach
from fpik_pin.trajectories.files import Trajectory, read_csv, read_npz, read_tum
from fpik_pin.trajectories.generated import GRAMMAR, generate, is_generated


def read_trajectory(path: str | Path) -> Trajectory:
    """Reads a ``.csv``, ``.npz`` or TUM (``.tum``, ``.txt``) trajectory by its suffix.

    Raises:
        TrajectoryError: Another suffix, or see :func:`read_csv` / :func:`read_npz` /
            :func:`read_tum`.
    """
    path = checks.path("trajectory file", path, TrajectoryError)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return read_csv(path)
    if suffix == ".npz":
        return read_npz(path)
    if suffix in (".tum", ".txt"):
        return read_tum(path)
    raise TrajectoryError(
        f"trajectory {str(path)!r}: unknown kind; use a .csv, .npz or TUM (.tum, .txt) file or a "
        "generated spec: "
        f"{GRAMMAR}"
    )


def load(
    spec: str,
    robot: Robot,
    q0: np.ndarray,
    duration: float = 1.0,
    resolution: float = 1e-3,
) -> Trajectory:
    """A generated trajectory (``joint:``, ``line:``, ``circle:``) or a ``.csv``/``.npz`` file.

    Either is checked against the arm's reach (:func:`check_reach`).

    Raises:
        TrajectoryError, PoseError: See :func:`generate` and :func:`read_trajectory`.
    """
    if not isinstance(spec, (str, Path)):
        raise TrajectoryError(f"a trajectory spec must be a str or Path, got {type(spec).__name__}")
    if isinstance(spec, str) and is_generated(spec):
        # A line or circle in millimetres is the same slip as such a file.
        return check_reach(generate(spec, robot, q0, duration, resolution), robot)
    return check_reach(read_trajectory(spec), robot)


#: A file pose farther than this many times the arm's reach from its first joint is taken for a
#: unit error (millimetres or centimetres given for metres) and rejected.
REACH_FACTOR = 10.0


def check_reach(traj: Trajectory, robot: Robot, factor: float = REACH_FACTOR) -> Trajectory:
    """Rejects a trajectory whose positions are far out of the arm's reach (wrong units).

    Raises:
        TrajectoryError: A pose farther than ``factor`` × :func:`reach` from the first joint.
    """
    factor = checks.real("factor", factor, above=0.0)
    bound = reach(robot)
    if not math.isfinite(bound):
        return traj
    origin = robot.joint_positions(robot.neutral())[0]
    offset = traj.poses[:, 9:12] - origin
    # Scaled by the largest component: squares of 1e200 m would overflow to an "inf m" message.
    scale = np.max(np.abs(offset), axis=1, keepdims=True)
    unit = offset / np.where(scale > 0, scale, 1.0)  # a zero offset stays zero
    with np.errstate(over="ignore"):  # past 1.8e308 m it is inf all the same
        distance = scale[:, 0] * np.linalg.norm(unit, axis=1)
    k = int(np.argmax(distance))
    if distance[k] > factor * bound:
        raise TrajectoryError(
            f"{traj.source}: pose {k} is {distance[k]:.4g} m from the first joint of "
            f"{robot.name}, which reaches {bound:.3g} m; positions must be in metres "
            "(millimetres or centimetres given?)"
        )
    return traj
