"""Truncated singular value decomposition (Section 2)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from fpik_pin.robot import Robot
from fpik_pin.solvers.base import Solver, StepResult, WeightSpec, check_positive


class TruncatedSVDSolver(Solver):
    """``q ← q + gain · W½ V diag(1/σ_i, σ_i ≥ threshold; else 0) Uᵀ F½ (x^N - f(q))``.

    The "deformed inverse" of Section 2: reciprocals of singular values below ``threshold``
    (absolute, same unit as J̆: m for position rows) are dropped.

    Args:
        threshold: Smallest singular value kept, > 0. Default 1e-2.
        gain: Step fraction, > 0. Default 1.
        F: Task weights. W: joint weights.
    """

    name: ClassVar[str] = "svd"

    def __init__(
        self, threshold: float = 1e-2, gain: float = 1.0, F: WeightSpec = None, W: WeightSpec = None
    ):
        super().__init__(F=F, W=W)
        self.threshold = check_positive("threshold", threshold)
        self.gain = check_positive("gain", gain)

    def params(self) -> dict[str, Any]:
        """See :meth:`Solver.params`."""
        return {**super().params(), "threshold": self.threshold, "gain": self.gain}

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step`."""
        Jh, sf, sw = self._scaled_jacobian(robot.jacobian12(q))
        U, sigma, Vt = np.linalg.svd(Jh, full_matrices=False)
        keep = sigma >= self.threshold
        coeff = (U[:, keep].T @ (sf * (target - measured))) / sigma[keep]
        dq = sw * (Vt[keep].T @ coeff)
        return StepResult(q + self.gain * dq, {"rank": float(np.count_nonzero(keep))})
