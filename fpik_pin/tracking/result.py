"""What a run returns: :class:`TrackResult` (npz I/O, provenance) and :class:`SolveResult`."""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin import atomic, checks, npzfile
from fpik_pin.exceptions import OutputError, ParameterError, ResultFileError
from fpik_pin.robot import Robot


@dataclass
class TrackResult:
    """The outcome of :func:`~fpik_pin.tracking.track`.

    Arrays cover the grid points completed (all of them unless ``status != "ok"``).

    Attributes:
        s: Grid parameter values, shape (K,).
        targets: Target poses x^N, pose12, shape (K, 12).
        q: Joint positions after each grid point's iterations [rad or m], shape (K, nq).
        measured: Measured pose f(q) at each q, pose12, shape (K, 12).
        position_error: |p_target - p_measured| [m], shape (K,).
        orientation_error: Geodesic angle of R_targetᵀ R_measured [rad], shape (K,).
        orientation_error_frobenius: The paper's norm of the 9 rotation entries' difference.
        iterations: Internal iterations used at each grid point, shape (K,).
        diagnostics: Per-iteration values (``step_norm``, solver-specific keys such as
            ``n_angle`` and ``abstract_angle``; ``grid_index`` maps them to grid points).
            Empty in :func:`~fpik_pin.batch.track_batch`'s results unless asked for.
        q0: The start configuration.
        measurements: How many times the plant was read.
        dropped: Measurements lost (MeasurementError or non-finite readings).
        status: ``"ok"`` or why the run stopped early.
        solver: The solver's name. solver_params: its parameters.
        robot: Name, source, frame, nq and joint names of the nominal model.
        plant: The plant's description (when it offers ``params()``).
        schedule: The iteration schedule.
        wall_time: Seconds spent in the loop.
        meta: Free-form extra metadata (scenario name, package versions, ...).
        warnings: What a run with status "ok" may still hide (see
            :func:`fpik_pin.metrics.run_warnings`).
        true_position_error: The error of the real arm itself [m], shape (K,), when the plant
            knows it (``plant.true_pose(q)``, e.g. a simulated sensor with noise); else empty.
        true_orientation_error: Likewise [rad].
        iteration_q: With ``record="iterations"``: the q of every accepted measurement, in
            order, shape (M, nq); else empty.
        iteration_measured: The measured pose12 of each, shape (M, 12); else empty.
    """

    s: np.ndarray
    targets: np.ndarray
    q: np.ndarray
    measured: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    orientation_error_frobenius: np.ndarray
    iterations: np.ndarray
    diagnostics: dict[str, np.ndarray]
    q0: np.ndarray
    measurements: int
    dropped: int
    status: str
    solver: str
    solver_params: dict[str, Any]
    robot: dict[str, Any]
    plant: dict[str, Any] = field(default_factory=dict)
    schedule: dict[str, int] = field(default_factory=dict)
    wall_time: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    true_position_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    true_orientation_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    iteration_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    iteration_measured: np.ndarray = field(default_factory=lambda: np.zeros((0, 12)))

    _ARRAYS = (
        "s",
        "targets",
        "q",
        "measured",
        "position_error",
        "orientation_error",
        "orientation_error_frobenius",
        "iterations",
        "q0",
    )
    #: Arrays that older files may lack.
    _OPTIONAL_ARRAYS = (
        "true_position_error",
        "true_orientation_error",
        "iteration_q",
        "iteration_measured",
    )
    _SCALARS = (
        "measurements",
        "dropped",
        "status",
        "solver",
        "solver_params",
        "robot",
        "plant",
        "schedule",
        "wall_time",
        "meta",
        "warnings",
    )

    @property
    def ok(self) -> bool:
        """True when every grid point was tracked without a numerical failure."""
        return self.status == "ok"

    @property
    def joint_steps(self) -> np.ndarray:
        """|q_k - q_(k-1)|_∞ per grid point [rad or m], shape (K,) (the first from q0)."""
        prev = np.vstack([self.q0[None, :], self.q[:-1]])
        return np.abs(self.q - prev).max(axis=1) if len(self.q) else np.zeros(0)

    def save(self, path: str | Path) -> Path:
        """Writes the result as ``.npz`` (arrays + JSON metadata), atomically.

        Returns:
            The path written.
        """
        path = checks.path("path", path)
        arrays = {name: getattr(self, name) for name in (*self._ARRAYS, *self._OPTIONAL_ARRAYS)}
        arrays.update({f"diag_{k}": v for k, v in self.diagnostics.items()})
        meta = {name: getattr(self, name) for name in self._SCALARS}
        arrays["meta_json"] = np.array(json.dumps(meta, default=_json_default))
        with atomic.atomic_path(path) as tmp:
            try:
                with tmp.open("wb") as fh:
                    np.savez_compressed(fh, **arrays)
            except OSError as exc:
                raise OutputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from exc
        return path

    @classmethod
    def load(cls, path: str | Path, *, max_bytes: int | None = None) -> TrackResult:
        """Reads a result written by :meth:`save`, checking every member.

        Args:
            path: The ``.npz`` file.
            max_bytes: Bound on its uncompressed size; default 256 MiB or 20 times the file's
                size, whichever is larger (see :mod:`fpik_pin.npzfile`).

        Raises:
            ResultFileError: Missing, truncated, corrupt, too large when uncompressed, or not
                a TrackResult file: a member missing or of the wrong dtype or shape, lengths
                that disagree, metadata of the wrong types. One line naming the problem.
        """
        path = checks.path("result file", path, ResultFileError)
        what = f"result file {str(path)!r}"
        if not path.is_file():
            raise ResultFileError(
                f"{what} does not exist" if not path.exists() else f"{what} is not a file"
            )
        if max_bytes is not None and (
            isinstance(max_bytes, bool) or not isinstance(max_bytes, int) or max_bytes < 0
        ):
            raise ParameterError(f"max_bytes must be a whole number >= 0, got {max_bytes!r:.40}")
        data = npzfile.read_arrays(
            path, ResultFileError, what, text=("meta_json",), max_bytes=max_bytes
        )
        missing = [n for n in (*cls._ARRAYS, "meta_json") if n not in data]
        if missing:
            raise ResultFileError(f"{what} is not a fpik_pin result: missing {', '.join(missing)}")
        arrays = {n: data[n] for n in (*cls._ARRAYS, *cls._OPTIONAL_ARRAYS) if n in data}
        diagnostics = {n.removeprefix("diag_"): v for n, v in data.items() if n.startswith("diag_")}
        _check_arrays(arrays, diagnostics, what)
        meta = _read_meta(data["meta_json"], what, nq=arrays["q"].shape[1])
        _check_values(arrays, what)
        return cls(**arrays, diagnostics=diagnostics, **meta)


