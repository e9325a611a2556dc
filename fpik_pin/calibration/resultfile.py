"""The JSON form of a calibration result: its fields, their types, and what a loaded one needs.

:meth:`CalibrationResult.save <fpik_pin.calibration.CalibrationResult.save>` writes it and
``load`` reads it (NaN is written as null); :func:`inconsistent` says what of a loaded file
``robot()``, ``urdf()`` and ``predict()`` could not use.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.calibration.data import MEASURES, SIGMA_MIN, SIGMA_POSITION_MAX, SIGMA_ROTATION_MAX
from fpik_pin.calibration.identification import STOPS
from fpik_pin.calibration.parameters import GROUPS
from fpik_pin.calibration.robust import LOSSES
from fpik_pin.exceptions import ParameterError, ResultFileError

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
#: Fields a file written before they existed may lack: the result then has model_change
#: empty, loss ``linear`` and every weight 1 (the fit those files come from), max_correction
#: (nan, nan, nan) (not recorded; two numbers: the size bound nan), the prior its parameter table shows (:func:`fit_options`) and
#: stop ``unrecorded``.
OPTIONAL = ("model_change", "loss", "weights", "max_correction", "prior", "stop")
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
    "model_change": (dict,), "loss": (str,), "weights": (list,), "stop": (str,),
    "max_correction": (list, type(None)), "prior": (list, type(None)),
    **{k: (int, float, type(None)) for k in ("sigma_position", "sigma_rotation", "condition",
                                             "residual_scale", "predicted_error", "wall_time")},
}  # fmt: skip
#: ``stop`` of a result saved before the stop was recorded.
UNRECORDED = "unrecorded"
#: A calibration file larger than this is refused before it is parsed [bytes].
MAX_FILE_BYTES = 256 << 20
#: The Residuals fields (None when there was no hold-out).
RESIDUALS = ("before", "after", "holdout_before", "holdout_after")


def read_json(path: Path) -> dict[str, Any]:
    """The JSON of a saved result, its format tag and the plain fields' types checked.

    Raises:
        ResultFileError: Missing, a directory, too large, unreadable, not a calibration, or a
            plain field of the wrong JSON type.
    """
    if path.is_dir():
        raise ResultFileError(f"calibration file {str(path)!r} is a directory, not a file")
    if not path.is_file():
        raise ResultFileError(f"calibration file {str(path)!r} does not exist")
    try:
        with path.open("rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
        if len(data) > MAX_FILE_BYTES:
            raise ValueError(f"larger than {MAX_FILE_BYTES} bytes")
        d = json.loads(data.decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        why = " ".join(str(exc).split())[:100] or type(exc).__name__
        raise ResultFileError(f"calibration file {str(path)!r} is unreadable: {why}") from exc
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise ResultFileError(f"{str(path)!r} is not a fpik_pin calibration ({FORMAT})")
    wrong = [k for k, kinds in PLAIN_TYPES.items() if k in d and not is_json(d[k], kinds)]
    if wrong:
        raise ResultFileError(
            f"calibration file {str(path)!r} has {wrong[0]} = {str(d[wrong[0]])[:40]!r}, "
            f"not {' or '.join(t.__name__ for t in PLAIN_TYPES[wrong[0]])}"
        )
    return d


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
    if kw["stop"] not in (*STOPS, UNRECORDED):
        return f"stop must be one of {', '.join((*STOPS, UNRECORDED))}, got {kw['stop'][:40]!r}"
    if kw["stop"] != UNRECORDED and kw["converged"] != STOPS[kw["stop"]][0]:
        return f"converged = {kw['converged']} contradicts stop = {kw['stop']!r}"
    if kw["loss"] not in LOSSES:
        return f"loss must be one of {', '.join(LOSSES)}, got {kw['loss'][:40]!r}"
    w = kw["weights"]
    if w.shape != kw["train_index"].shape or not np.all((w >= 0) & (w <= 1)):
        return f"weights must be {len(kw['train_index'])} numbers in [0, 1], one per fitted sample"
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


def model_change_field(value: Any) -> dict[str, float]:
    """A loaded ``model_change``: {} (not recorded) or its numbers (size NaN: not recorded)."""
    if value == {}:
        return {}

    def size(v: Any) -> bool:  # a finite number >= 0
        return is_json(v, (int, float)) and math.isfinite(v) and v >= 0

    if not (
        isinstance(value, dict)
        and all(size(value.get(k)) for k in ("position_rms", "reach"))
        and all(value.get(k) is None or size(value[k]) for k in ("orientation_rms", "size"))
    ):
        raise TypeError(
            "model_change must hold position_rms and reach [m], numbers >= 0, and "
            f"orientation_rms [rad] and size, numbers >= 0 or null; got {str(value)[:60]}"
        )
    return {
        "position_rms": float(value["position_rms"]),
        "orientation_rms": number(value.get("orientation_rms")),
        "reach": float(value["reach"]),
        "size": number(value.get("size")),
    }


def _pair(key: str, value: Any) -> tuple[float, ...] | None:
    """A saved (a, b) of numbers > 0, or None; [null, null] is (nan, nan): not recorded.

    ``max_correction`` has a third number, its size bound (a file saved before it has two:
    the size bound is NaN, not recorded).
    """
    if value is None:
        return None
    corr = key == "max_correction"
    if corr and isinstance(value, list) and value[:2] == [None, None] and len(value) in (2, 3):
        return (math.nan, math.nan, math.nan)
    if not (
        isinstance(value, list)
        and len(value) in ((2, 3) if corr else (2,))
        and all(is_json(v, (int, float)) and math.isfinite(v) and v > 0 for v in value)
    ):
        count = "two or three" if corr else "two"
        raise TypeError(f"{key} must be null or {count} numbers > 0, got {str(value)[:60]}")
    return (*map(float, value), math.nan) if corr and len(value) == 2 else tuple(map(float, value))


def fit_options(d: dict[str, Any], parameters: list[Any]) -> dict[str, Any]:
    """The ``max_correction`` and ``prior`` a loaded result's fit ran with.

    A file without ``prior`` gets the one its parameter table shows (each row's prior std, by
    unit; None when no row has one, NaN for a unit no row has); a file without
    ``max_correction`` gets (nan, nan, nan): not recorded.
    """
    out = {"max_correction": _pair("max_correction", d.get("max_correction", [None, None]))}
    if "prior" in d:
        out["prior"] = _pair("prior", d["prior"])
        return out
    stds = {u: [p.prior for p in parameters if p.unit == u and math.isfinite(p.prior)]
            for u in ("m", "rad")}  # fmt: skip
    out["prior"] = (
        tuple(stds[u][0] if stds[u] else math.nan for u in ("m", "rad"))
        if stds["m"] or stds["rad"]
        else None
    )
    return out


__all__ = [
    "ARRAYS",
    "FORMAT",
    "MAX_FILE_BYTES",
    "OPTIONAL",
    "PLAIN",
    "PLAIN_TYPES",
    "RESIDUALS",
    "RESIDUAL_FIELDS",
    "UNRECORDED",
    "fit_options",
    "inconsistent",
    "is_json",
    "model_change_field",
    "number",
    "numbers",
    "read_json",
    "to_json",
]
