"""An adaptive rival: a Jacobian estimate learned from observed steps (Broyden's update)."""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np

from fpik_pin.kernels import broyden as kernel
from fpik_pin.kernels import task
from fpik_pin.robot import Robot
from fpik_pin.solvers.base import CompiledStep, Solver, StepResult
from fpik_pin.solvers.dls import DampedLeastSquaresSolver
from fpik_pin.solvers.params import Choice, Real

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

    ``reset_on_growth`` defaults to None (textbook Broyden). 2 keeps S1 under 1e-3 m position
    noise near the noise floor, but it fights large first steps (point IK from far away).
    """

    name: ClassVar[str] = "broyden"
    #: What :meth:`step` carries on (the compiled lane's ``_compiled_state`` is not read here).
    run_state: ClassVar[tuple[str, ...]] = (
        "_q_prev", "_f_prev", "_B_prev", "_D", "_B", "_error_prev", "resets",
    )  # fmt: skip

    mu = Real(1e-6, "DLS damping of the step on the estimate B", unit="m²", ge=0)
    anchor = Choice("nominal", "what the estimate is anchored to", ANCHORS)
    reset_on_growth = Real(
        None, "error-growth factor that resets the estimate (None: never)", gt=1, optional=True
    )

    def _reset_state(self, robot: Robot, q0: np.ndarray) -> None:
        self._dls = DampedLeastSquaresSolver(mu=self.mu, F=self.F, W=self._W_spec)
        self._dls.reset(robot, q0)
        self._q_prev: np.ndarray | None = None
        self._f_prev: np.ndarray | None = None
        self._B_prev: np.ndarray | None = None
        self._D = np.zeros((12, robot.nq))
        self._B = robot.jacobian12(q0) if self.anchor == "none" else None
        self._error_prev: float | None = None
        self.resets = 0
        self._compiled_state = np.zeros(kernel.state_size(robot.nq))

    def compiled_step(self) -> CompiledStep | None:
        """The twin of :meth:`step` (:mod:`fpik_pin.kernels.broyden`); for μ > 0.

        Its state (estimate, previous step) lives in the kernel's row; when the run ends it
        is copied back into the attributes :meth:`step` reads (so a run continued with
        ``step`` goes on from there) and ``resets`` is counted from the run's diagnostics.
        """
        if type(self).step is not BroydenSolver.step or self.nq is None or self.mu == 0:
            return None
        head = [
            self.mu,
            float(self.anchor == "none"),
            -1.0 if self.reset_on_growth is None else float(self.reset_on_growth),
            MIN_SECANT_STEP,
        ]
        return CompiledStep(
            kernel.core,
            task.pack(head, self.F, self.W),
            self._compiled_state,
            kernel.DIAG_KEYS,
            self._after_compiled_run,
        )

    def _after_compiled_run(self, diagnostics: dict[str, np.ndarray]) -> None:
        """The kernel's final state (``_compiled_state``) into the reference's attributes."""
        self.resets += int(np.count_nonzero(diagnostics["reset"]))
        st, n = self._compiled_state, self.nq
        view = kernel.state_views(st, n)
        if view.has_error:
            self._error_prev = float(view.error_prev)
        if view.has_prev:
            self._q_prev = view.q_prev.copy()
            self._f_prev = view.f_prev.copy()
            self._B_prev = view.B_prev.copy()
        if self.anchor == "nominal":
            self._D = view.estimate.copy()
        elif view.has_estimate:
            self._B = view.estimate.copy()

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step` (the readable reference of the compiled twin)."""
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
