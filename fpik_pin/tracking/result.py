"""What a run returns: :class:`TrackResult` (npz I/O, provenance) and :class:`SolveResult`."""

from __future__ import annotations

import functools
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin import atomic
from fpik_pin.exceptions import ResultFileError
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
        path = Path(path)
        arrays = {name: getattr(self, name) for name in (*self._ARRAYS, *self._OPTIONAL_ARRAYS)}
        arrays.update({f"diag_{k}": v for k, v in self.diagnostics.items()})
        meta = {name: getattr(self, name) for name in self._SCALARS}
        arrays["meta_json"] = np.array(json.dumps(meta, default=_json_default))
        with atomic.atomic_path(path) as tmp, tmp.open("wb") as fh:
            np.savez_compressed(fh, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> TrackResult:
        """Reads a result written by :meth:`save`.

        Raises:
            ResultFileError: Missing, truncated or not a TrackResult file.
        """
        path = Path(path)
        if not path.is_file():
            raise ResultFileError(f"result file {str(path)!r} does not exist")
        try:
            with np.load(path, allow_pickle=False) as data:
                missing = [n for n in (*cls._ARRAYS, "meta_json") if n not in data.files]
                if missing:
                    raise ResultFileError(
                        f"{str(path)!r} is not a fpik_pin result: missing {', '.join(missing)}"
                    )
                names = [*cls._ARRAYS, *(n for n in cls._OPTIONAL_ARRAYS if n in data.files)]
                arrays = {n: np.array(data[n]) for n in names}
                diagnostics = {
                    n.removeprefix("diag_"): np.array(data[n])
                    for n in data.files
                    if n.startswith("diag_")
                }
                meta = json.loads(str(data["meta_json"]))
        except ResultFileError:
            raise
        except (
            OSError,
            ValueError,
            zipfile.BadZipFile,
            EOFError,
            KeyError,
            json.JSONDecodeError,
        ) as exc:
            raise ResultFileError(
                f"result file {str(path)!r} is unreadable or truncated: {exc}"
            ) from exc
        return cls(
            **arrays, diagnostics=diagnostics, **{k: meta[k] for k in cls._SCALARS if k in meta}
        )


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
