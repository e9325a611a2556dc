"""An inversion-free improvement of the FPI: Krylov (CGLS) steps on the nominal model.

Not the paper's method. The fixed point is the same as eq. (3.16) with N = I (the measured
error satisfies J̆ᵀ F (x^N - f(q)) = 0), but each iteration's correction is built from
``sweeps`` conjugate-gradient sweeps on the nominal linear model
``min_y |F½ (x^N - f(q)) - F½ J̆ W½ y|²`` (:func:`fpik_pin.solvers.cgls.cgls`, the secant's
CGLS, without its noise floor, trust radius or shift): products with J̆ and J̆ᵀ only, no matrix
inverse and no factorization. With ``sweeps`` ≥ the task rank (6) the step equals the weighted
pseudoinverse step in exact arithmetic; fewer sweeps give a cheaper, more cautious step.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from fpik_pin.kernels import fpi_krylov as kernel
from fpik_pin.kernels import task
from fpik_pin.robot import Robot
from fpik_pin.solvers.base import CompiledStep, Solver, StepResult
from fpik_pin.solvers.cgls import CGLS_ATOL, CGLS_RTOL, cgls
from fpik_pin.solvers.params import Integer, Real

#: No sweep once |F½ (x^N - f(q))|² is below this: a residual at the rounding of a pose is not
#: chased (the steady state of a reachable target costs no sweep).
CGLS_FLOOR = 1e-30


class KrylovFPISolver(Solver):
    """Fixed point iteration of eq. (3.16) with a matrix-free conjugate-gradient step.

    ``sweeps`` defaults to the task rank (6).
    """

    name: ClassVar[str] = "fpi-krylov"

    sweeps = Integer(6, "CGLS sweeps per iteration (per measurement)", ge=1)
    gain = Real(1.0, "fraction of the step taken", gt=0)

    def compiled_step(self) -> CompiledStep | None:
        """The twin of :meth:`step` (:mod:`fpik_pin.kernels.fpi_krylov`)."""
        if type(self).step is not KrylovFPISolver.step or self.nq is None:
            return None
        return CompiledStep(
            kernel.core,
            task.pack(
                [self.gain, float(self.sweeps), CGLS_RTOL, CGLS_ATOL, CGLS_FLOOR], self.F, self.W
            ),
            np.zeros(kernel.state_size(self.nq)),
            kernel.DIAG_KEYS,
        )

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step` (the readable reference of the compiled twin)."""
        Jh, sf, sw = self._scaled_jacobian(robot.jacobian12(q))
        y, used = cgls(Jh, sf * (target - measured), self.sweeps, CGLS_FLOOR)
        return StepResult(q + self.gain * sw * y, {"sweeps": float(used)})
