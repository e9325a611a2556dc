"""Truncated singular value decomposition (Section 2)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from fpik_pin.kernels import svd as kernel
from fpik_pin.kernels import task
from fpik_pin.robot import Robot
from fpik_pin.solvers.base import CompiledStep, Solver, StepResult
from fpik_pin.solvers.params import Real


class TruncatedSVDSolver(Solver):
    """``q ← q + gain · W½ V diag(1/σ_i, σ_i ≥ threshold; else 0) Uᵀ F½ (x^N - f(q))``.

    The "deformed inverse" of Section 2: reciprocals of singular values below ``threshold``
    (absolute, same unit as J̆: m for position rows) are dropped.
    """

    name: ClassVar[str] = "svd"

    threshold = Real(1e-2, "smallest singular value kept", unit="m", gt=0)
    gain = Real(1.0, "fraction of the step taken", gt=0)

    def compiled_step(self) -> CompiledStep | None:
        """The twin of :meth:`step` (:mod:`fpik_pin.kernels.svd`)."""
        if (
            type(self).step is not TruncatedSVDSolver.step
            or self.nq is None
            or self.threshold < kernel.MIN_THRESHOLD
        ):
            return None
        return CompiledStep(
            kernel.core,
            task.pack([self.gain, self.threshold], self.F, self.W),
            np.zeros(kernel.state_size(self.nq)),
            kernel.DIAG_KEYS,
        )

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step` (the readable reference of the compiled twin)."""
        Jh, sf, sw = self._scaled_jacobian(robot.jacobian12(q))
        U, sigma, Vt = np.linalg.svd(Jh, full_matrices=False)
        keep = sigma >= self.threshold
        coeff = (U[:, keep].T @ (sf * (target - measured))) / sigma[keep]
        dq = sw * (Vt[keep].T @ coeff)
        return StepResult(q + self.gain * dq, {"rank": float(np.count_nonzero(keep))})
