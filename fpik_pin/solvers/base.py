"""The solver protocol shared by every IK method, and the weights F and W.

A solver turns (nominal robot, current q, measured pose f(q), target x^N) into the next q.
It sees the nominal model only through ``robot.jacobian12`` / ``robot.pose12`` and the real
arm only through the measured pose the driver hands it: one call of :meth:`Solver.step` is one
iteration and consumes one measurement.

Each solver declares its parameters once, as :mod:`~fpik_pin.solvers.params` class attributes;
this base class derives the constructor's validation, :meth:`Solver.params` and the parameter
list of the class docstring from them.
"""

from __future__ import annotations

import abc
import functools
import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from fpik_pin.exceptions import ConfigurationError, ParameterError, PoseError
from fpik_pin.robot import Robot
from fpik_pin.solvers.params import Param, Weights
from fpik_pin.solvers.run_state import restore as restore_state
from fpik_pin.solvers.run_state import save as save_state

WeightSpec = float | Sequence[float] | np.ndarray | None

#: Constructor arguments that are not parameters (a declaration may not take these names).
_RESERVED = ("exact", "plant")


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
        exact: None: the kernel reads the nominal model's Jacobians. A model: the kernel
            needs that model's Jacobians instead (the oracle's exact arm); the lane then
            takes them from the plant, which must be a model plant of this very robot.
    """

    core: Any
    par: np.ndarray
    state: np.ndarray
    diag_keys: tuple[str, ...]
    finish: Callable[[dict[str, np.ndarray]], None] | None = None
    exact: Any = None


def step_arrays(
    q: Any, measured: Any, target: Any, nq: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A compiled step's arguments as C-ordered float arrays of the sizes its kernel reads.

    The kernels read nq joint values and 12 pose entries without bounds checks.

    Raises:
        PoseError: ``measured`` or ``target`` is not 12 numbers.
        ConfigurationError: ``q`` is not nq numbers.
    """
    q = np.ascontiguousarray(q, dtype=float)
    measured = np.ascontiguousarray(measured, dtype=float)
    target = np.ascontiguousarray(target, dtype=float)
    if q.shape != (nq,):
        raise ConfigurationError(f"q has shape {q.shape}; expected ({nq},)")
    for name, pose in (("measured", measured), ("target", target)):
        if pose.shape != (12,):
            raise PoseError(f"{name} has shape {pose.shape}; a pose12 has shape (12,)")
    return q, measured, target


def _after_reset(step: Callable) -> Callable:
    """``step`` that first checks that :meth:`Solver.reset` prepared the run."""

    @functools.wraps(step)
    def checked(self: Solver, robot: Robot, q: np.ndarray, measured: np.ndarray, target):
        if not self._ready:
            raise ParameterError(
                f"{type(self).__name__}.step called before reset(robot, q0); reset prepares "
                "a run (sizes W to the robot, clears the iteration state)"
            )
        if robot.nq != self.nq:  # the state and a compiled step's workspace are sized by nq
            raise ParameterError(
                f"{type(self).__name__} was reset for nq = {self.nq}; step got a robot with "
                f"nq = {robot.nq} (reset it on this robot first)"
            )
        return step(self, robot, q, measured, target)

    return checked


