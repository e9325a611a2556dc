"""The unreachable ideal: the pseudoinverse step with the *exact* model's Jacobian."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from fpik_pin.exceptions import ParameterError
from fpik_pin.plant import ModelPlant, Plant
from fpik_pin.robot import Robot
from fpik_pin.solvers.base import Solver, StepResult, WeightSpec, check_positive
from fpik_pin.solvers.pinv import PseudoinverseSolver


class OracleSolver(Solver):
    """Pseudoinverse steps with the real arm's Jacobian: a reference no real system has.

    It crosses the sensor boundary on purpose (``uses_exact_model``): it must be built from a
    :class:`~fpik_pin.plant.ModelPlant` (or given the exact model) and ignores the nominal
    model it is handed. Use it only to show what perfect model knowledge would buy.

    Args:
        exact: The model of the real arm.
        gain: Step fraction, > 0. Default 1.
        F: Task weights. W: joint weights.
    """

    name: ClassVar[str] = "oracle"
    uses_exact_model: ClassVar[bool] = True

    def __init__(self, exact: Robot, gain: float = 1.0, F: WeightSpec = None, W: WeightSpec = None):
        super().__init__(F=F, W=W)
        if not isinstance(exact, Robot):
            raise ParameterError("OracleSolver needs the exact Robot (use OracleSolver.from_plant)")
        self.exact = exact
        self.gain = check_positive("gain", gain)
        self._pinv = PseudoinverseSolver(gain=gain, F=F, W=W)

    @classmethod
    def from_plant(cls, plant: Plant, **kwargs: Any) -> OracleSolver:
        """The oracle of a :class:`~fpik_pin.plant.ModelPlant`'s model.

        Raises:
            ParameterError: ``plant`` is not a ModelPlant (a real arm has no exact model).
        """
        if not isinstance(plant, ModelPlant):
            raise ParameterError(
                f"the oracle needs a ModelPlant (an exact model); got {type(plant).__name__}"
            )
        return cls(plant.robot, **kwargs)

    def _reset_state(self, robot: Robot, q0: np.ndarray) -> None:
        self._pinv.reset(self.exact, q0)

    def params(self) -> dict[str, Any]:
        """See :meth:`Solver.params`."""
        return {**super().params(), "gain": self.gain, "exact": self.exact.source}

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step`; ``robot`` (the nominal model) is not used."""
        return self._pinv.step(self.exact, q, measured, target)
