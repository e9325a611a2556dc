"""An inversion-free improvement of the FPI: Krylov (CGLS) steps on the nominal model.

Not the paper's method. The fixed point is the same as eq. (3.16) with N = I (the measured
error satisfies J̆ᵀ F (x^N - f(q)) = 0), but each iteration's correction is built from
``sweeps`` conjugate-gradient sweeps on the nominal linear model
``min_y |F½ (x^N - f(q)) - F½ J̆ W½ y|²``: products with J̆ and J̆ᵀ only, no matrix inverse and no
factorization. With ``sweeps`` ≥ the task rank (6) the step equals the weighted pseudoinverse
step in exact arithmetic; fewer sweeps give a cheaper, more cautious step.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from fpik_pin.kernels import fpi_krylov as kernel
from fpik_pin.kernels import task
from fpik_pin.robot import Robot
from fpik_pin.solvers.base import CompiledStep, Solver, StepResult
from fpik_pin.solvers.params import Integer, Real

#: Stop the sweeps once the normal-equation residual |Ĵᵀ r|² falls below this [m²·...].
CGLS_TOL = 1e-30
#: ... or once |Ĵᵀ r| <= CGLS_ATOL |Ĵ|_F |r| (LSQR's stop on the normal equations): the step
#: has solved the least-squares problem to what rounding allows. CGLS ends there after
#: rank(Ĵ) sweeps in exact arithmetic; a sweep past it runs on rounding and may throw the
#: step anywhere (a 1-joint arm's step toward a target 3.7 km away: 93 rad or past 1e4 rad,
#: by the rounding of the lane).
CGLS_ATOL = 1e-12


def cgls(A: np.ndarray, b: np.ndarray, sweeps: int) -> tuple[np.ndarray, int]:
    """``sweeps`` CGLS iterations for min |A y - b|, from y = 0.

    Returns:
        (y, sweeps actually run).
    """
    y = np.zeros(A.shape[1])
    r = b.copy()
    s = A.T @ r
    p = s.copy()
    gamma = float(s @ s)
    floor = CGLS_ATOL * CGLS_ATOL * float(np.sum(A * A))
    done = 0
    while done < sweeps and gamma >= CGLS_TOL and gamma > floor * float(r @ r):
        Ap = A @ p
        alpha = gamma / float(Ap @ Ap)
        y += alpha * p
        r -= alpha * Ap
        s = A.T @ r
        gamma_new = float(s @ s)
        p = s + (gamma_new / gamma) * p
        gamma = gamma_new
        done += 1
    return y, done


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
            task.pack([self.gain, float(self.sweeps), CGLS_TOL, CGLS_ATOL], self.F, self.W),
            np.zeros(kernel.state_size(self.nq)),
            kernel.DIAG_KEYS,
        )

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step` (the readable reference of the compiled twin)."""
        Jh, sf, sw = self._scaled_jacobian(robot.jacobian12(q))
        y, used = cgls(Jh, sf * (target - measured), self.sweeps)
        return StepResult(q + self.gain * sw * y, {"sweeps": float(used)})
