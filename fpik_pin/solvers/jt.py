"""The Jacobian transpose step (gradient descent on the weighted pose error)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from fpik_pin.kernels import jt as kernel
from fpik_pin.kernels import task
from fpik_pin.robot import Robot
from fpik_pin.solvers.base import CompiledStep, Solver, StepResult
from fpik_pin.solvers.params import Real


class JacobianTransposeSolver(Solver):
    """``q ← q + gain · W J̆ᵀ F (x^N - f(q))``: no inverse, no rotation.

    This is the FPI's first-order step without N and without the abstract rotation, so it
    isolates what those two add. ``gain`` has units 1/m² (position rows dominate).
    """

    name: ClassVar[str] = "jt"

    # The paper's λ_a by default, for a like-for-like comparison with the FPI.
    gain = Real(5e-4, "step gain", unit="1/m²", gt=0)

    def compiled_step(self) -> CompiledStep | None:
        """The twin of :meth:`step` (:mod:`fpik_pin.kernels.jt`)."""
        if type(self).step is not JacobianTransposeSolver.step or self.nq is None:
            return None
        return CompiledStep(
            kernel.core,
            task.pack([self.gain], self.F, self.W),
            np.zeros(kernel.state_size(self.nq)),
            kernel.DIAG_KEYS,
        )

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step` (the readable reference of the compiled twin)."""
        J = robot.jacobian12(q)
        return StepResult(q + self.gain * self.W * ((J.T * self.F) @ (target - measured)))