#: The metadata of a result file and the JSON types each may have.
_META_TYPES: dict[str, tuple[type, ...]] = {
    "measurements": (int,),
    "dropped": (int,),
    "status": (str,),
    "solver": (str,),
    "solver_params": (dict,),
    "robot": (dict,),
    "plant": (dict,),
    "schedule": (dict,),
    "wall_time": (int, float),
    "meta": (dict,),
    "warnings": (list,),
}
#: The metadata every result file has (TrackResult's fields without defaults).
_META_REQUIRED = ("measurements", "dropped", "status", "solver", "solver_params", "robot")
_JSON_NAMES = {int: "an integer", float: "a number", str: "a string", dict: "an object",
               list: "a list"}  # fmt: skip


def _shape_error(what: str, name: str, arr: np.ndarray, expected: str) -> ResultFileError:
    return ResultFileError(f"{what}: {name} has shape {arr.shape}; expected {expected}")


def _check_arrays(arrays: dict[str, np.ndarray], diagnostics: dict[str, np.ndarray], what: str):
    """Shapes and cross-lengths of a result's arrays (K grid points, nq joints, M records)."""
    q = arrays["q"]
    if q.ndim != 2 or q.shape[1] < 1:
        raise _shape_error(what, "q", q, "(K, nq) with nq >= 1")
    K, nq = q.shape
    expected = {
        "s": (K,), "targets": (K, 12), "measured": (K, 12), "position_error": (K,),
        "orientation_error": (K,), "orientation_error_frobenius": (K,), "iterations": (K,),
        "q0": (nq,),
    }  # fmt: skip
    for name, shape in expected.items():
        if arrays[name].shape != shape:
            raise _shape_error(what, name, arrays[name], f"{shape} (q has shape {q.shape})")
    for name in ("true_position_error", "true_orientation_error"):
        if name in arrays and arrays[name].shape not in ((K,), (0,)):
            raise _shape_error(what, name, arrays[name], f"({K},) or (0,)")
    iq, im = arrays.get("iteration_q"), arrays.get("iteration_measured")
    if iq is not None and iq.size and (iq.ndim != 2 or iq.shape[1] != nq):
        raise _shape_error(what, "iteration_q", iq, f"(M, {nq})")
    if im is not None and im.size and (im.ndim != 2 or im.shape[1] != 12):
        raise _shape_error(what, "iteration_measured", im, "(M, 12)")
    if iq is not None and im is not None and len(iq) != len(im):
        raise ResultFileError(
            f"{what}: iteration_q has {len(iq)} rows, iteration_measured {len(im)}"
        )
    if arrays["iterations"].dtype.kind not in "iu":
        raise ResultFileError(
            f"{what}: iterations must be integers, got dtype {arrays['iterations'].dtype}"
        )
    lengths = {name: v.shape for name, v in diagnostics.items()}
    if any(len(shape) != 1 for shape in lengths.values()) or len(set(lengths.values())) > 1:
        raise ResultFileError(
            f"{what}: diagnostics must be 1-D arrays of one length, got shapes "
            f"{', '.join(f'{k} {v}' for k, v in lengths.items())}"
        )
    for name in ("s", "q", "q0", "targets"):
        if not np.isfinite(arrays[name]).all():
            raise ResultFileError(f"{what}: {name} has non-finite entries")


