"""Truncated singular value decomposition (Section 2)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from fpik_pin.robot import Robot
from fpik_pin.solvers.base import Solver, StepResult
from fpik_pin.solvers.params import Real


class TruncatedSVDSolver(Solver):
    """``q ← q + gain · W½ V diag(1/σ_i, σ_i ≥ threshold; else 0) Uᵀ F½ (x^N - f(q))``.

    The "deformed inverse" of Section 2: reciprocals of singular values below ``threshold``
    (absolute, same unit as J̆: m for position rows) are dropped.
    """

    name: ClassVar[str] = "svd"

    threshold = Real(1e-2, "smallest singular value kept", unit="m", gt=0)
    gain = Real(1.0, "fraction of the step taken", gt=0)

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
