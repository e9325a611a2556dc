"""The Moore-Penrose pseudoinverse step (eq. 2.3) with measured-pose feedback."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from fpik_pin.robot import Robot
from fpik_pin.solvers.base import Solver, StepResult, WeightSpec, check_positive


class PseudoinverseSolver(Solver):
    """``q ← q + gain · W½ (F½ J̆ W½)⁺ F½ (x^N - f(q))``: eq. (2.3) applied to the pose error.

    With F = W = I this is J̆⁺ (x^N - f(q)), the weighted least-squares step otherwise. The
    pseudoinverse is taken by SVD with relative cutoff ``rcond`` (J12 always has rank ≤ 6, so
    (J̆ J̆ᵀ)⁻¹ of eq. 2.3 never exists literally; its least-squares meaning is used).

    Args:
        gain: Fraction of the Newton step taken, > 0. Default 1.
        rcond: Singular values below ``rcond · σ_max`` count as zero. Default 1e-12.
        F: Task weights, see :class:`~fpik_pin.solvers.base.Solver`.
        W: Joint weights.
    """

    name: ClassVar[str] = "pinv"

    def __init__(
        self, gain: float = 1.0, rcond: float = 1e-12, F: WeightSpec = None, W: WeightSpec = None
    ):
        super().__init__(F=F, W=W)
        self.gain = check_positive("gain", gain)
        self.rcond = check_positive("rcond", rcond)

    def params(self) -> dict[str, Any]:
        """See :meth:`Solver.params`."""
        return {**super().params(), "gain": self.gain, "rcond": self.rcond}

    def direction(self, J: np.ndarray, error: np.ndarray) -> np.ndarray:
        """The weighted least-squares correction for a pose error, shape (nq,)."""
        Jh, sf, sw = self._scaled_jacobian(J)
        return sw * (np.linalg.pinv(Jh, rcond=self.rcond) @ (sf * error))

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step`."""
        J = robot.jacobian12(q)
        return StepResult(q + self.gain * self.direction(J, target - measured))
