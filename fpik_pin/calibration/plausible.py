"""Whether the data are of this robot: a calibration may not change its model beyond its size.

Two checks, in units of the arm's own size (:func:`fpik_pin.robot.reach.reach`, the chain's
length from the first joint to the frame):

* before the fit, the measured positions may not lie farther from the nominal predictions than
  the reach (median; skipped with ``base``, which may register any frame);
* after it, the corrected model's predictions at random poses may not differ from the nominal
  model's by more than ``max_correction = (shift, turn)``: an RMS position change of ``shift``
  x the reach, and, when orientations are measured, an RMS orientation change of ``turn``
  [rad]. What changed is judged on the predictions, not on the parameters, so parameters the
  data hardly see (a turn about the last joint's axis with positions only) do not count, and
  the base registration (the sensor's frame may be anywhere) is left out.

Measured (docs/calibration.md): the paper's exact arm changes the predictions by 17-19 % of its
reach and 0.44-0.46 rad RMS (excitation poses, the S1 and S4 runs' data), perturbed twins with
the default magnitudes by at most 8 % and 0.26 rad (23 arms, seeds 1-3, poses and positions,
noise-free and noisy); the defaults (0.5, 1.0) leave the paper's arm a factor 2.2. Data of
another arm, frame or units change them by 0.48 to 10³ of the reach or 1 to π rad (and leave
residuals of thousands of noise stds, which :func:`~fpik_pin.calibrate` warns of). A uniformly
scaled arm of the same structure (ur5 data on ur10: 17 %, 0 rad) changes the model less than
the paper's own model error, so no bound that accepts the paper's arm refuses it: tighten
``max_correction`` for a real arm whose errors are known to be small (e.g. (0.05, 0.05)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import ConfigurationError
from fpik_pin.pose import orientation_error
from fpik_pin.robot import Robot
from fpik_pin.robot.reach import reach

#: Default bound of the model change: (an RMS position change as a fraction of the reach, an
#: RMS orientation change [rad]); see the module docstring.
MAX_CORRECTION = (0.5, 1.0)


@dataclass(frozen=True)
class ModelChange:
    """How far a calibration moved the model's predictions at random poses.

    Attributes:
        position_rms: RMS change of the predicted position [m].
        orientation_rms: RMS change of the predicted orientation [rad] (NaN when only
            positions were measured: the orientation was not calibrated).
        reach: The nominal arm's reach [m], the position change's scale.
    """

    position_rms: float
    orientation_rms: float
    reach: float

    @property
    def shift(self) -> float:
        """position_rms as a fraction of the reach."""
        return self.position_rms / self.reach if self.reach > 0 else math.inf

    def within(self, bound: tuple[float, float]) -> bool:
        """Whether the change is within (shift, turn [rad]); an unmeasured turn always is."""
        turn = self.orientation_rms
        return self.shift <= bound[0] and not (math.isfinite(turn) and turn > bound[1])

    def text(self) -> str:
        """E.g. ``0.187 m RMS (10.7 % of the reach) and 0.01 rad RMS at random poses``."""
        share = 100 * self.shift
        turn = (
            f" and {self.orientation_rms:.3g} rad RMS"
            if math.isfinite(self.orientation_rms)
            else ""
        )
        return f"{self.position_rms:.3g} m RMS ({share:.3g} % of the reach){turn} at random poses"


def model_change(
    robot: Robot, nominal: tuple[np.ndarray, np.ndarray], corrected: tuple[np.ndarray, np.ndarray]
) -> ModelChange:
    """The change between two predictions at the same random poses.

    Args:
        robot: The nominal model (its reach is the scale).
        nominal: Its predicted (rotations (K, 3, 3), positions (K, 3) [m]).
        corrected: The corrected model's at the same poses, base registration left out; with
            rotations None when only positions were measured.
    """
    (R0, p0), (R1, p1) = nominal, corrected
    shift = float(np.sqrt(np.mean(np.sum((p1 - p0) ** 2, axis=1))))
    turn = math.nan
    if R1 is not None:
        a = np.concatenate((R0.reshape(-1, 9), p0), axis=1)
        b = np.concatenate((R1.reshape(-1, 9), p1), axis=1)
        turn = float(np.sqrt(np.mean(orientation_error(a, b) ** 2)))
    return ModelChange(shift, turn, reach(robot))


def check_max_correction(value: Any) -> tuple[float, float] | None:
    """Validates ``max_correction``: None (no bound) or (shift, turn), two numbers > 0.

    Raises:
        ParameterError: Anything else.
    """
    if value is None:
        return None
    return checks.positive_pair(
        "max_correction", value, "None or (shift, turn): a fraction of the reach and an angle [rad]"
    )


def check_near(robot: Robot, median_distance: float) -> None:
    """Refuses data whose positions lie farther from the predictions than the arm reaches.

    Raises:
        ConfigurationError: The median distance [m] exceeds the reach.
    """
    arm_reach = reach(robot)
    if median_distance > arm_reach:
        raise ConfigurationError(
            f"the measured positions are {median_distance:.3g} m (median) from "
            f"{robot.name}'s predictions, more than its reach of {arm_reach:.3g} m: the data do "
            "not belong to this robot (or they are in another frame: add the base group)"
        )


def check_change(robot: Robot, change: ModelChange, bound: tuple[float, float] | None) -> None:
    """Refuses a model change beyond ``bound`` (see the module docstring; None: any).

    Raises:
        ConfigurationError: The RMS position change exceeds bound[0] x reach, or the RMS
            orientation change exceeds bound[1] [rad].
    """
    if bound is None or change.within(bound):
        return
    shift, turn = bound
    raise ConfigurationError(
        f"fitting these data would change {robot.name}'s predictions by {change.text()}, more "
        f"than max_correction ({shift:g}, {turn:g}) allows ({shift:g} x the reach = "
        f"{shift * change.reach:.3g} m, {turn:g} rad): the data are not of this robot, or in "
        "another frame (add the base group), units or joint order (max_correction=None or "
        "--max-correction none accepts them)"
    )


__all__ = [
    "MAX_CORRECTION",
    "ModelChange",
    "check_change",
    "check_max_correction",
    "check_near",
    "model_change",
]
