"""Calibration from data with outliers: the plain fit against the robust losses, same data.

Outliers as real measurement glitches make them (a marker swap, an occlusion spike, a sample
taken while the arm still moved): a fraction of the samples, chosen at random, moved by a
given distance in a random direction and, with poses, turned by ``distance /``
:data:`ROTATION_LEVER` rad about a random axis (a rigid marker body of that size).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from fpik_pin.calibration import CalibrationWarning, calibrate, excitation_poses
from fpik_pin.calibration.robust import DOWN_WEIGHT
from fpik_pin.plant import ModelPlant
from fpik_pin.robot import Robot

#: An outlier moved by d [m] is also turned by d / ROTATION_LEVER [rad] (pose data).
ROTATION_LEVER = 0.1
#: The key of the reference in :func:`outlier_case`: the plain fit on the same data without
#: the outliers (what a robust fit can hope to match).
WITHOUT = "without"


def add_outliers(
    measured: np.ndarray, fraction: float, size: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """A copy of pose12 rows (N, 12) with round(fraction x N) of them made outliers.

    Args:
        measured: pose12 rows (rotation row-major, position [m]).
        fraction: Share of the samples to corrupt, in [0, 1].
        size: How far each is moved [m] (and turned: size / :data:`ROTATION_LEVER` [rad]).
        rng: Chooses the samples, directions and axes.

    Returns:
        The corrupted rows and the indices of the outliers.
    """
    X = np.array(measured, dtype=float)
    count = round(fraction * len(X))
    index = np.sort(rng.choice(len(X), count, replace=False))
    for k in index:
        d = rng.standard_normal(3)
        axis = rng.standard_normal(3)
        X[k, 9:] += size * d / np.linalg.norm(d)
        turn = pin.exp3(axis / np.linalg.norm(axis) * (size / ROTATION_LEVER))
        X[k, :9] = (turn @ X[k, :9].reshape(3, 3)).reshape(-1)
    return X, index


def outlier_case(
    nominal: Robot,
    exact: Robot,
    q_test: np.ndarray,
    *,
    n: int,
    sigma: float,
    measure: str,
    fraction: float,
    size: float,
    seed: int,
    losses: Sequence[str],
) -> dict[str, dict[str, Any]]:
    """Calibrates one data set under each loss and compares each model with ``exact``.

    The data: n random excitation poses measured on ``exact`` with noise σ (m and rad; 0:
    noise-free, then fitted as σ = 1e-4), then :func:`add_outliers`. Losses are run in the
    order given, on the same data.

    Returns:
        Per loss, and for :data:`WITHOUT` (the plain fit without the outliers): ``position_rms`` / ``position_max`` of the model error at ``q_test`` [m],
        ``predicted`` (the result's predicted_error [m]), ``wall_time`` [s], ``outliers``
        (flagged), ``caught`` (planted outliers flagged or weighted below
        :data:`~fpik_pin.calibration.robust.DOWN_WEIGHT`), ``false_alarms`` (other samples
        so marked), ``planted``,
        ``poses`` (the model's pose12 at ``q_test``, for comparisons between losses).
    """
    rng = np.random.default_rng(seed)
    q = excitation_poses(nominal, n, rng=rng)
    if sigma > 0:
        plant = ModelPlant(exact, sigma, sigma, rng=np.random.default_rng(seed + 1000))
        X = np.array([plant.measure(qk) for qk in q])
    else:
        X = np.array([exact.pose12(qk) for qk in q])
    X, bad = add_outliers(X, fraction, size, rng)
    data = X if measure == "pose" else X[:, 9:]
    truth = np.array([exact.pose12(qk) for qk in q_test])
    fitted_sigma = sigma if sigma > 0 else 1e-4
    keep = np.setdiff1d(np.arange(n), bad)
    out: dict[str, dict[str, Any]] = {}
    for loss in (*losses, WITHOUT):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CalibrationWarning)
            result = calibrate(
                nominal,
                q if loss != WITHOUT else q[keep],
                data if loss != WITHOUT else data[keep],
                sigma_position=fitted_sigma,
                sigma_rotation=fitted_sigma,
                loss=loss if loss != WITHOUT else "linear",
            )
        wall = time.perf_counter() - t0
        poses = result.predict(q_test)
        err = np.linalg.norm(poses[:, 9:] - truth[:, 9:], axis=1)
        if loss == WITHOUT:
            marked = np.zeros(n, dtype=bool)  # nothing to catch: the outliers are not there
        else:
            marked = (np.asarray(result.weights) < DOWN_WEIGHT) | np.asarray(result.outliers)
        out[loss] = {
            "position_rms": float(np.sqrt(np.mean(err**2))),
            "position_max": float(err.max()),
            "predicted": float(result.predicted_error),
            "wall_time": wall,
            "outliers": int(np.count_nonzero(result.outliers)),
            "caught": int(np.count_nonzero(marked[bad])),
            "false_alarms": int(np.count_nonzero(marked) - np.count_nonzero(marked[bad])),
            "planted": len(bad),
            "poses": poses,
        }
    return out


__all__ = ["ROTATION_LEVER", "WITHOUT", "add_outliers", "outlier_case"]
