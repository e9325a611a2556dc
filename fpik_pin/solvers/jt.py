"""The Jacobian transpose step (gradient descent on the weighted pose error)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from fpik_pin.robot import Robot
from fpik_pin.solvers.base import Solver, StepResult, WeightSpec, check_positive


class JacobianTransposeSolver(Solver):
    """``q ← q + gain · W J̆ᵀ F (x^N - f(q))``: no inverse, no rotation.

    This is the FPI's first-order step without N and without the abstract rotation, so it
    isolates what those two add. ``gain`` has units 1/m² (position rows dominate).

    Args:
        gain: Step gain, > 0. Default 5e-4 (the paper's λ_a, for a like-for-like comparison).
        F: Task weights. W: joint weights.
    """

    name: ClassVar[str] = "jt"

    def __init__(self, gain: float = 5e-4, F: WeightSpec = None, W: WeightSpec = None):
        super().__init__(F=F, W=W)
        self.gain = check_positive("gain", gain)

    def params(self) -> dict[str, Any]:
        """See :meth:`Solver.params`."""
        return {**super().params(), "gain": self.gain}

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step`."""
        J = robot.jacobian12(q)
        return StepResult(q + self.gain * self.W * ((J.T * self.F) @ (target - measured)))
