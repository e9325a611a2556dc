"""IK solvers behind one protocol; see :class:`~fpik_pin.solvers.base.Solver`.

The registry :data:`SOLVERS` maps each solver's short name (used by the CLI and the
experiments) to its class; :func:`make_solver` builds one by name. Adding a solver is one file
(a :class:`Solver` subclass with its parameters declared) and one line in the registry.
"""

from __future__ import annotations

from typing import Any

from fpik_pin.exceptions import ParameterError
from fpik_pin.plant import ModelPlant
from fpik_pin.robot import Robot
from fpik_pin.solvers.base import Solver, StepResult
from fpik_pin.solvers.broyden import BroydenSolver
from fpik_pin.solvers.dls import DampedLeastSquaresSolver
from fpik_pin.solvers.fpi import AbstractRadiusWarning, FPISolver
from fpik_pin.solvers.fpi_krylov import KrylovFPISolver
from fpik_pin.solvers.jt import JacobianTransposeSolver
from fpik_pin.solvers.oracle import OracleSolver
from fpik_pin.solvers.params import Choice, Flag, Integer, Param, Real, Weights
from fpik_pin.solvers.pinv import PseudoinverseSolver
from fpik_pin.solvers.secant import SecantSolver
from fpik_pin.solvers.svd import TruncatedSVDSolver

SOLVERS: dict[str, type[Solver]] = {
    cls.name: cls
    for cls in (
        FPISolver,
        KrylovFPISolver,
        PseudoinverseSolver,
        DampedLeastSquaresSolver,
        TruncatedSVDSolver,
        JacobianTransposeSolver,
        BroydenSolver,
        SecantSolver,
        OracleSolver,
    )
}


def make_solver(
    name: str, *, plant: object = None, exact: Robot | None = None, **params: Any
) -> Solver:
    """A solver by its registry name: the one factory, for every solver.

    Args:
        name: A key of :data:`SOLVERS`.
        plant: The plant the solver will run on. Only a solver that ``uses_exact_model`` looks
            at it: it takes the model of a :class:`~fpik_pin.plant.ModelPlant` as the exact one.
        exact: The exact model, instead of taking it from ``plant`` (same rule).
        **params: The solver's declared parameters.

    Raises:
        ParameterError: Unknown name (the message lists the valid ones), bad parameters, or a
            solver that uses the exact model without one.
    """
    if name not in SOLVERS:
        raise ParameterError(f'solver "{name}" unknown; solvers: {", ".join(SOLVERS)}')
    cls = SOLVERS[name]
    if not cls.uses_exact_model:
        return cls(**params)
    if exact is None:
        if not isinstance(plant, ModelPlant):
            raise ParameterError(
                f'solver "{name}" uses the exact model and needs a ModelPlant (whose model is '
                f"the exact one) or exact=Robot; got {type(plant).__name__}"
            )
        exact = plant.robot
    return cls(exact, **params)


__all__ = [
    "SOLVERS",
    "AbstractRadiusWarning",
    "BroydenSolver",
    "Choice",
    "DampedLeastSquaresSolver",
    "FPISolver",
    "Flag",
    "Integer",
    "JacobianTransposeSolver",
    "KrylovFPISolver",
    "OracleSolver",
    "Param",
    "PseudoinverseSolver",
    "Real",
    "SecantSolver",
    "Solver",
    "StepResult",
    "TruncatedSVDSolver",
    "Weights",
    "make_solver",
]
