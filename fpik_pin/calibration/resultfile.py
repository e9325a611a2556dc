"""The JSON form of a calibration result: its fields, their types, and what a loaded one needs.

:meth:`CalibrationResult.save <fpik_pin.calibration.CalibrationResult.save>` writes it and
``load`` reads it (NaN is written as null); :func:`inconsistent` says what of a loaded file
``robot()``, ``urdf()`` and ``predict()`` could not use.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.calibration.data import MEASURES, SIGMA_MIN, SIGMA_POSITION_MAX, SIGMA_ROTATION_MAX
from fpik_pin.calibration.parameters import GROUPS
from fpik_pin.exceptions import ParameterError

#: Format tag of saved results.
FORMAT = "fpik_pin.calibration/1"
#: The fields saved as they are (numbers, text, lists, the robot's description).
PLAIN = (
    "robot_info",
    "groups",
    "measure",
    "sigma_position",
    "sigma_rotation",
    "rank",
    "structural_rank",
    "n_parameters",
    "condition",
    "residual_scale",
    "predicted_error",
    "converged",
    "iterations",
    "warnings",
    "wall_time",
    "nominal_urdf",
    "package_dirs",
)
#: Plain fields a file written before they existed may lack (the result then has them empty).
OPTIONAL = ("model_change",)
#: The fields saved as arrays.
ARRAYS = (
    "joint_corrections",
    "tool_correction",
    "base_correction",
    "outliers",
    "train_index",
    "holdout_index",
)
#: The JSON types of the plain fields (None: a number that was NaN).
PLAIN_TYPES: dict[str, tuple[type, ...]] = {
    "robot_info": (dict,), "groups": (list,), "measure": (str,), "rank": (int,),
    "structural_rank": (int,), "n_parameters": (int,), "converged": (bool,),
    "iterations": (int,), "warnings": (list,), "nominal_urdf": (str,), "package_dirs": (list,),
    "model_change": (dict,),
    **{k: (int, float, type(None)) for k in ("sigma_position", "sigma_rotation", "condition",
                                             "residual_scale", "predicted_error", "wall_time")},
}  # fmt: skip
#: A calibration file larger than this is refused before it is parsed [bytes].
MAX_FILE_BYTES = 256 << 20
#: The Residuals fields (None when there was no hold-out).
RESIDUALS = ("before", "after", "holdout_before", "holdout_after")


def inconsistent(kw: dict[str, Any]) -> str:
    """What of a loaded result the robot()/urdf()/predict() calls could not use ("": none)."""
    info = kw["robot_info"]
    nq, names = info.get("nq"), info.get("joint_names")
    if not (
        isinstance(info.get("frame"), str)
        and is_json(nq, (int,))
        and nq >= 1
        and isinstance(names, list)
        and len(names) == nq
        and all(isinstance(n, str) for n in names)
    ):
        return "robot_info needs frame (text), nq (an integer >= 1) and nq joint_names"
    if not all(isinstance(g, str) and g in GROUPS for g in kw["groups"]):
        return f"groups must be among {', '.join(GROUPS)}, got {str(kw['groups'])[:60]}"
    if kw["measure"] not in MEASURES:
        return f"measure must be one of {', '.join(MEASURES)}, got {kw['measure'][:40]!r}"
    for key, most in (
        ("sigma_position", SIGMA_POSITION_MAX),
        ("sigma_rotation", SIGMA_ROTATION_MAX),
    ):
        try:
            checks.real(key, kw[key], least=SIGMA_MIN, most=most)
        except ParameterError as exc:  # the noise stds weigh every statistic of the result
            return str(exc)
    for key, shape in (
        ("joint_corrections", (nq, 6)),
        ("tool_correction", (6,)),
        ("base_correction", (6,)),
    ):
        value = kw[key]
        if value.shape != shape:
            return f"{key} has shape {value.shape}; expected {shape}"
        if not np.all(np.isfinite(value)):
            return f"{key} has non-finite entries"
    return ""


def is_json(value: Any, kinds: tuple[type, ...]) -> bool:
    """JSON type check: a bool is not an int here (``"rank": true`` is refused)."""
    if isinstance(value, bool) and bool not in kinds:
        return False
    return isinstance(value, kinds)


RESIDUAL_FIELDS = ("position", "orientation")


def number(v: Any) -> float:
    """A JSON number, null as NaN."""
    return math.nan if v is None else float(v)


def numbers(v: Any) -> np.ndarray:
    """A JSON list of numbers as a float array, nulls as NaN."""
    return np.array([math.nan if x is None else x for x in v], dtype=float)


def to_json(obj: Any) -> Any:
    """``obj`` with numpy scalars as Python ones and NaN / inf as None (JSON-ready)."""
    if isinstance(obj, dict):
        return {k: to_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_json(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


__all__ = [
    "ARRAYS",
    "FORMAT",
    "MAX_FILE_BYTES",
    "OPTIONAL",
    "PLAIN",
    "PLAIN_TYPES",
    "RESIDUALS",
    "RESIDUAL_FIELDS",
    "inconsistent",
    "is_json",
    "number",
    "numbers",
    "to_json",
]
