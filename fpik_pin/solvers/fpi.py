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
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from fpik_pin.kernels import fpi as kernel
from fpik_pin.robot import Robot
from fpik_pin.rotations import AORTB_RULES, PlaneRotation, abstract_rotation
from fpik_pin.solvers.base import CompiledStep, Solver, StepResult, step_arrays
from fpik_pin.solvers.params import Choice, Real

CounterRotation = Literal["joint", "task", "off"]
COUNTER_ROTATIONS: tuple[str, ...] = ("joint", "task", "off")
Limiter = Literal["step", "position", "off"]
LIMITERS: tuple[str, ...] = ("step", "position", "off")

#: With ``R_a="auto"`` the radius is this many times the largest vector norm seen (and at
#: least the paper's 100), so every augmented vector keeps the common norm R_a.
AUTO_RADIUS_MARGIN = kernel.AUTO_RADIUS_MARGIN
PAPER_R_A = kernel.AUTO_RADIUS_FLOOR
#: ``lambda_a="auto"``: λ_a = AUTO_LAMBDA_GAIN / λ_max(W½ J̆ᵀ F J̆ W½) at q0. The FPI's
#: correction is about λ_a W J̆ᵀ F (x^N - f) (a gradient step), so this fixes the fraction of
#: the error removed per iteration along the stiffest direction, whatever the arm's size
#: (J̆ᵀJ̆ grows with its square); below 2 the step is stable. Not the paper's (5e-4).
AUTO_LAMBDA_GAIN = 1.0


def auto_lambda_a(J: np.ndarray, F: np.ndarray, W: np.ndarray) -> float:
    """The ``lambda_a="auto"`` rule (see :data:`AUTO_LAMBDA_GAIN`) for the Jacobian J (12, n)."""
    sw = np.sqrt(W)
    A = (sw[:, None] * (J.T * F) @ J) * sw[None, :]
    top = float(np.linalg.eigvalsh(A).max()) if A.size else 0.0
    if not np.isfinite(top) or top <= 0:
        return 5e-4  # a Jacobian of zeros at q0: nothing to scale by, the paper's value
    return AUTO_LAMBDA_GAIN / top


#: Smallest accepted R_a: below it the listing's arithmetic under- and overflows.
MIN_R_A = 1e-9


class AbstractRadiusWarning(UserWarning):
    """A vector of the abstract rotation was longer than R_a (the listing's abs() case)."""


