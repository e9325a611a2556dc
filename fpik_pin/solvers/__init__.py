"""IK solvers behind one protocol; see :class:`~fpik_pin.solvers.base.Solver`.

The registry :data:`SOLVERS` maps each solver's short name (used by the CLI and the
experiments) to its class.
"""

from __future__ import annotations

from typing import Any

from fpik_pin.exceptions import ParameterError
from fpik_pin.solvers.base import Solver, StepResult
from fpik_pin.solvers.broyden import BroydenSolver
from fpik_pin.solvers.dls import DampedLeastSquaresSolver
from fpik_pin.solvers.fpi import AbstractRadiusWarning, FPISolver
from fpik_pin.solvers.fpi_krylov import KrylovFPISolver
from fpik_pin.solvers.jt import JacobianTransposeSolver
from fpik_pin.solvers.oracle import OracleSolver
from fpik_pin.solvers.pinv import PseudoinverseSolver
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
        OracleSolver,
    )
}


def make_solver(name: str, **params: Any) -> Solver:
    """A solver by its registry name.

    Raises:
        ParameterError: Unknown name (the message lists the valid ones) or bad parameters.
    """
    if name not in SOLVERS:
        raise ParameterError(f'solver "{name}" unknown; solvers: {", ".join(SOLVERS)}')
    try:
        return SOLVERS[name](**params)
    except TypeError as exc:
        raise ParameterError(f'bad parameters for solver "{name}": {exc}') from exc


__all__ = [
    "SOLVERS",
    "AbstractRadiusWarning",
    "BroydenSolver",
    "DampedLeastSquaresSolver",
    "FPISolver",
    "JacobianTransposeSolver",
    "KrylovFPISolver",
    "OracleSolver",
    "PseudoinverseSolver",
    "Solver",
    "StepResult",
    "TruncatedSVDSolver",
    "make_solver",
]
