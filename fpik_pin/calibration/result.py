"""``CalibrationResult``: what :func:`fpik_pin.calibrate` identified, how well, and its products.

Products: :meth:`CalibrationResult.robot` (the corrected model, loaded from the corrected URDF
text), :meth:`~CalibrationResult.urdf`, :meth:`~CalibrationResult.predict` (poses in the
sensor's frame, base registration included) and :meth:`~CalibrationResult.save` /
:meth:`~CalibrationResult.load` (JSON).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from fpik_pin import atomic, checks
from fpik_pin.calibration.plausible import ModelChange
from fpik_pin.calibration.resultfile import (
    ARRAYS,
    FORMAT,
    OPTIONAL,
    PLAIN,
    RESIDUAL_FIELDS,
    RESIDUALS,
    UNRECORDED,
    fit_options,
    inconsistent,
    model_change_field,
    number,
    numbers,
    read_json,
    to_json,
)
from fpik_pin.calibration.robust import DOWN_WEIGHT
from fpik_pin.calibration.urdf import calibrated_frame, corrected_urdf
from fpik_pin.calibration.validation import HoldOut, holdout_check
from fpik_pin.exceptions import ConfigurationError, ResultFileError
from fpik_pin.pose import orientation_error, pose12
from fpik_pin.robot import Robot


@dataclass
class CalibrationParameter:
    """One row of the parameter table.

    Attributes:
        name: E.g. ``joint3.ry``, ``tool.tz``, ``base.rx``, ``joint2.offset``.
        group: placements, offsets, tool or base.
        unit: ``m`` or ``rad``.
        value: The identified value (0 when not identified).
        std: Its standard deviation (a-posteriori; NaN when not identified).
        effect: How far that standard deviation alone moves the tool at random poses (RMS
            [m]; NaN when not identified): large values mark poorly determined parameters.
        identified: Whether the data determine it.
        reason: Why not: ``redundant`` (a combination of other parameters for any poses),
            ``no effect`` (it moves nothing that is measured), ``not excited`` (other poses
            would identify it; these data cannot tell it from the ones named); empty if
            identified.
        redundant_with: The identified parameters it cannot be told apart from.
        prior: The std of the prior the fit put on it [its unit] (NaN: none).
    """

    name: str
    group: str
    unit: str
    value: float
    std: float
    identified: bool
    reason: str = ""
    effect: float = math.nan
    redundant_with: list[str] = field(default_factory=list)
    prior: float = math.nan


@dataclass
class Residuals:
    """Per-sample errors of the model against the measurements.

    Attributes:
        position: |p_measured - p_model| [m], shape (N,).
        orientation: Geodesic angle [rad], shape (N,) (NaN with position-only data).
    """

    position: np.ndarray
    orientation: np.ndarray

    def summary(self) -> dict[str, float]:
        """RMS and max of both errors."""
        out = {}
        for key, v in (("position", self.position), ("orientation", self.orientation)):
            ok = np.isfinite(v)
            out[f"{key}_rms"] = float(np.sqrt(np.mean(v[ok] ** 2))) if ok.any() else math.nan
            out[f"{key}_max"] = float(v[ok].max()) if ok.any() else math.nan
        return out


@dataclass
class CalibrationResult:
    """The outcome of :func:`fpik_pin.calibrate`.

    Attributes:
        robot_info: Name, source, frame, joint names of the nominal model.
        groups: The parameter groups asked for. measure: ``pose`` or ``position``.
        sigma_position: Noise std assumed [m]. sigma_rotation: [rad].
        parameters: The parameter table.
        joint_corrections: (nq, 6) twists [m, rad] of the joint placements.
        tool_correction: (6,) twist of the end-effector frame. base_correction: (6,) twist
            of the base registration (the sensor's frame: measured = exp6(base) · model).
        rank: Parameters identified. structural_rank: Parameters any poses could identify
            (the base parameters). n_parameters: Parameters asked for.
        condition: Condition number of the identified columns (unit-norm columns).
        residual_scale: sqrt(SSR / (rows - rank)) of the fit: ≈ 1 when the noise levels
            given are right (robust loss: Σ w_i² |r_i|² over Σ w_i rows - rank).
        predicted_error: The tool position's standard deviation at random poses implied by
            the parameters' covariance (RMS [m]): the accuracy to expect away from the data.
            It covers the identified parameters only: the error of one left at its nominal
            value (not excited, or redundant with one that took its effect) is not in it.
        converged: Whether Levenberg-Marquardt met a convergence test. iterations: its steps.
        stop: Which test ended the last fit (:data:`~.identification.STOPS`: ``step``,
            ``cost``, ``rate``, ``gradient`` or ``nothing`` converged; ``damping`` (a stall),
            ``slow``, ``iterations`` or ``reweighting`` (a robust loss's weights still moving
            after its refits) did not); ``unrecorded`` in a file saved before.
        before: Residuals of the nominal model on the fitted samples. after: of the result.
        outliers: Fitted samples whose residual exceeds the 99.9 % chi-square bound.
        loss: The fit's loss (``linear``: least squares; see :mod:`.robust`).
        weights: Each fitted sample's weight in the end (1 for all with ``linear``; 0: left
            out); the stds are those of the fit with these weights.
        max_correction: The bound the fit was checked against ((shift, turn, size); None:
            none; NaN: not recorded, e.g. the size in a file saved before it was). prior: The prior it ran with ((shift, turn) or None).
        holdout_before / holdout_after: Residuals on the held-out samples (None without);
            :attr:`holdout` judges them as the fit's loss does.
        train_index / holdout_index: Which input samples were fitted / held out.
        warnings: Poor conditioning, parameters the data cannot identify, outliers, ...
        wall_time: Seconds spent.
        model_change: How far the corrections moved the predictions at random poses (base
            registration left out): ``position_rms`` [m], ``orientation_rms`` [rad] (None
            with positions only), ``reach`` [m] (see :mod:`.plausible`); empty in a result
            saved before it was recorded.
        nominal_urdf: The nominal URDF text. package_dirs: mesh directories.
    """

    robot_info: dict[str, Any]
    groups: list[str]
    measure: str
    sigma_position: float
    sigma_rotation: float
    parameters: list[CalibrationParameter]
    joint_corrections: np.ndarray
    tool_correction: np.ndarray
    base_correction: np.ndarray
    rank: int
    structural_rank: int
    n_parameters: int
    condition: float
    residual_scale: float
    predicted_error: float
    converged: bool
    iterations: int
    before: Residuals
    after: Residuals
    outliers: np.ndarray
    holdout_before: Residuals | None
    holdout_after: Residuals | None
    train_index: np.ndarray
    holdout_index: np.ndarray
    warnings: list[str]
    wall_time: float
    nominal_urdf: str
    package_dirs: list[str] = field(default_factory=list)
    model_change: dict[str, float] = field(default_factory=dict)
    loss: str = "linear"
    weights: np.ndarray = field(default_factory=lambda: np.ones(0))
    max_correction: tuple[float, ...] | None = (math.nan, math.nan, math.nan)
    prior: tuple[float, float] | None = None
    stop: str = UNRECORDED

    # ------------------------------------------------------------------ products
    @property
    def identifiable(self) -> bool:
        """Whether the data identify every base parameter of the groups asked for."""
        return self.rank == self.structural_rank

    def nominal(self) -> Robot:
        """The nominal model the calibration started from (its locked joints locked again)."""
        robot = Robot.from_urdf_string(
            self.nominal_urdf,
            frame=self.robot_info["frame"],
            source=self.robot_info.get("source", "<calibration>"),
            package_dirs=self.package_dirs,
        )
        return self._locked(robot)

    def _locked(self, robot: Robot) -> Robot:
        # A locked joint stays a moving joint in the URDF; its placement and motion fold into
        # the next joint's placement in the model, whose correction acts on the right of that
        # joint's own <origin>: the corrected file is right for the same locked values.
        locked = self.robot_info.get("locked_joints") or {}
        return robot.with_locked_joints(locked) if locked else robot

    def _corrected(self, nominal: Robot) -> tuple[str, str]:
        """(corrected URDF text, its end-effector frame) from the nominal model."""
        tool = "tool" in self.groups
        frame = calibrated_frame(nominal, tool)
        added = f"; end-effector frame {frame} (added)" if frame != nominal.frame else ""
        src = self.robot_info.get("source", "")
        text = corrected_urdf(
            nominal,
            self.joint_corrections,
            self.tool_correction if tool else None,
            comment=f"calibrated by fpik_pin from {src}: {self.rank} parameters "
            f"({', '.join(self.groups)}), {self.measure} data{added}",
        )
        return text, frame

    def urdf(self) -> str:
        """The corrected URDF text (corrections in joint origins; base not included).

        A tool correction of a frame that no fixed joint carries comes as a new fixed frame
        (:attr:`frame`); the nominal frame stays in the file, uncorrected.
        """
        return self._corrected(self.nominal())[0]

    @property
    def frame(self) -> str:
        """The corrected model's end-effector frame.

        The nominal one, or the frame the tool correction was added as
        (``<frame>_calibrated``) when no fixed joint carries the nominal one.
        """
        return calibrated_frame(self.nominal(), "tool" in self.groups)

    def robot(self) -> Robot:
        """The corrected model, loaded from :meth:`urdf` (frame :attr:`frame`; no base).

        A nominal model with locked joints gives a corrected one with the same joints locked
        at the same values (the URDF moves them; it is calibrated at those values only).
        """
        text, frame = self._corrected(self.nominal())
        robot = self._locked(
            Robot.from_urdf_string(
                text,
                frame=frame,
                source=f"calibrated:{self.robot_info.get('source', '')}",
                package_dirs=self.package_dirs,
            )
        )
        robot.name = f"{self.robot_info.get('name', robot.name)}_calibrated"
        return robot

    @property
    def holdout(self) -> HoldOut | None:
        """The hold-out check (:mod:`.validation`; None without a hold-out).

        Which held-out samples the fit's loss rejects, and the figures over the others.
        """
        return holdout_check(self)

    @property
    def change(self) -> ModelChange | None:
        """:attr:`model_change` as a :class:`~.plausible.ModelChange` (None if not recorded)."""
        if not self.model_change:
            return None
        c = self.model_change
        return ModelChange(
            c["position_rms"], number(c.get("orientation_rms")), c["reach"], number(c.get("size"))
        )

    @property
    def base_placement(self) -> np.ndarray:
        """The robot base in the sensor's frame, 4×4 (identity without base registration)."""
        return pin.exp6(pin.Motion(np.asarray(self.base_correction, dtype=float))).homogeneous

    def _configurations(self, q: Any, robot: Robot, what: str) -> np.ndarray:
        """Q as (N, nq) rows for ``robot``, which must have the calibrated robot's joints."""
        checks.robot(what, robot)
        names = list(self.robot_info.get("joint_names", []))
        if names and list(robot.joint_names) != names:
            raise ConfigurationError(
                f"{what} {robot.name} has joints {', '.join(robot.joint_names)}; the calibration "
                f"is of {', '.join(names)}"
            )
        Q = np.atleast_2d(checks.real_array("q", q, ConfigurationError))
        if Q.ndim != 2 or Q.shape[1] != robot.nq or not len(Q):
            raise ConfigurationError(
                f"q has shape {np.shape(q)}; expected (N, {robot.nq}) joint coordinates, N >= 1"
            )
        return Q

    def predict(self, q: np.ndarray, robot: Robot | None = None) -> np.ndarray:
        """Poses the sensor would measure at q (N, nq) or (nq,), pose12 rows (N, 12).

        Raises:
            ConfigurationError: q of the wrong shape or non-finite, or a ``robot`` with other
                joints than the calibrated one.
        """
        robot = self.robot() if robot is None else robot
        Q = self._configurations(q, robot, "robot")
        B = self.base_placement
        out = []
        for qk in Q:
            x = robot.pose12(qk)
            R, p = B[:3, :3] @ x[:9].reshape(3, 3), B[:3, :3] @ x[9:] + B[:3, 3]
            out.append(pose12(R, p))
        return np.array(out)

    def error_against(self, exact: Robot, q: np.ndarray) -> dict[str, float]:
        """Model error against a known exact model at q (N, nq): RMS and max, [m] and [rad].

        The poses the calibration predicts (:meth:`predict`: the base registration included)
        against the exact model's, i.e. for data measured in the exact model's base frame (a
        simulated sensor). With the ``base`` group the registration takes the first joint's
        placement, so the URDF alone is right only together with it.

        Raises:
            ParameterError: ``exact`` is not a Robot.
            ConfigurationError: q of the wrong shape or non-finite, or an exact arm with other
                joints than the calibrated one.
        """
        Q = self._configurations(q, exact, "exact")
        model = self.predict(Q)
        truth = np.array([exact.pose12(qk) for qk in Q])
        res = Residuals(
            np.linalg.norm(model[:, 9:] - truth[:, 9:], axis=1), orientation_error(model, truth)
        )
        return res.summary()

    # ------------------------------------------------------------------ reporting
    def table(self) -> str:
        """The parameter table as text (a ``prior`` column when the fit had one)."""
        priors = any(math.isfinite(p.prior) for p in self.parameters)
        head = f" {'prior':>9}" if priors else ""
        lines = [
            f"{'parameter':<30} {'value':>14} {'std':>11}{head} {'effect [m]':>11}  identified",
        ]
        for p in self.parameters:
            std = "-" if not math.isfinite(p.std) else f"{p.std:.3g}"
            if priors:
                std = f"{std:>11} {'-' if not math.isfinite(p.prior) else f'{p.prior:.3g}':>9}"
            effect = "-" if not math.isfinite(p.effect) else f"{p.effect:.3g}"
            status = "yes" if p.identified else f"no ({p.reason})"
            if p.redundant_with:
                more = len(p.redundant_with) - 3
                status += " with " + ", ".join(p.redundant_with[:3])
                status += f" +{more}" if more > 0 else ""
            lines.append(f"{p.name:<30} {p.value:>14.6g} {std:>11} {effect:>11}  {status}")
        return "\n".join(lines)

    def summary(self) -> dict[str, Any]:
        """The headline numbers (JSON-ready)."""
        out: dict[str, Any] = {
            "robot": self.robot_info.get("name"),
            "measure": self.measure,
            "groups": list(self.groups),
            "samples": len(self.train_index),
            "holdout_samples": len(self.holdout_index),
            "parameters": self.n_parameters,
            "rank": self.rank,
            "structural_rank": self.structural_rank,
            "identifiable": self.identifiable,
            "condition": self.condition,
            "residual_scale": self.residual_scale,
            "predicted_error": self.predicted_error,
            "converged": self.converged,
            "stop": self.stop,
            "iterations": self.iterations,
            "outliers": int(np.count_nonzero(self.outliers)),
            "loss": self.loss,
            "max_correction": None if self.max_correction is None else list(self.max_correction),
            "prior": None if self.prior is None else list(self.prior),
            "down_weighted": int(np.count_nonzero(np.asarray(self.weights) < DOWN_WEIGHT)),
            "before": self.before.summary(),
            "after": self.after.summary(),
            "warnings": list(self.warnings),
            "wall_time": self.wall_time,
        }
        if self.model_change:
            out["model_change"] = dict(self.model_change)
        if self.holdout_after is not None and self.holdout_before is not None:
            out["holdout_before"] = self.holdout_before.summary()
            out["holdout_after"] = self.holdout_after.summary()
            out["holdout_kept"] = self.holdout.summary()
        return out

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """Everything, JSON-ready (arrays as lists, NaN as None)."""
        d = {
            "format": FORMAT,
            **{k: getattr(self, k) for k in (*PLAIN, *OPTIONAL)},
            "parameters": [asdict(p) for p in self.parameters],
        }
        for key in (*ARRAYS, "weights"):
            d[key] = np.asarray(getattr(self, key)).tolist()
        for key in RESIDUALS:
            value = getattr(self, key)
            d[key] = None if value is None else {k: v.tolist() for k, v in asdict(value).items()}
        return to_json(d)

    def save(self, path: str | Path) -> Path:
        """Writes the result as JSON, atomically. Returns the path."""
        path = checks.path("path", path)
        return atomic.write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> CalibrationResult:
        """Reads a result written by :meth:`save`.

        Raises:
            ResultFileError: Missing, unreadable or not a calibration result.
        """
        path = checks.path("calibration file", path, ResultFileError)
        d = read_json(path)
        try:
            kw = {k: d[k] for k in PLAIN}
            kw["model_change"] = model_change_field(d.get("model_change", {}))
            kw["loss"] = d.get("loss", "linear")
            kw["stop"] = d.get("stop", UNRECORDED)
            kw["parameters"] = [
                CalibrationParameter(
                    **{
                        **p,
                        "std": number(p["std"]),
                        "effect": number(p["effect"]),
                        "prior": number(p.get("prior")),
                    }
                )
                for p in d["parameters"]
            ]
            for key in ARRAYS:
                kw[key] = np.array(d[key], dtype=float if "index" not in key else int)
            kw["outliers"] = kw["outliers"].astype(bool)
            kw.update(fit_options(d, kw["parameters"]))
            kw["weights"] = (
                numbers(d["weights"]) if "weights" in d else np.ones(len(kw["train_index"]))
            )
            for key in RESIDUALS:
                v = d[key]
                kw[key] = (
                    None if v is None else Residuals(*(numbers(v[k]) for k in RESIDUAL_FIELDS))
                )
            kw["condition"] = number(kw["condition"])
            kw["residual_scale"] = number(kw["residual_scale"])
            kw["predicted_error"] = number(kw["predicted_error"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ResultFileError(f"calibration file {str(path)!r} is incomplete: {exc}") from exc
        bad = inconsistent(kw)
        if bad:
            raise ResultFileError(f"calibration file {str(path)!r}: {bad}")
        return cls(**kw)


__all__ = ["FORMAT", "CalibrationParameter", "CalibrationResult", "Residuals"]