class FPISolver(Solver):
    """Fixed point iteration with abstract rotations (the paper's AdaptiveDeform).

    The defaults are the paper's. ``R_a="auto"`` takes a radius from the norms seen (see
    :data:`AUTO_RADIUS_MARGIN`). ``counter_rotation``: where N lives: ``"joint"`` (n-dim,
    between W and J̆ᵀ as in eq. 3.16: it turns the observed response J̆ᵀ F Δf onto the previous
    step Δq), ``"task"`` (12-dim: it turns the measured Δf onto the model's J̆ Δq and acts on the
    poses before projection) or ``"off"``. ``limiter``: ``"step"`` bounds the correction
    q_new - q, as the listing's comment says; ``"position"`` (the listing's code) bounds q
    itself, then q_pp_max is a joint range. ``aortb``: ``"orthogonal"`` is the true part of A
    orthogonal to B, ``"listing"`` the listing's formula as printed.
    """

    name: ClassVar[str] = "fpi"
    #: The kernel's state array (the previous q and reading N is turned by, the largest norm
    #: seen) and the overflow count.
    run_state: ClassVar[tuple[str, ...]] = ("_st", "overflows")

    R_a = Real(
        PAPER_R_A,
        "abstract radius",
        unit="unit of J̆ᵀ F x",
        ge=MIN_R_A,
        words=("auto",),
        metavar="R",
    )
    lambda_a = Real(
        5e-4,
        "fraction of the abstract angle applied per iteration ('auto': from the nominal "
        "Jacobian at q0, invariant to the arm's size; see AUTO_LAMBDA_GAIN)",
        gt=0,
        words=("auto",),
    )
    counter_rotation = Choice("joint", "where the counter-rotation N acts", COUNTER_ROTATIONS)
    q_pp_max = Real(0.1, "bound of the tanh limiter", unit="rad or m", gt=0)
    limiter = Choice("step", "what the tanh limiter bounds", LIMITERS)
    eps_a = Real(1e-12, "the listing's epsa regularizer of e_a", unit="unit of J̆ᵀ F x", ge=0)
    aortb = Choice("orthogonal", "the A-orthogonal-to-B rule", AORTB_RULES)

    @property
    def lambda_a_used(self) -> float:
        """The λ_a of the current run: ``lambda_a``, or the ``"auto"`` rule's value at reset."""
        return getattr(self, "_lambda_a_used", 5e-4 if self.lambda_a == "auto" else self.lambda_a)

    def _reset_state(self, robot: Robot, q0: np.ndarray) -> None:
        n = robot.nq
        if self.lambda_a == "auto":
            self._lambda_a_used = auto_lambda_a(robot.jacobian12(q0), self.F, self.W)
        self._par = kernel.pack_params(
            counter_rotation=self.counter_rotation,
            limiter=self.limiter,
            aortb=self.aortb,
            R_a=None if self.R_a == "auto" else float(self.R_a),
            lambda_a=self.lambda_a_used,
            eps_a=self.eps_a,
            q_pp_max=self.q_pp_max,
            F=self.F,
            W=self.W,
        )
        # [has_prev, norm_seen, q_prev, f_prev, scratch]: the kernel's state, updated in place.
        self._st = np.zeros(kernel.state_size(n))
        self._diag = np.zeros(len(kernel.DIAG_KEYS))
        self._workspace = kernel.workspace(n)
        self._warned = False
        self.overflows = 0

    @property
    def state(self) -> FPIState:
        """The iteration state (a copy): the previous q and measurement, the largest norm."""
        st, n = self._st, self.nq
        if st[0] == 0.0:
            return FPIState(norm_seen=float(st[1]))
        return FPIState(st[2 : 2 + n].copy(), st[2 + n : 14 + n].copy(), float(st[1]))

    @state.setter
    def state(self, value: FPIState) -> None:
        st, n = self._st, self.nq
        st[0] = 0.0 if value.q_prev is None else 1.0
        st[1] = value.norm_seen
        if value.q_prev is not None:
            st[2 : 2 + n] = value.q_prev
            st[2 + n : 14 + n] = value.f_prev

    def compiled_step(self) -> CompiledStep | None:
        """The kernel of :mod:`fpik_pin.kernels.fpi` on this run's constants and state."""
        if type(self).step is not FPISolver.step:  # a subclass with its own arithmetic
            return None
        return CompiledStep(
            kernel.core, self._par, self._st, kernel.DIAG_KEYS, self._finish_compiled
        )

    def _finish_compiled(self, diagnostics: dict[str, np.ndarray]) -> None:
        overflow = diagnostics["overflow"] != 0.0
        if overflow.any():
            radius = float(diagnostics["radius"][int(np.argmax(overflow))])
            self._note_overflows(int(overflow.sum()), radius, stacklevel=4)

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """One FPI iteration; see :meth:`Solver.step`.

        The arithmetic is the compiled :func:`fpik_pin.kernels.fpi.step` on Pinocchio's data:
        one kinematics pass of the nominal model, no pose Jacobian formed. Its readable twin
        is :func:`reference_step`.
        """
        q, measured, target = step_arrays(q, measured, target, self.nq)
        J, Rj, pj, offset = robot.world_jacobians(q)
        q_new = np.empty(q.size)
        diag = self._diag
        kernel.step(
            q, measured, target, J, Rj, pj, offset, self._par, self._st, q_new, diag,
            self._workspace,
        )  # fmt: skip
        if diag[3] != 0.0:
            self._note_overflows(1, float(diag[2]), stacklevel=2)
        return StepResult(q_new, dict(zip(kernel.DIAG_KEYS, diag.tolist(), strict=True)))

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


@dataclass
class FPIState:
    """What an FPI iteration carries to the next one.

    Attributes:
        q_prev: The previous iteration's q (None before the first step).
        f_prev: The previous iteration's measured pose12.
        norm_seen: The largest norm seen (the ``R_a="auto"`` radius grows with it).
    """

    q_prev: np.ndarray | None = None
    f_prev: np.ndarray | None = None
    norm_seen: float = 0.0

    run_state: ClassVar[tuple[str, ...]] = ("q_prev", "f_prev", "norm_seen")


