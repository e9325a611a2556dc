"""Damped least squares, with a fixed or an adaptive damping."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from fpik_pin.kernels import dls as kernel
from fpik_pin.kernels import task
from fpik_pin.robot import Robot
from fpik_pin.solvers.base import CompiledStep, Solver, StepResult
from fpik_pin.solvers.params import Flag, Real

#: Rank of the pose12 Jacobian's row space: 3 rotation + 3 translation directions.
TASK_RANK = 6


class DampedLeastSquaresSolver(Solver):
    """``q ← q + gain · W½ Ĵᵀ (Ĵ Ĵᵀ + μ I)⁻¹ F½ (x^N - f(q))``, Ĵ = F½ J̆ W½ (Section 2).

    Computed as (ĴᵀĴ + μI)⁻¹ Ĵᵀ, the same matrix in n×n form.

    Adaptive damping (``adaptive=True``): the numerical-filtering rule of Maciejewski and
    Klein (1988) in the form given by Chiaverini (1997, IEEE Trans. Robot. Autom. 13(3)):
    μ = (1 - (σ_min/ε)²) μ_max when the smallest task singular value σ_min (the 6th, or the
    nq-th when nq < 6) drops below ε, else 0 (plus the floor ``mu``).

    Error-bounded damping (``error_damping=True``): μ_k = min(μ, |ê|²), ê = F½ (x^N - f(q))
    the weighted pose error (μ as above when ê = 0: the step is 0 whatever μ). Far from the
    target it is the damping above; near it the damping vanishes with the error, so the
    iteration converges as Gauss-Newton's instead of linearly at the rate μ/(σ² + μ) of a
    task direction of singular value σ (the Levenberg-Marquardt rule μ_k = |e_k|² of
    Yamashita and Fukushima (2001) and Fan and Yuan (2005), which converges quadratically
    even where the Jacobian is singular at the solution). What it is for: point IK near
    singular solutions (a wrist whose axes nearly align).
    """

    name: ClassVar[str] = "dls"

    mu = Real(1e-4, "damping μ (a floor when adaptive)", unit="m²", ge=0)
    adaptive = Flag(False, "singular-value-dependent damping")
    sigma_threshold = Real(0.1, "ε of the adaptive rule", unit="m", gt=0)
    mu_max = Real(1e-2, "μ_max of the adaptive rule", unit="m²", gt=0)
    gain = Real(1.0, "fraction of the step taken", gt=0)
    error_damping = Flag(False, "damping at most the squared weighted pose error |ê|²")

    def damping(self, Jh: np.ndarray) -> float:
        """μ for this Jacobian (constant unless adaptive)."""
        if not self.adaptive:
            return self.mu
        sigma = np.linalg.svd(Jh, compute_uv=False)
        smin = float(sigma[min(TASK_RANK, Jh.shape[1]) - 1])
        if smin >= self.sigma_threshold:
            return self.mu
        return self.mu + (1.0 - (smin / self.sigma_threshold) ** 2) * self.mu_max

    def direction(self, J: np.ndarray, error: np.ndarray) -> tuple[np.ndarray, float]:
        """The damped correction for a pose error and the μ used."""
        Jh, sf, sw = self._scaled_jacobian(J)
        mu = self.damping(Jh)
        if self.error_damping:
            e = sf * error
            ee = float(np.sum(e * e))
            if 0.0 < ee < mu:
                # μ may fall to rounding's level, where the n×n system of a redundant arm is
                # singular: the same step from Ĵ's SVD, Σ v σ/(σ² + μ) uᵀê, over the singular
                # values above rounding (numpy's pinv cut; the task has 6 at most).
                U, sigma, Vt = np.linalg.svd(Jh, full_matrices=False)
                keep = sigma > kernel.RCOND * max(Jh.shape) * sigma[0]
                gains = sigma[keep] / (sigma[keep] ** 2 + ee)
                return sw * (Vt[keep].T @ (gains * (U[:, keep].T @ e))), ee
        A = Jh.T @ Jh + mu * np.eye(Jh.shape[1])
        dq = (
            np.linalg.lstsq(A, Jh.T @ (sf * error), rcond=None)[0]
            if mu == 0
            else np.linalg.solve(A, Jh.T @ (sf * error))
        )
        return sw * dq, mu

    def compiled_step(self) -> CompiledStep | None:
        """The twin of :meth:`step` (:mod:`fpik_pin.kernels.dls`).

        For μ > 0 (μ = 0 is a least-squares solve).
        """
        if type(self).step is not DampedLeastSquaresSolver.step or self.nq is None or self.mu == 0:
            return None
        head = [self.gain, self.mu, float(self.adaptive), self.sigma_threshold, self.mu_max,
                float(self.error_damping)]  # fmt: skip
        return CompiledStep(
            kernel.core,
            task.pack(head, self.F, self.W),
            np.zeros(kernel.state_size(self.nq)),
            kernel.DIAG_KEYS,
        )

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step` (the readable reference of the compiled twin)."""
        dq, mu = self.direction(robot.jacobian12(q), target - measured)
        return StepResult(q + self.gain * dq, {"mu": mu})
