"""Bounds from a chain's link lengths (fpik_pin.robot.reach)."""

from __future__ import annotations

import numpy as np

import fpik_pin as fp
from fpik_pin.robot.reach import lever_arms, reach
from tests.helpers import chain_urdf

#: Rounding in the bounds' checks [m].
BOUND_TOL = 1e-12


def _slider():
    return fp.Robot.from_urdf_string(chain_urdf(
        [("revolute", [0, 0, 0.1], [0, 0, 1]), ("prismatic", [0.2, 0, 0], [1, 0, 0]),
         ("revolute", [0.3, 0, 0], [0, 1, 0]), ("prismatic", [0, 0, 0.1], [0, 0, 1])],
        tool=np.array([0.1, 0.0, 0.05])))  # fmt: skip


def test_lever_arms_bound_the_tool_move(nominal):
    slider = _slider()
    rng = np.random.default_rng(5)
    for robot in (nominal, fp.load_robot("ur5"), slider):
        lever = lever_arms(robot)
        for _ in range(200):
            q0, q1 = robot.random_configuration(rng), robot.random_configuration(rng)
            moved = np.linalg.norm(robot.pose12(q1)[9:] - robot.pose12(q0)[9:])
            assert moved <= np.abs(q1 - q0) @ lever + BOUND_TOL


def test_reach_bounds_the_frame_from_the_first_joint(nominal):
    rng = np.random.default_rng(6)
    for robot in (nominal, fp.load_robot("ur5"), _slider()):
        base = robot.joint_positions(robot.neutral())[0]  # the first joint's origin: fixed
        bound = reach(robot)
        for _ in range(200):
            q = robot.random_configuration(rng)
            assert np.linalg.norm(robot.pose12(q)[9:] - base) <= bound + BOUND_TOL
