"""The solver protocol shared by every IK method, and the weights F and W.

A solver turns (nominal robot, current q, measured pose f(q), target x^N) into the next q.
It sees the nominal model only through ``robot.jacobian12`` / ``robot.pose12`` and the real
arm only through the measured pose the driver hands it: one call of :meth:`Solver.step` is one
iteration and consumes one measurement.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from fpik_pin.exceptions import ParameterError
from fpik_pin.robot import Robot

WeightSpec = float | Sequence[float] | np.ndarray | None


@dataclass
class StepResult:
    """One iteration's outcome.

    Attributes:
        q: The proposed next joint position, shape (nq,).
        info: Scalar diagnostics of this iteration (e.g. ``n_angle``, ``abstract_angle``).
    """

    q: np.ndarray
    info: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class CompiledStep:
    """A solver's way into the compiled lane (see :mod:`fpik_pin.kernels.common`).

    Attributes:
        core: The numba kernel ``core(W, b, tab, J6w, Rj, pj, k, i)`` of one iteration.
        par: The run's constants, copied into the run's row.
        state: The solver's state and scratch: copied into the row, and the row's copied
            back into this very array when the run ends, so the solver holds its final state.
        diag_keys: Names of the kernel's diagnostics, in order (the driver adds step_norm).
        finish: Called with the run's diagnostics when it ends (e.g. to warn), or None.
    """

    core: Any
    par: np.ndarray
    state: np.ndarray
    diag_keys: tuple[str, ...]
    finish: Callable[[dict[str, np.ndarray]], None] | None = None


def _weights(spec: WeightSpec, size: int | None, name: str) -> np.ndarray | None:
    """Validates diagonal weights in (0, 1]; a scalar fills every entry."""
    if spec is None:
        return None if size is None else np.ones(size)
    arr = np.atleast_1d(np.asarray(spec, dtype=float))
    if arr.ndim != 1:
        raise ParameterError(f"{name} must be a scalar or a 1-D sequence, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0) or np.any(arr > 1):
        raise ParameterError(f"{name} entries must lie in (0, 1], got {arr.tolist()}")
    if size is None:
        return arr
    if arr.size == 1:
        return np.full(size, float(arr[0]))
    if arr.size != size:
        raise ParameterError(f"{name} has {arr.size} entries; expected 1 or {size}")
    return arr


def check_positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    """A finite number > 0 (or ≥ 0), else :class:`ParameterError` naming it."""
    if isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be a number, got {value!r}") from exc
    ok = np.isfinite(v) and (v >= 0 if allow_zero else v > 0)
    if not ok:
        raise ParameterError(
            f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value}"
        )
    return v


def check_choice(name: str, value: str, valid: Sequence[str]) -> str:
    """One of ``valid``, else :class:`ParameterError` listing them."""
    if value not in valid:
        raise ParameterError(f'{name} "{value}" unknown; valid: {", ".join(valid)}')
    return value


class Solver(abc.ABC):
    """Base class of every IK solver.

    Args:
        F: 12 diagonal task weights in (0, 1] (pose12 order: 9 rotation entries, then 3
            position entries), or one scalar for all; default: all 1.
        W: nq diagonal joint weights in (0, 1] (small = the joint moves less), or a scalar;
            default: all 1.
    """

    #: Short name used by the registry and the CLI.
    name: ClassVar[str] = "solver"
    #: True for methods that use information the sensor boundary does not give (the oracle).
    uses_exact_model: ClassVar[bool] = False

    def __init__(self, F: WeightSpec = None, W: WeightSpec = None):
        self.F = _weights(F, 12, "F")
        self._W_spec = _weights(W, None, "W")
        self.W: np.ndarray | None = None
        self.nq: int | None = None

    def reset(self, robot: Robot, q0: np.ndarray) -> None:
        """Prepares a run on ``robot`` from ``q0``: sizes W and clears the iteration state."""
        self.nq = robot.nq
        self.W = _weights(self._W_spec, robot.nq, "W")
        self._reset_state(robot, np.asarray(q0, dtype=float))

    def _reset_state(self, robot: Robot, q0: np.ndarray) -> None:  # noqa: B027 (optional hook)
        """Clears solver-specific state; subclasses override."""

    @abc.abstractmethod
    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """One iteration toward ``target``.

        Args:
            robot: The nominal model (its Jacobian is all a model-based solver may use).
            q: Current joint position, shape (nq,).
            measured: The measured pose f(q) of the real arm, pose12, shape (12,).
            target: The target pose x^N, pose12, shape (12,).

        Returns:
            The next q and this iteration's diagnostics.
        """

    def compiled_step(self) -> CompiledStep | None:
        """This run's compiled kernel, or None when the solver has none (the generic lane).

        Called after :meth:`reset`. A solver that returns one promises the kernel computes
        what :meth:`step` does, to rounding.
        """
        return None

    def params(self) -> dict[str, Any]:
        """The solver's parameters, JSON-serializable, for result metadata."""
        out: dict[str, Any] = {"F": self.F.tolist()}
        W = self.W if self.W is not None else self._W_spec
        out["W"] = None if W is None else np.asarray(W).tolist()
        return out

    def _scaled_jacobian(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Ĵ, sqrt(F), sqrt(W)) with Ĵ = sqrt(F) J sqrt(W): the weighted least-squares form."""
        sf = np.sqrt(self.F)
        sw = np.sqrt(self.W)
        return sf[:, None] * J * sw[None, :], sf, sw


__all__ = ["CompiledStep", "Solver", "StepResult", "check_choice", "check_positive"]
