"""The unreachable ideal: the pseudoinverse step with the *exact* model's Jacobian."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from fpik_pin.robot import Robot
from fpik_pin.solvers.base import CompiledStep, Solver, StepResult
from fpik_pin.solvers.params import Real
from fpik_pin.solvers.pinv import PseudoinverseSolver


class OracleSolver(Solver):
    """Pseudoinverse steps with the real arm's Jacobian: a reference no real system has.

    It crosses the sensor boundary on purpose (``uses_exact_model``): it is built with the
    exact model, ``OracleSolver(exact)`` or ``make_solver("oracle", plant=ModelPlant(...))``, and
    ignores the nominal model it is handed. Use it only to show what perfect model knowledge
    would buy.
    """

    name: ClassVar[str] = "oracle"
    uses_exact_model: ClassVar[bool] = True

    gain = Real(1.0, "fraction of the Newton step taken", gt=0)

    def _reset_state(self, robot: Robot, q0: np.ndarray) -> None:
        self._pinv = PseudoinverseSolver(gain=self.gain, F=self.F, W=self._W_spec)
        self._pinv.reset(self.exact, q0)

    def compiled_step(self) -> CompiledStep | None:
        """The pseudoinverse's twin on the exact model's Jacobians (``exact`` set).

        The compiled lane takes it only when the plant is a model plant of ``self.exact``.
        """
        if type(self).step is not OracleSolver.step:
            return None
        compiled = self._pinv.compiled_step()
        if compiled is None:
            return None
        return dataclasses.replace(compiled, exact=self.exact)

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step`; ``robot`` (the nominal model) is not used."""
        return self._pinv.step(self.exact, q, measured, target)
