"""Summaries of tracking results: the numbers the report, the CLI and the tests quote."""

from __future__ import annotations

from typing import Any

import numpy as np

from fpik_pin.tracking import TrackResult

#: The paper relaxes the initial error over the first 10 grid points (60 iterations each);
#: steady-state numbers start after them.
SETTLING_POINTS = 10


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def _max(x: np.ndarray) -> float:
    return float(np.max(x)) if x.size else float("nan")


def summary(result: TrackResult, skip: int = SETTLING_POINTS) -> dict[str, Any]:
    """Steady-state errors and effort of one run.

    Args:
        result: A tracking result.
        skip: Grid points left out at the start (the initial relaxation).

    Returns:
        JSON-serializable numbers: ``position_rms`` / ``position_max`` [m],
        ``orientation_rms`` / ``orientation_max`` [rad] (geodesic), their values over the whole
        run (``*_all``), ``peak_joint_step`` [rad per grid point] after ``skip``,
        ``joint_travel`` (max |q - q0| [rad or m]: large values flag joints wound up along
        the self-motion of a redundant arm), ``initial_position_error`` [m],
        ``final_position_error`` [m], ``measurements``,
        ``dropped``, ``status``, ``wall_time`` [s], ``grid_points``.
    """
    pe, oe = result.position_error, result.orientation_error
    steps = result.joint_steps
    return {
        "solver": result.solver,
        "status": result.status,
        "grid_points": len(result.q),
        "position_rms": _rms(pe[skip:]),
        "position_max": _max(pe[skip:]),
        "orientation_rms": _rms(oe[skip:]),
        "orientation_max": _max(oe[skip:]),
        "position_max_all": _max(pe),
        "orientation_max_all": _max(oe),
        "initial_position_error": float(pe[0]) if pe.size else float("nan"),
        "final_position_error": float(pe[-1]) if pe.size else float("nan"),
        "peak_joint_step": _max(steps[skip:]),
        "peak_joint_step_all": _max(steps),
        "joint_travel": _max(np.abs(result.q - result.q0).max(axis=1))
        if len(result.q)
        else float("nan"),
        "measurements": int(result.measurements),
        "dropped": int(result.dropped),
        "wall_time": float(result.wall_time),
    }


def worst_point(result: TrackResult) -> dict[str, float]:
    """Where the position error peaks: grid index, s and the errors there."""
    if not len(result.q):
        return {"index": -1, "s": float("nan"), "position_error": float("nan")}
    k = int(np.argmax(result.position_error))
    return {
        "index": k,
        "s": float(result.s[k]),
        "position_error": float(result.position_error[k]),
        "orientation_error": float(result.orientation_error[k]),
    }


__all__ = ["SETTLING_POINTS", "summary", "worst_point"]
