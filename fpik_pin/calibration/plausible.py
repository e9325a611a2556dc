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
  the base registration (the sensor's frame may be anywhere) is left out. And the arm's *size*
  (the RMS spread of its tool positions about their mean at those poses, which no frame,
  registration or parameterization changes) may not change by more than a factor
  1 + ``size``, larger or smaller.

Measured (docs/calibration.md): the paper's exact arm changes the predictions by 17-19 % of its
reach and 0.44-0.46 rad RMS (excitation poses, the S1 and S4 runs' data), perturbed twins with
the default magnitudes by at most 8 % and 0.26 rad (23 arms, seeds 1-3, poses and positions,
noise-free and noisy); the defaults (0.5, 1.0) leave the paper's arm a factor 2.2. Data of
another arm, frame or units change them by 0.48 to 10³ of the reach or 1 to π rad (and leave
residuals of thousands of noise stds, which :func:`~fpik_pin.calibrate` warns of).

An arm of the same structure and another size is the case those two cannot see: ur5 data on
ur10 change its predictions by 17 % of the reach and 0 rad, less than the paper's own model
error, and the fit is perfect. Its size can: the UR3, UR5 and UR10 differ by factors of 1.44
to 2.35. The bound ``size`` is the largest link-length error of the model errors this toolkit
is built for, the paper's exact arm (links 10-20 % longer), as a size: every link 20 % longer
makes an arm exactly 1.2 times larger (0.2). Links changed by different factors within that
change the size less wherever measured (it is not a theorem: two links whose motions cancel
could do more). Measured (N = 50): the
paper's arm's size changes by 8.5-10.1 %, twins' with the default magnitudes (±10 % lengths)
by at most 5.2 % (13 arms, seeds 1-3, poses and positions), ur5's and ur10's against each
other by a factor 1.44 (both ways).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import ConfigurationError, ParameterError
from fpik_pin.pose import orientation_error
from fpik_pin.robot import Robot
from fpik_pin.robot.reach import reach

#: Default bound of the model change: (an RMS position change as a fraction of the reach, an
#: RMS orientation change [rad], a relative change of the arm's size); see the module docstring.
MAX_CORRECTION = (0.5, 1.0, 0.2)
#: What a max_correction is, for messages.
MEANING = (
    "None or (shift, turn[, size]): a fraction of the reach, an angle [rad] and a fraction of "
    "the arm's size"
)


@dataclass(frozen=True)
class ModelChange:
    """How far a calibration moved the model's predictions at random poses.

    Attributes:
        position_rms: RMS change of the predicted position [m].
        orientation_rms: RMS change of the predicted orientation [rad] (NaN when only
            positions were measured: the orientation was not calibrated).
        reach: The nominal arm's reach [m], the position change's scale.
        size: The corrected arm's size over the nominal's: the ratio of the RMS spreads of
            their tool positions about their means (NaN: not recorded).
    """

    position_rms: float
    orientation_rms: float
    reach: float
    size: float = math.nan

    @property
    def shift(self) -> float:
        """position_rms as a fraction of the reach."""
        return self.position_rms / self.reach if self.reach > 0 else math.inf

    def within(self, bound: tuple[float, ...]) -> bool:
        """Whether the change is within (shift, turn [rad][, size]); what is NaN always is."""
        return not self.beyond(bound)

    def beyond(self, bound: tuple[float, ...]) -> list[str]:
        """Which of ``shift``, ``turn`` and ``size`` exceed ``bound`` (NaN ones never do)."""
        out = [] if self.shift <= bound[0] else ["shift"]
        if math.isfinite(self.orientation_rms) and self.orientation_rms > bound[1]:
            out.append("turn")
        if len(bound) > 2 and math.isfinite(bound[2]) and self.size_change > bound[2]:
            out.append("size")
        return out

    @property
    def size_change(self) -> float:
        """How much larger or smaller the arm became: max(k, 1/k) - 1 for the size ratio k."""
        k = self.size
        if not math.isfinite(k):
            return math.nan if math.isnan(k) else math.inf
        return max(k, 1.0 / k) - 1.0 if k > 0 else math.inf

    def text(self) -> str:
        """E.g. ``0.187 m RMS (10.7 % of the reach) and 0.01 rad RMS at random poses``."""
        share = 100 * self.shift
        turn = (
            f" and {self.orientation_rms:.3g} rad RMS"
            if math.isfinite(self.orientation_rms)
            else ""
        )
        size = f", {self.size:.3g} x its size," if math.isfinite(self.size) else ""
        return (
            f"{self.position_rms:.3g} m RMS ({share:.3g} % of the reach){turn}{size} at random "
            "poses"
        )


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
    spread0, spread1 = _spread(p0), _spread(p1)
    size = spread1 / spread0 if spread0 > 0 else math.nan
    turn = math.nan
    if R1 is not None:
        a = np.concatenate((R0.reshape(-1, 9), p0), axis=1)
        b = np.concatenate((R1.reshape(-1, 9), p1), axis=1)
        turn = float(np.sqrt(np.mean(orientation_error(a, b) ** 2)))
    return ModelChange(shift, turn, reach(robot), size)


def _spread(p: np.ndarray) -> float:
    """RMS distance [m] of positions (K, 3) from their mean."""
    return float(np.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))))


