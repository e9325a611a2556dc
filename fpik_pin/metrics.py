"""Summaries of tracking results: the numbers the report, the CLI and the tests quote."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import ParameterError

if TYPE_CHECKING:  # tracking imports this module for run_warnings
    from fpik_pin.tracking import TrackResult

#: The paper relaxes the initial error over the first 10 grid points (60 iterations each);
#: steady-state numbers start after them.
SETTLING_POINTS = 10


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def _max(x: np.ndarray) -> float:
    return float(np.max(x)) if x.size else float("nan")


def _check_result(result: Any) -> None:
    from fpik_pin.tracking.result import TrackResult  # at call time: tracking imports metrics

    if not isinstance(result, TrackResult):
        raise ParameterError(f"result must be a TrackResult, got {type(result).__name__}")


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
    _check_result(result)
    skip = checks.whole("skip", skip, 0)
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
        **_true_errors(result, skip),
    }


def _true_errors(result: TrackResult, skip: int) -> dict[str, float]:
    """The real arm's own steady-state errors, when the plant knew them (else nothing)."""
    tpe = np.asarray(result.true_position_error, dtype=float)
    if not tpe.size:
        return {}
    toe = np.asarray(result.true_orientation_error, dtype=float)
    return {
        "true_position_rms": _rms(tpe[skip:]),
        "true_position_max": _max(tpe[skip:]),
        "true_orientation_rms": _rms(toe[skip:]),
        "true_orientation_max": _max(toe[skip:]),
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


#: Warn when the position error rises this many times above its best value so far ...
ERROR_GROWTH_WARN = 100.0
#: ... counted from at least this level [m]: so the warning needs an error of >= 0.1 m.
ERROR_GROWTH_FLOOR = 1e-3
#: Warn when a joint ends up this far from q0 [rad or m]: two full turns.
JOINT_TRAVEL_WARN = 4 * math.pi
#: A joint range wider than this [rad or m] stands for no limit (the paper arms: ±100 rad).
UNLIMITED_RANGE = 100.0
#: Warn when more than this share of the plant's readings was lost.
DROPPED_WARN = 0.5


def run_warnings(
    result: TrackResult, limits: tuple[np.ndarray, np.ndarray] | None = None
) -> list[str]:
    """Signs of trouble in a run that finished: error growth, wind-up, limits, lost readings.

    Args:
        result: The run.
        limits: The nominal model's (lower, upper) joint limits, to flag a grid point whose
            q left them (joints with no range, or one wider than :data:`UNLIMITED_RANGE`,
            are not checked).

    Returns:
        Human-readable warnings (empty for a clean run).
    """
    _check_result(result)
    out = []
    pe = np.asarray(result.position_error, dtype=float)
    if pe.size > 1:
        best = np.minimum.accumulate(pe)
        # Growth is measured from max(best, floor): a run that starts on its target (error 0)
        # and lags a little is not diverging.
        bad = pe[1:] > ERROR_GROWTH_WARN * np.maximum(best[:-1], ERROR_GROWTH_FLOOR)
        if np.any(bad):
            k = int(np.argmax(np.where(bad, pe[1:], -np.inf))) + 1
            out.append(
                f"position error grew to {pe[k]:.3g} m at grid point {k} (s = {result.s[k]:g}), "
                f"more than {ERROR_GROWTH_WARN:g}x its best value before ({best[k - 1]:.3g} m, "
                f"counted from at least {ERROR_GROWTH_FLOOR:g} m)"
            )
    names = result.robot.get("joint_names") or [f"q{j + 1}" for j in range(result.q0.size)]
    if len(result.q):
        travel = np.abs(result.q - result.q0).max(axis=0)
        j = int(np.argmax(travel))
        if travel[j] > JOINT_TRAVEL_WARN:
            out.append(
                f"joint {names[j]} moved {travel[j]:.3g} (rad or m) away from q0: wound up along "
                "the self-motion or through several turns"
            )
    if limits is not None and len(result.q):
        lower, upper = (np.asarray(a, dtype=float) for a in limits)
        # No range, or one that stands for none (the paper arms' ±100 rad), is no limit.
        real = (lower < upper) & (upper - lower <= UNLIMITED_RANGE)
        beyond = np.where(real, np.maximum(lower - result.q, result.q - upper), 0.0)
        k, j = np.unravel_index(int(np.argmax(beyond)), beyond.shape)
        if beyond[k, j] > 0:
            out.append(
                f"joint {names[j]} left its limits [{lower[j]:g}, {upper[j]:g}] (q = "
                f"{result.q[k, j]:.4g} at grid point {k}); joint_limits='clamp' keeps the "
                "commands within them"
            )
    if result.measurements and result.dropped > DROPPED_WARN * result.measurements:
        out.append(
            f"{result.dropped} of {result.measurements} readings of the plant were lost: the "
            "run mostly held its last good state"
        )
    return out


__all__ = [
    "DROPPED_WARN",
    "ERROR_GROWTH_FLOOR",
    "ERROR_GROWTH_WARN",
    "JOINT_TRAVEL_WARN",
    "SETTLING_POINTS",
    "UNLIMITED_RANGE",
    "run_warnings",
    "summary",
    "worst_point",
]
