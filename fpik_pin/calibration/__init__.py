"""Calibration: from measured poses to a corrected URDF.

``calibrate(robot, q, measured)`` identifies corrections of every chain joint's placement, the
tool frame, joint zero offsets and the sensor's base frame (as asked) by Levenberg-Marquardt on
the base parameters (pivoted QR); ``excitation_poses`` chooses poses that identify them well.
One file per job:

* :mod:`.parameters`: the parameterization and the prediction's exact derivative;
* :mod:`.reduction`: base parameters by pivoted QR, redundancy, conditioning;
* :mod:`.selection`: which parameters the data identify (structural, then excited);
* :mod:`.identification`: weighted residuals and Levenberg-Marquardt;
* :mod:`.robust`: robust losses (``loss=``), the reweighted fit and the outlier bound;
* :mod:`.data`: validated samples from arrays, tracking results, ``.npz`` pose pairs and CSV
  files, and whether they follow the arm;
* :mod:`.calibrate`: the procedure, checks and the result's statistics;
* :mod:`.excitation`: random, D-optimal and I-optimal excitation poses;
* :mod:`.plausible`: whether the data are of this robot (the model-change bound);
* :mod:`.validation`: the hold-out check, judged as the fit's loss judges;
* :mod:`.result`: :class:`CalibrationResult` (table, residuals, ``robot()``, ``urdf()``, files);
* :mod:`.resultfile`: the result's JSON form and the checks of a loaded one;
* :mod:`.urdf`: corrections written into joint origins (a tool correction that no fixed joint
  can take as a new frame).
"""

from fpik_pin.calibration.calibrate import (
    COND_WARN,
    CalibrationWarning,
    calibrate,
    calibrate_results,
)
from fpik_pin.calibration.data import check_samples, load_pairs, read_poses_csv
from fpik_pin.calibration.excitation import EXCITATION_METHODS, excitation_poses
from fpik_pin.calibration.parameters import DEFAULT_GROUPS, GROUPS
from fpik_pin.calibration.result import CalibrationParameter, CalibrationResult, Residuals
from fpik_pin.calibration.robust import LOSSES
from fpik_pin.calibration.urdf import corrected_urdf
from fpik_pin.calibration.validation import HoldOut

__all__ = [
    "COND_WARN",
    "DEFAULT_GROUPS",
    "EXCITATION_METHODS",
    "GROUPS",
    "LOSSES",
    "CalibrationParameter",
    "CalibrationResult",
    "CalibrationWarning",
    "HoldOut",
    "Residuals",
    "calibrate",
    "calibrate_results",
    "check_samples",
    "corrected_urdf",
    "excitation_poses",
    "load_pairs",
    "read_poses_csv",
]
