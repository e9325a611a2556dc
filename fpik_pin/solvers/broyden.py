"""An adaptive rival: a Jacobian estimate learned from observed steps (Broyden's update)."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np

from fpik_pin.exceptions import ParameterError
from fpik_pin.robot import Robot
from fpik_pin.solvers.base import Solver, StepResult, WeightSpec, check_choice, check_positive
from fpik_pin.solvers.dls import DampedLeastSquaresSolver

Anchor = Literal["nominal", "none"]
ANCHORS: tuple[str, ...] = ("nominal", "none")

#: Steps shorter than this [rad or m] carry no usable secant information.
MIN_SECANT_STEP = 1e-6


class BroydenSolver(Solver):
    """DLS steps on a Jacobian estimate B corrected by Broyden's rank-1 ("good") update.

    After each step Δq with measured response Δf = f(q) - f(q_prev)::

        B ← B + (Δf - B Δq) Δqᵀ / (Δqᵀ Δq)

    ``anchor="nominal"`` (default) learns only the model's error: B = J̆(q) + D, and the update
    goes to D, so the estimate follows the nominal Jacobian as q moves. ``anchor="none"`` is
    textbook Broyden: B starts at J̆(q0) and is never refreshed from the model.

    Safeguard (not part of textbook Broyden): with noisy readings the secant Δf of a short step
    is mostly noise and the estimate degrades until the iteration diverges. When the measured
    pose error grows by more than ``reset_on_growth`` times in one iteration, the learned
    correction is discarded (B falls back to the nominal J̆) and the update is skipped.

    Args:
        mu: DLS damping of the step on B, ≥ 0. Default 1e-6.
        anchor: See above.
        reset_on_growth: Error-growth factor (> 1) that resets the estimate; None: never.
            Default None (textbook Broyden). 2 keeps S1 under 1e-3 m position noise near the noise
            floor, but it fights large first steps (point IK from far away).
        F: Task weights. W: joint weights.
    """

    name: ClassVar[str] = "broyden"

    def __init__(
        self,
        mu: float = 1e-6,
        anchor: Anchor = "nominal",
        reset_on_growth: float | None = None,
        F: WeightSpec = None,
        W: WeightSpec = None,
    ):
        super().__init__(F=F, W=W)
        self.mu = check_positive("mu", mu, allow_zero=True)
        self.anchor = check_choice("anchor", anchor, ANCHORS)
        if reset_on_growth is not None and not (
            np.isfinite(reset_on_growth) and reset_on_growth > 1
        ):
            raise ParameterError(
                f"reset_on_growth must be a number > 1 or None, got {reset_on_growth}"
            )
        self.reset_on_growth = reset_on_growth
        self._dls = DampedLeastSquaresSolver(mu=self.mu, F=F, W=W)

    def params(self) -> dict[str, Any]:
        """See :meth:`Solver.params`."""
        return {
            **super().params(),
            "mu": self.mu,
            "anchor": self.anchor,
            "reset_on_growth": self.reset_on_growth,
        }

    def _reset_state(self, robot: Robot, q0: np.ndarray) -> None:
        self._dls.reset(robot, q0)
        self._q_prev: np.ndarray | None = None
        self._f_prev: np.ndarray | None = None
        self._B_prev: np.ndarray | None = None
        self._D = np.zeros((12, robot.nq))
        self._B = robot.jacobian12(q0) if self.anchor == "none" else None
        self._error_prev: float | None = None
        self.resets = 0

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step`."""
        error = float(np.linalg.norm(self.F * (target - measured)))
        grew = (
            self.reset_on_growth is not None
            and self._error_prev is not None
            and error > self.reset_on_growth * self._error_prev
        )
        self._error_prev = error
        if grew:
            self.resets += 1
            self._D[:] = 0.0
            if self.anchor == "none":
                self._B = robot.jacobian12(q)
        elif self._q_prev is not None:
            dq = q - self._q_prev
            nn = float(dq @ dq)
            if nn > MIN_SECANT_STEP**2:
                update = np.outer(measured - self._f_prev - self._B_prev @ dq, dq) / nn
                if self.anchor == "nominal":
                    self._D += update
                else:
                    self._B = self._B + update
        B = robot.jacobian12(q) + self._D if self.anchor == "nominal" else self._B
        dq_new, _ = self._dls.direction(B, target - measured)
        self._q_prev = q.copy()
        self._f_prev = np.array(measured, dtype=float, copy=True)
        self._B_prev = B
        return StepResult(
            q + dq_new,
            {
                "reset": float(grew),
                "correction_norm": float(
                    np.linalg.norm(self._D if self.anchor == "nominal" else B - robot.jacobian12(q))
                ),
            },
        )
