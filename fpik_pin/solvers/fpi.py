"""The paper's method: fixed point iteration with a counter-rotation and abstract rotations.

Eq. (3.16) is the fixed-point form ``W N(n+1) J̆ᵀ(q) F x^N = W N(n+1) J̆ᵀ(q) F f(q)``; the
iteration is the listing's call

    q ← AdaptiveDeform(realized = W N J̆ᵀ F f(q), deformed = q, desired = W N J̆ᵀ F x^N)

with the nominal Jacobian J̆ only. For vectors much shorter than R_a this is, to first order,
``q ← q + λ_a W N J̆ᵀ F (x^N - f(q))``: a transpose-Jacobian step turned by N and taken by an
n+1-dimensional rotation. No matrix is inverted.

See docs/paper.md for every choice made where the paper is ambiguous.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, ClassVar, Literal

import numpy as np

from fpik_pin import _kernels
from fpik_pin.exceptions import ParameterError
from fpik_pin.robot import Robot
from fpik_pin.rotations import AORTB_RULES, AortBRule, PlaneRotation
from fpik_pin.solvers.base import Solver, StepResult, WeightSpec, check_choice, check_positive

CounterRotation = Literal["joint", "task", "off"]
COUNTER_ROTATIONS: tuple[str, ...] = ("joint", "task", "off")
Limiter = Literal["step", "position", "off"]
LIMITERS: tuple[str, ...] = ("step", "position", "off")

#: With ``R_a="auto"`` the radius is this many times the largest vector norm seen (and at
#: least the paper's 100), so every augmented vector keeps the common norm R_a.
AUTO_RADIUS_MARGIN = _kernels.AUTO_RADIUS_MARGIN
PAPER_R_A = _kernels.AUTO_RADIUS_FLOOR
#: Smallest accepted R_a: below it the listing's arithmetic under- and overflows.
MIN_R_A = 1e-9
#: The tracking driver's divergence bound (same value as :data:`fpik_pin.tracking.DIVERGED_Q`).
DIVERGED_Q = 1e4


class AbstractRadiusWarning(UserWarning):
    """A vector of the abstract rotation was longer than R_a (the listing's abs() case)."""


class FPISolver(Solver):
    """Fixed point iteration with abstract rotations (the paper's AdaptiveDeform).

    Args:
        R_a: Abstract radius, > 0, or ``"auto"`` (a radius from the norms seen; see
            :data:`AUTO_RADIUS_MARGIN`). Paper: 100.
        lambda_a: Fraction of the abstract angle applied, > 0. Paper: 5e-4.
        F: 12 task weights in (0, 1]; see :class:`~fpik_pin.solvers.base.Solver`.
        W: nq joint weights in (0, 1].
        counter_rotation: Where N lives: ``"joint"`` (n-dim, between W and J̆ᵀ as in eq. 3.16:
            it turns the observed response J̆ᵀ F Δf onto the previous step Δq), ``"task"``
            (12-dim: it turns the measured Δf onto the model's J̆ Δq and acts on the poses
            before projection) or ``"off"``.
        q_pp_max: Bound of the listing's tanh limiter, > 0 [rad or m]. Default 0.1.
        limiter: ``"step"`` (default: bounds the correction q_new - q, as the listing's comment
            says), ``"position"`` (the listing's code: bounds q itself, then q_pp_max is a
            joint range) or ``"off"``.
        eps_a: The listing's ``epsa`` regularizer of e_a, ≥ 0. Default 1e-12.
        aortb: ``"orthogonal"`` (default, the true part of A orthogonal to B) or
            ``"listing"`` (the listing's formula as printed).
    """

    name: ClassVar[str] = "fpi"

    def __init__(
        self,
        R_a: float | Literal["auto"] = PAPER_R_A,
        lambda_a: float = 5e-4,
        F: WeightSpec = None,
        W: WeightSpec = None,
        counter_rotation: CounterRotation = "joint",
        q_pp_max: float = 0.1,
        limiter: Limiter = "step",
        eps_a: float = 1e-12,
        aortb: AortBRule = "orthogonal",
    ):
        super().__init__(F=F, W=W)
        if isinstance(R_a, str):
            if R_a != "auto":
                raise ParameterError(f'R_a must be a number > 0 or "auto", got "{R_a}"')
            self.R_a: float | str = "auto"
        else:
            self.R_a = check_positive("R_a", R_a)
            if self.R_a < MIN_R_A:
                raise ParameterError(
                    f"R_a must be >= {MIN_R_A:g} (a radius in the unit of J̆ᵀ F x), got {R_a}"
                )
        self.lambda_a = check_positive("lambda_a", lambda_a)
        self.counter_rotation = check_choice(
            "counter_rotation", counter_rotation, COUNTER_ROTATIONS
        )
        self.q_pp_max = check_positive("q_pp_max", q_pp_max)
        self.limiter = check_choice("limiter", limiter, LIMITERS)
        self.eps_a = check_positive("eps_a", eps_a, allow_zero=True)
        self.aortb = check_choice("aortb", aortb, AORTB_RULES)

    def _reset_state(self, robot: Robot, q0: np.ndarray) -> None:
        n = robot.nq
        self._par = _kernels.pack_params(
            counter_rotation=self.counter_rotation,
            limiter=self.limiter,
            aortb=self.aortb,
            R_a=None if self.R_a == "auto" else float(self.R_a),
            lambda_a=self.lambda_a,
            eps_a=self.eps_a,
            q_pp_max=self.q_pp_max,
            diverged_q=DIVERGED_Q,
            F=self.F,
            W=self.W,
        )
        # [has_prev, norm_seen, q_prev, f_prev, scratch]: the kernel's state, updated in place.
        self._st = np.zeros(_kernels.state_size(n))
        self._diag = np.zeros(len(_kernels.DIAG_KEYS))
        self._workspace = _kernels.step_workspace(n)
        self._warned = False
        self.overflows = 0

    # The iteration state lives in the kernel's array; these views keep the readable pieces.
    @property
    def _q_prev(self) -> np.ndarray | None:
        st = getattr(self, "_st", None)
        return None if st is None or st[0] == 0.0 else st[2 : 2 + self.nq]

    @property
    def _f_prev(self) -> np.ndarray | None:
        st = getattr(self, "_st", None)
        return None if st is None or st[0] == 0.0 else st[2 + self.nq : 14 + self.nq]

    @property
    def _norm_seen(self) -> float:
        st = getattr(self, "_st", None)
        return 0.0 if st is None else float(st[1])

    def params(self) -> dict[str, Any]:
        """See :meth:`Solver.params`."""
        return {
            **super().params(),
            "R_a": self.R_a,
            "lambda_a": self.lambda_a,
            "counter_rotation": self.counter_rotation,
            "q_pp_max": self.q_pp_max,
            "limiter": self.limiter,
            "eps_a": self.eps_a,
            "aortb": self.aortb,
        }

    # -- the pieces, separately testable (the readable form of the kernel's arithmetic) ----
    def counter_rotation_for(
        self, J: np.ndarray, q: np.ndarray, measured: np.ndarray
    ) -> PlaneRotation | None:
        """N(n+1) from the previous step and its measured response (None before one exists)."""
        if self.counter_rotation == "off" or self._q_prev is None:
            return None
        dq = q - self._q_prev
        df = measured - self._f_prev
        if self.counter_rotation == "joint":
            return PlaneRotation.between((J.T * self.F) @ df, dq)
        return PlaneRotation.between(df, J @ dq)

    def projected(self, J: np.ndarray, N: PlaneRotation | None, pose: np.ndarray) -> np.ndarray:
        """W N J̆ᵀ F pose (joint N) or W J̆ᵀ F N pose (task N): an n-vector."""
        if N is not None and self.counter_rotation == "task":
            pose = N.apply(pose)
        v = (J.T * self.F) @ pose
        if N is not None and self.counter_rotation == "joint":
            v = N.apply(v)
        return self.W * v

    def radius(self, *vectors: np.ndarray) -> float:
        """The abstract radius for this iteration."""
        if self.R_a != "auto":
            return float(self.R_a)
        largest = max(math.sqrt(float(v @ v)) for v in vectors)
        return max(PAPER_R_A, AUTO_RADIUS_MARGIN * max(self._norm_seen, largest))

    def limit(self, q: np.ndarray, proposed: np.ndarray) -> np.ndarray:
        """The listing's tanh limiter, in the chosen reading."""
        m = self.q_pp_max
        if self.limiter == "step":
            return q + m * np.tanh((proposed - q) / m)
        if self.limiter == "position":
            return m * np.tanh(proposed / m)
        return proposed

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """One FPI iteration; see :meth:`Solver.step`.

        The arithmetic is :func:`fpik_pin._kernels.fpi_step` (numba when installed) on
        Pinocchio's data: one kinematics pass of the nominal model, no pose Jacobian formed.
        """
        q = np.ascontiguousarray(q, dtype=float)
        measured = np.ascontiguousarray(measured, dtype=float)
        target = np.ascontiguousarray(target, dtype=float)
        J, Rj, pj, offset = robot._world_jacobians(q)
        q_new = np.empty(q.size)
        diag = self._diag
        _kernels.fpi_step(
            q, measured, target, J, Rj, pj, offset, self._par, self._st, q_new, diag,
            workspace=self._workspace,
        )  # fmt: skip
        if diag[3] != 0.0:
            self._note_overflows(1, float(diag[2]), stacklevel=2)
        return StepResult(q_new, dict(zip(_STEP_KEYS, diag[:4].tolist(), strict=True)))

    def _note_overflows(self, count: int, radius: float, *, stacklevel: int = 2) -> None:
        """Counts abstract-radius overflows and warns at the first one of a run."""
        self.overflows += count
        if not self._warned:
            self._warned = True
            warnings.warn(
                f"abstract rotation: a vector is longer than R_a = {radius:g}; the listing's "
                'abs() no longer gives equal norms (consider R_a="auto")',
                AbstractRadiusWarning,
                stacklevel=stacklevel + 1,
            )


#: The diagnostics of one step, in the kernel's order (step_norm is the driver's).
_STEP_KEYS = _kernels.DIAG_KEYS[:4]


__all__ = ["COUNTER_ROTATIONS", "LIMITERS", "AbstractRadiusWarning", "FPISolver"]