def _check_values(arrays: dict[str, np.ndarray], what: str) -> None:
    """Values no run makes: s not increasing, negative iterations or errors."""
    if len(arrays["s"]) > 1 and not (np.diff(arrays["s"]) > 0).all():
        raise ResultFileError(f"{what}: s must increase strictly, as in every run")
    if arrays["iterations"].size and arrays["iterations"].min() < 0:
        raise ResultFileError(f"{what}: iterations has negative entries")
    for name in ("position_error", "orientation_error", "orientation_error_frobenius"):
        if (arrays[name] < 0).any():  # NaN stays: position-only runs have no orientation error
            raise ResultFileError(f"{what}: {name} has negative entries")


def _read_meta(raw: np.ndarray, what: str, nq: int) -> dict[str, Any]:
    """The metadata fields of a result file, type-checked."""
    if raw.shape != ():
        raise ResultFileError(f"{what}: meta_json has shape {raw.shape}; expected one string")
    try:
        meta = json.loads(str(raw))
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ResultFileError(f"{what}: meta_json is not valid JSON: {exc}") from exc
    if not isinstance(meta, dict):
        raise ResultFileError(
            f"{what}: meta_json must hold a JSON object, got {type(meta).__name__}"
        )
    absent = [key for key in _META_REQUIRED if key not in meta]
    if absent:
        raise ResultFileError(f"{what}: meta_json lacks {', '.join(absent)}")
    out = {}
    for key, types in _META_TYPES.items():
        if key not in meta:
            continue
        value = meta[key]
        if isinstance(value, bool) or not isinstance(value, types):
            raise ResultFileError(
                f"{what}: {key} must be {_JSON_NAMES[types[0]]}, got {value!r:.60}"
            )
        out[key] = value
    for key in ("measurements", "dropped"):
        if out.get(key, 0) < 0:
            raise ResultFileError(f"{what}: {key} must be >= 0, got {out[key]!r}")
    if out["dropped"] > out["measurements"]:
        raise ResultFileError(
            f"{what}: dropped = {out['dropped']} readings of {out['measurements']} taken"
        )
    if not math.isfinite(out.get("wall_time", 0.0)):
        raise ResultFileError(f"{what}: wall_time must be finite, got {out['wall_time']!r}")
    if not all(isinstance(w, str) for w in out.get("warnings", [])):
        raise ResultFileError(f"{what}: warnings must be a list of strings")
    robot = out.get("robot", {})
    if "nq" in robot and (isinstance(robot["nq"], bool) or robot["nq"] != nq):
        raise ResultFileError(f"{what}: robot nq is {robot['nq']!r:.40}, but q has {nq} columns")
    for key in ("name", "source", "frame"):
        if key in robot and not isinstance(robot[key], str):
            raise ResultFileError(f"{what}: robot {key} must be a string, got {robot[key]!r:.40}")
    names = robot.get("joint_names", [])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ResultFileError(f"{what}: robot joint_names must be a list of strings")
    return out


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return str(obj)


@dataclass
class SolveResult:
    """The outcome of :func:`~fpik_pin.tracking.solve` (point IK).

    Attributes:
        q: Final joint position. position_error [m], orientation_error [rad]: at q, measured.
        iterations: Iterations run. measurements: Plant readings. status: ``"converged"``,
            ``"max_iter"``, or why it stopped early.
    """

    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int
    measurements: int
    status: str

    @property
    def converged(self) -> bool:
        """True when both tolerances were met."""
        return self.status == "converged"


def robot_info(robot: Robot) -> dict[str, Any]:
    """The nominal model's identity for result metadata."""
    return {
        "name": robot.name,
        "source": robot.source,
        "frame": robot.frame,
        "nq": robot.nq,
        "joint_names": list(robot.joint_names),
    }


def package_versions() -> dict[str, str]:
    """Versions of fpik_pin and the packages its numbers depend on, for result metadata."""
    return dict(_package_versions())


@functools.lru_cache(maxsize=1)
def _package_versions() -> tuple[tuple[str, str], ...]:
    # Looked up once per process: importlib.metadata costs about a millisecond per call.
    from importlib.metadata import PackageNotFoundError, version

    out = []
    for name in ("fpik_pin", "pin", "numpy", "numba"):
        try:
            out.append((name, version(name)))
        except PackageNotFoundError:
            out.append((name, "not installed"))
    return tuple(out)


__all__ = ["SolveResult", "TrackResult", "package_versions", "robot_info"]