def reference_step(
    solver: FPISolver,
    J: np.ndarray,
    q: np.ndarray,
    measured: np.ndarray,
    target: np.ndarray,
    state: FPIState,
) -> tuple[np.ndarray, dict[str, float], FPIState]:
    """One FPI iteration written out plainly: the readable twin of the compiled kernel.

    Built from :class:`~fpik_pin.rotations.PlaneRotation` (N, eq. 2.9-2.11) and
    :func:`~fpik_pin.rotations.abstract_rotation` (the listing), with the 12×n pose Jacobian.

    Args:
        solver: The parameters (R_a, λ_a, F, W, counter_rotation, limiter, ...); after reset.
        J: The nominal pose Jacobian J̆(q), shape (12, n).
        q: Current joint position, shape (n,).
        measured: The measured pose f(q), pose12 (12,).
        target: The target pose x^N, pose12 (12,).
        state: The previous iteration's (see :class:`FPIState`).

    Returns:
        The proposed next q (not yet judged or clamped by the driver), the diagnostics
        ``n_angle``, ``abstract_angle``, ``radius``, ``overflow``, and the next state.
    """
    F, W, cr = solver.F, solver.W, solver.counter_rotation
    N = None
    if cr != "off" and state.q_prev is not None:
        dq, df = q - state.q_prev, measured - state.f_prev
        if cr == "joint":  # turns the observed response J̆ᵀ F Δf onto the step Δq
            N = PlaneRotation.between((J.T * F) @ df, dq)
        else:  # turns the measured Δf onto the model's J̆ Δq
            N = PlaneRotation.between(df, J @ dq)

    def project(pose: np.ndarray) -> np.ndarray:  # W N J̆ᵀ F pose, or W J̆ᵀ F N pose
        if N is not None and cr == "task":
            pose = N.apply(pose)
        v = (J.T * F) @ pose
        if N is not None and cr == "joint":
            v = N.apply(v)
        return W * v

    realized, desired = project(measured), project(target)
    norm_seen = state.norm_seen
    if solver.R_a == "auto":
        norm_seen = max(norm_seen, *(math.sqrt(float(v @ v)) for v in (realized, desired, q)))
        radius = max(PAPER_R_A, AUTO_RADIUS_MARGIN * norm_seen)
    else:
        radius = float(solver.R_a)
    rot = abstract_rotation(
        realized, q, desired, radius, solver.lambda_a_used, solver.eps_a, aortb=solver.aortb
    )
    m = solver.q_pp_max
    if solver.limiter == "step":  # the listing's tanh, on the correction
        proposal = q + m * np.tanh((rot.deformed - q) / m)
    elif solver.limiter == "position":  # the listing's tanh as printed, on q itself
        proposal = m * np.tanh(rot.deformed / m)
    else:
        proposal = rot.deformed
    info = {
        "n_angle": 0.0 if N is None else N.angle,
        "abstract_angle": rot.angle,
        "radius": radius,
        "overflow": float(rot.overflow),
    }
    return proposal, info, FPIState(q.copy(), np.array(measured, dtype=float), norm_seen)


class ReferenceFPISolver(FPISolver):
    """:class:`FPISolver` computed by :func:`reference_step` (numpy, no kernel).

    For tests and benchmarks: the same parameters and numbers (to rounding) as the compiled
    solver, in readable form. Not in the registry.
    """

    name: ClassVar[str] = "fpi-reference"
    run_state: ClassVar[tuple[str, ...]] = ("_ref_state", "overflows")

    def _reset_state(self, robot: Robot, q0: np.ndarray) -> None:
        super()._reset_state(robot, q0)
        self._ref_state = FPIState()

    @property
    def state(self) -> FPIState:
        """See :attr:`FPISolver.state`."""
        return self._ref_state

    @state.setter
    def state(self, value: FPIState) -> None:
        self._ref_state = value

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """One FPI iteration by :func:`reference_step`; see :meth:`Solver.step`."""
        proposal, info, self._ref_state = reference_step(
            self, robot.jacobian12(q), q, measured, target, self._ref_state
        )
        if info["overflow"]:
            self._note_overflows(1, info["radius"], stacklevel=2)
        return StepResult(proposal, info)


__all__ = [
    "AUTO_LAMBDA_GAIN",
    "COUNTER_ROTATIONS",
    "LIMITERS",
    "AbstractRadiusWarning",
    "FPISolver",
    "FPIState",
    "ReferenceFPISolver",
    "auto_lambda_a",
    "reference_step",
]
