"""The hold-out check: the fit's model on samples it did not see, judged as the fit judges.

A held-out sample is measured against the fit's own outlier bound (:mod:`.robust`: from the
fitted samples' median residual) and given the weight the fit's loss would give it there. A
robust loss *rejects* a held-out sample whose weight would be below
:data:`~.robust.DOWN_WEIGHT`, as it down-weights a fitted one: one grossly wrong reading in
the hold-out set then says nothing about the model, and the check's figure is the RMS over
the others. The raw RMS over every held-out sample stays reported. The linear loss rejects
nothing: its figure is the raw one.

Everything is derived from the residuals a result keeps (position [m], geodesic angle [rad])
and its noise stds: |r_i|² = (|Δp| / σ_p)² + (angle / σ_r)² is the squared weighted residual
the fit used, so results saved before this module load with the same check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from fpik_pin.calibration.robust import CHI2_999, DOWN_WEIGHT, outlier_bound, weight


def squared_residuals(res: Any, measure: str, sigma_position: float, sigma_rotation: float):
    """Each sample's squared weighted residual norm s_i from its Residuals, (N,)."""
    s = (np.asarray(res.position, dtype=float) / sigma_position) ** 2
    if measure == "pose":
        s = s + (np.asarray(res.orientation, dtype=float) / sigma_rotation) ** 2
    return s


def _rms_max(v: np.ndarray) -> tuple[float, float]:
    ok = v[np.isfinite(v)]
    if not ok.size:
        return math.nan, math.nan
    return float(np.sqrt(np.mean(ok**2))), float(ok.max())


@dataclass(frozen=True)
class HoldOut:
    """The hold-out check of a calibration (:attr:`CalibrationResult.holdout`).

    Attributes:
        index: The held-out samples' indices in the input, (M,).
        weights: The weight the fit's loss gives each at the fit's outlier bound (1 with
            ``linear``), (M,).
        outliers: Whether each lies beyond that bound (as the fitted samples' flags), (M,).
        position: Their position errors after the fit [m], (M,). orientation: [rad] (NaN
            with positions only).
        loss: The fit's loss.
    """

    index: np.ndarray
    weights: np.ndarray
    outliers: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    loss: str

    @property
    def kept(self) -> np.ndarray:
        """Which held-out samples the loss keeps (weight >= DOWN_WEIGHT), a mask (M,)."""
        return self.weights >= DOWN_WEIGHT

    @property
    def rejected(self) -> np.ndarray:
        """The input indices of the held-out samples the loss rejects."""
        return self.index[~self.kept]

    @property
    def position_rms(self) -> float:
        """The check's figure: position RMS over the kept held-out samples [m] (NaN: none)."""
        return _rms_max(self.position[self.kept])[0]

    def summary(self) -> dict[str, Any]:
        """The raw and the kept figures, and which samples were rejected or flagged."""
        kept = self.kept
        p_rms, p_max = _rms_max(self.position[kept])
        o_rms, o_max = _rms_max(self.orientation[kept])
        return {
            "samples": int(kept.sum()),
            "position_rms": p_rms,
            "position_max": p_max,
            "orientation_rms": o_rms,
            "orientation_max": o_max,
            "rejected": [int(i) for i in self.rejected],
            "outliers": [int(i) for i in self.index[self.outliers]],
        }


def holdout_check(result: Any) -> HoldOut | None:
    """The hold-out check of a :class:`~fpik_pin.calibration.CalibrationResult` (None without).

    The bound is the fit's: :func:`~.robust.outlier_bound` of its fitted samples' residuals
    after the fit (``result.after``); each held-out sample's weight is the loss's there.
    """
    held = result.holdout_after
    if held is None or not len(result.holdout_index):
        return None
    sigmas = (result.measure, result.sigma_position, result.sigma_rotation)
    s_fit = squared_residuals(result.after, *sigmas)
    s_held = squared_residuals(held, *sigmas)
    rows = 6 if result.measure == "pose" else 3
    bound = outlier_bound(s_fit, rows) if len(s_fit) else CHI2_999[rows]
    return HoldOut(
        index=np.asarray(result.holdout_index, dtype=int),
        weights=weight(result.loss, s_held / bound),
        outliers=s_held > bound,
        position=np.asarray(held.position, dtype=float),
        orientation=np.asarray(held.orientation, dtype=float),
        loss=result.loss,
    )


__all__ = ["HoldOut", "holdout_check", "squared_residuals"]
