"""Helpers shared by test modules: the scenario-1-like run and plants that pick a lane."""

from __future__ import annotations

import numpy as np

#: Scenario-1-like run: q1 moves by this much per grid point [rad] (s resolution 1e-3).
Q1_RATE = 1e-3
GRID_POINTS = 120
#: The paper's S1 start configuration.
Q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])


def scenario1_targets(nominal, points=GRID_POINTS, q0=Q0):
    """Targets of a run that moves only q1 on the nominal model, pose12 rows (points, 12)."""
    qs = np.tile(q0, (points, 1))
    qs[:, 0] += Q1_RATE * np.arange(points)
    return np.array([nominal.pose12(q) for q in qs])


class Sensor:
    """A plant with only ``nq`` and ``measure``: the generic lane, whatever the solver.

    Attributes:
        calls: How many readings were taken.
    """

    def __init__(self, robot):
        self._robot = robot
        self.nq = robot.nq
        self.calls = 0

    def measure(self, q):
        self.calls += 1
        return self._robot.pose12(q)
