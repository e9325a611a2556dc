"""The Moore-Penrose pseudoinverse step (eq. 2.3) with measured-pose feedback."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from fpik_pin.kernels import pinv as kernel
from fpik_pin.kernels import task
from fpik_pin.robot import Robot
from fpik_pin.solvers.base import CompiledStep, Solver, StepResult
from fpik_pin.solvers.params import Real


class PseudoinverseSolver(Solver):
    """``q ← q + gain · W½ (F½ J̆ W½)⁺ F½ (x^N - f(q))``: eq. (2.3) applied to the pose error.

    With F = W = I this is J̆⁺ (x^N - f(q)), the weighted least-squares step otherwise. The
    pseudoinverse is taken by SVD with relative cutoff ``rcond`` (J12 always has rank ≤ 6, so
    (J̆ J̆ᵀ)⁻¹ of eq. 2.3 never exists literally; its least-squares meaning is used).
    """

    name: ClassVar[str] = "pinv"

    gain = Real(1.0, "fraction of the Newton step taken", gt=0)
    rcond = Real(1e-12, "singular values below rcond · σ_max count as zero", gt=0)

    def direction(self, J: np.ndarray, error: np.ndarray) -> np.ndarray:
        """The weighted least-squares correction for a pose error, shape (nq,)."""
        Jh, sf, sw = self._scaled_jacobian(J)
        return sw * (np.linalg.pinv(Jh, rcond=self.rcond) @ (sf * error))

    def compiled_step(self) -> CompiledStep | None:
        """The twin of :meth:`step` (:mod:`fpik_pin.kernels.pinv`)."""
        if type(self).step is not PseudoinverseSolver.step or not _compiles(self.nq, self.rcond):
            return None
        return CompiledStep(
            kernel.core,
            task.pack([self.gain, self.rcond], self.F, self.W),
            np.zeros(kernel.state_size(self.nq)),
            kernel.DIAG_KEYS,
        )

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step` (the readable reference of the compiled twin)."""
        J = robot.jacobian12(q)
        return StepResult(q + self.gain * self.direction(J, target - measured))


def _compiles(nq: int | None, rcond: float) -> bool:
    # An rcond above J̆'s rounding (its structural zero singular values, with six joints or more).
    return nq is not None and rcond >= kernel.MIN_RCOND