class Solver(abc.ABC):
    """Base class of every IK solver.

    Parameters are keyword arguments, declared by the class (see "Parameters" below, and
    :mod:`fpik_pin.solvers.params`); each is validated on construction, and a parameter set
    after construction is validated at the next :meth:`reset` and takes effect there. A solver
    with ``uses_exact_model`` takes the real arm's model as its first argument ``exact``;
    :func:`fpik_pin.solvers.make_solver` supplies it from a ``ModelPlant``.

    Raises:
        ParameterError: An unknown or invalid parameter, or a missing / unexpected ``exact``.
    """

    #: Short name used by the registry and the CLI.
    name: ClassVar[str] = "solver"
    #: True for methods that use information the sensor boundary does not give (the oracle):
    #: they are built with the exact model (``exact``), which they may use in ``step``.
    uses_exact_model: ClassVar[bool] = False
    #: The attributes that carry one step's outcome to the next (a learned model, filters,
    #: the previous pair, counters of what the steps did): what :meth:`checkpoint` saves. A
    #: solver whose step depends on nothing but its arguments has none.
    run_state: ClassVar[tuple[str, ...]] = ()

    F = Weights(
        12,
        "task weights, in pose12 order (9 rotation entries, then x, y, z); 0 drops an entry "
        "(0 x 9, then 1, 1, 1: a position-only task)",
        allow_zero=True,
    )
    W = Weights(None, "joint weights (small = the joint moves less)")

    _declared: ClassVar[dict[str, Param]] = {}

    def __init_subclass__(cls, **kwargs: Any):
        super().__init_subclass__(**kwargs)
        declared: dict[str, Param] = {}
        for klass in cls.__mro__:  # most derived first: a subclass may redeclare
            for key, value in vars(klass).items():
                if isinstance(value, Param) and key not in declared:
                    declared[key] = value
        for key in _RESERVED:
            if key in declared:
                raise TypeError(f"{cls.__name__}: {key!r} is reserved, not a parameter name")
        # Own parameters first, the shared weights last (the order of params() and the CLI).
        shared = [k for k in declared if k in vars(Solver)]
        cls._declared = {k: declared[k] for k in [*declared] if k not in shared}
        cls._declared.update({k: declared[k] for k in shared})
        if "step" in vars(cls) and not getattr(cls.step, "__isabstractmethod__", False):
            cls.step = _after_reset(cls.step)
        cls.__doc__ = (inspect.cleandoc(cls.__doc__ or "") + "\n\n" + cls._parameter_doc()).strip()
        first = (
            [inspect.Parameter("exact", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=Robot)]
            if cls.uses_exact_model
            else []
        )
        cls.__signature__ = inspect.Signature(
            [
                *first,
                *(
                    inspect.Parameter(k, inspect.Parameter.KEYWORD_ONLY, default=p.default)
                    for k, p in cls._declared.items()
                ),
            ]
        )

    @classmethod
    def parameters(cls) -> dict[str, Param]:
        """The declared parameters by name: own ones first, then F and W."""
        return dict(cls._declared)

    @classmethod
    def _parameter_doc(cls) -> str:
        lines = ["Parameters:"]
        lines += [f"    {k}: {p.describe()}" for k, p in cls._declared.items()]
        return "\n".join(lines)

    def __init__(self, exact: Robot | None = None, **params: Any):
        cls = type(self)
        unknown = [k for k in params if k not in cls._declared]
        if unknown:
            raise ParameterError(
                f'bad parameters for solver "{cls.name}": it takes no {", ".join(unknown)}; '
                f"its parameters: {', '.join(cls._declared)}"
            )
        if cls.uses_exact_model:
            if not isinstance(exact, Robot):
                raise ParameterError(
                    f'solver "{cls.name}" uses the exact model: give it as exact=Robot, or '
                    f'build it with make_solver("{cls.name}", plant=a ModelPlant); '
                    f"got {type(exact).__name__}"
                )
            self.exact = exact
        elif exact is not None:
            raise ParameterError(
                f'solver "{cls.name}" does not use the exact model (it sees the real arm only '
                f"through measurements); its parameters are keyword arguments: "
                f"{', '.join(cls._declared)}"
            )
        for key, decl in cls._declared.items():
            setattr(self, key, decl.validate(params.get(key, decl.default)))
        # W is sized to the robot at reset; until then it is only the validated spec.
        self._W_spec: np.ndarray | None = self.W
        self.W: np.ndarray | None = None
        # The values as validated: one set since is validated at the next reset.
        self._checked = {key: getattr(self, key) for key in cls._declared}
        self.nq: int | None = None
        self._ready = False
        #: A new object at every reset: who started a run can tell whether it is still theirs.
        self.run_token: object | None = None
        self._checkpoint: tuple | None = None

    def reset(self, robot: Robot, q0: np.ndarray) -> None:
        """Prepares a run on ``robot`` from ``q0``: sizes W and clears the iteration state.

        Raises:
            ParameterError: ``robot`` is not a Robot, or a parameter set after construction
                is invalid (W: for this robot). ConfigurationError: A bad q0.
        """
        self._ready = False
        self._checkpoint = None
        if not isinstance(robot, Robot):
            raise ParameterError(f"robot must be a fpik_pin Robot, got {type(robot).__name__}")
        q0 = robot.check_q(q0)
        self._check_settings()
        self.nq = robot.nq
        self.W = type(self)._declared["W"].sized(self._W_spec, robot.nq)
        self._checked["W"] = self.W
        self._reset_state(robot, np.asarray(q0, dtype=float))
        self.run_token = object()
        self._ready = True

    def _check_settings(self) -> None:
        """Parameters set since they were validated, validated as the constructor does.

        A compiled kernel lays its constants out by the validated sizes (12 entries of F, nq
        of W) and reads them unchecked; a W set after construction is the new spec.

        Raises:
            ParameterError: A parameter set to an invalid value.
        """
        checked = self._checked
        for key, decl in type(self)._declared.items():
            value = getattr(self, key)
            if value is checked[key]:
                continue
            if key == "W":
                if value is not None:
                    self._W_spec = decl.validate(value)
                continue
            value = decl.validate(value)
            setattr(self, key, value)
            checked[key] = value

    def _reset_state(self, robot: Robot, q0: np.ndarray) -> None:  # noqa: B027 (optional hook)
        """Clears solver-specific state; subclasses override."""

    @abc.abstractmethod
    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """One iteration toward ``target`` (after :meth:`reset`).

        Args:
            robot: The nominal model (its Jacobian is all a model-based solver may use).
            q: Current joint position, shape (nq,).
            measured: The measured pose f(q) of the real arm, pose12, shape (12,).
            target: The target pose x^N, pose12, shape (12,).

        Returns:
            The next q and this iteration's diagnostics.

        Raises:
            ParameterError: Called before :meth:`reset`.
        """

    def checkpoint(self) -> None:
        """Saves this run's state (the attributes :attr:`run_state` names) for :meth:`rollback`.

        The online loop calls it before every step (a copy of the state: a few hundred floats
        for the FPI and the secant, nothing for a stateless solver).
        """
        self._checkpoint = (self.run_token, save_state(self, self.run_state))

    def rollback(self) -> None:
        """This run's state as at the last :meth:`checkpoint`, as if no step since was taken.

        A step whose reading was lost is rolled back, so it costs one step and nothing else:
        the next step, from the same pair, is the one a run without it would take.

        Raises:
            ConfigurationError: No checkpoint of this run (none since the last reset).
        """
        saved = self._checkpoint
        if saved is None or saved[0] is not self.run_token:
            raise ConfigurationError(
                f"{type(self).__name__}.rollback without a checkpoint of this run: call "
                "checkpoint() after reset and before the steps to undo"
            )
        restore_state(self, saved[1])

    def compiled_step(self) -> CompiledStep | None:
        """This run's compiled kernel, or None when the solver has none (the generic lane).

        Called after :meth:`reset`. A solver that returns one promises the kernel computes
        what :meth:`step` does, to rounding.
        """
        return None

    def params(self) -> dict[str, Any]:
        """The declared parameters' values, JSON-serializable (W sized once reset).

        ``make_solver(solver.name, **solver.params())`` builds an equal solver (plus the
        exact model for a solver that ``uses_exact_model``).
        """
        out: dict[str, Any] = {}
        for key, decl in type(self)._declared.items():
            value = self._W_spec if key == "W" and self.W is None else getattr(self, key)
            out[key] = decl.to_json(value)
        return out

    def _scaled_jacobian(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Ĵ, sqrt(F), sqrt(W)) with Ĵ = sqrt(F) J sqrt(W): the weighted least-squares form."""
        sf = np.sqrt(self.F)
        sw = np.sqrt(self.W)
        return sf[:, None] * J * sw[None, :], sf, sw


Solver._declared = {"F": Solver.F, "W": Solver.W}

__all__ = ["CompiledStep", "Solver", "StepResult", "WeightSpec", "step_arrays"]