def check_max_correction(value: Any) -> tuple[float, float, float] | None:
    """Validates ``max_correction``: None (no bound) or (shift, turn[, size]), numbers > 0.

    A pair keeps the default size bound (``MAX_CORRECTION[2]``).

    Raises:
        ParameterError: Anything else.
    """
    if value is None:
        return None
    if not isinstance(value, (list, tuple)) or len(value) not in (2, 3):
        raise ParameterError(f"max_correction must be {MEANING}, each > 0, got {value!r:.60}")
    shift, turn = checks.positive_pair("max_correction", value[:2], MEANING)
    if len(value) == 3:
        return shift, turn, checks.real("max_correction[2]", value[2], above=0.0)
    return shift, turn, MAX_CORRECTION[2]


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


def check_change(robot: Robot, change: ModelChange, bound: tuple[float, ...] | None) -> None:
    """Refuses a model change beyond ``bound`` (see the module docstring; None: any).

    Raises:
        ConfigurationError: The RMS position change exceeds bound[0] x reach, the RMS
            orientation change bound[1] [rad], or the size changes by more than a factor
            1 + bound[2].
    """
    if bound is None:
        return
    beyond = change.beyond(bound)
    if not beyond:
        return
    given = ", ".join(f"{v:g}" for v in bound)
    accept = "(max_correction=None or --max-correction none accepts them)"
    if beyond == ["size"]:
        k, limit = change.size, 1.0 + bound[2]
        turn = change.orientation_rms
        turned = f" and {turn:.2g} rad RMS" if math.isfinite(turn) else ""
        raise ConfigurationError(
            f"the data are not of this robot: fitting them would make {robot.name} {k:.3g} x "
            f"its size (the RMS spread of its tool positions at random poses), beyond the "
            f"1/{limit:g} to {limit:g} that max_correction ({given}) allows, while moving its "
            f"predictions by {change.position_rms:.3g} m RMS ({100 * change.shift:.3g} % of "
            f"the reach){turned}: another arm of its family (of about "
            f"{k * change.reach:.3g} m reach against {robot.name}'s {change.reach:.3g} m) or "
            f"data in other units; load the robot that measured them {accept}"
        )
    shift, turn = bound[:2]
    raise ConfigurationError(
        f"fitting these data would change {robot.name}'s predictions by {change.text()}, more "
        f"than max_correction ({given}) allows ({shift:g} x the reach = "
        f"{shift * change.reach:.3g} m, {turn:g} rad): the data are not of this robot, or in "
        f"another frame (add the base group), units or joint order {accept}"
    )


__all__ = [
    "MAX_CORRECTION",
    "MEANING",
    "ModelChange",
    "check_change",
    "check_max_correction",
    "check_near",
    "model_change",
]
