"""Tracking and point IK with measured-pose feedback.

* :mod:`~fpik_pin.tracking.schedule`: iterations per grid point (:class:`Schedule`).
* :mod:`~fpik_pin.tracking.sensor`: reading the plant (drops, checks).
* :mod:`~fpik_pin.tracking.driver`: :func:`track`, :func:`track_open_loop`, the one loop and
  result assembly.
* :mod:`~fpik_pin.tracking.lane`: what a lane is, and the generic lane (any solver, any plant).
* :mod:`~fpik_pin.tracking.fast`: the compiled lane (one run or many in lockstep).
* :mod:`~fpik_pin.tracking.commit`: the commit rule on plain arrays (the Tracker's, point IK's).
* :mod:`~fpik_pin.tracking.online`: :class:`Tracker`, the online loop (reset, step, observe).
* :mod:`~fpik_pin.tracking.point`: :func:`solve`, :func:`solve_with_restarts`, :class:`PointIK`.
* :mod:`~fpik_pin.tracking.point_loop`: one start of point IK, compiled or in Python.
* :mod:`~fpik_pin.tracking.result`: :class:`TrackResult` (npz I/O), :class:`SolveResult`.
"""

from fpik_pin.exceptions import StepRejectedError
from fpik_pin.kernels.commit import DIVERGED_Q
from fpik_pin.metrics import run_warnings
from fpik_pin.tracking.driver import track, track_open_loop
from fpik_pin.tracking.online import Tracker
from fpik_pin.tracking.point import PointIK, solve, solve_with_restarts
from fpik_pin.tracking.result import SolveResult, TrackResult, package_versions, robot_info
from fpik_pin.tracking.run import JOINT_LIMITS, RECORDS, JointLimits
from fpik_pin.tracking.schedule import PAPER_SCHEDULE, Schedule
from fpik_pin.tracking.sensor import MEASURED_ROTATION_TOL

__all__ = [
    "DIVERGED_Q",
    "JOINT_LIMITS",
    "MEASURED_ROTATION_TOL",
    "PAPER_SCHEDULE",
    "RECORDS",
    "JointLimits",
    "PointIK",
    "Schedule",
    "SolveResult",
    "StepRejectedError",
    "TrackResult",
    "Tracker",
    "package_versions",
    "robot_info",
    "run_warnings",
    "solve",
    "solve_with_restarts",
    "track",
    "track_open_loop",
]
