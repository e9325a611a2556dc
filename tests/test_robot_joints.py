"""The robot's joints as q sees them (robot.joints): q's checks, limits, sampling, continuity."""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.exceptions import ConfigurationError
from tests.helpers import chain_urdf, effort_only_limits
from tests.test_robot import PRISMATIC_CHAIN


@pytest.fixture(scope="module")
def prismatic_robot():
    return fp.Robot.from_urdf_string(chain_urdf(PRISMATIC_CHAIN, tool=[0, 0, 0.1]))


def test_bad_configurations_name_the_expected_size(exact):
    with pytest.raises(ConfigurationError, match=r"expects shape \(8,\)"):
        exact.pose12(np.zeros(7))
    with pytest.raises(ConfigurationError, match="non-finite"):
        exact.jacobian12(np.array([0, 0, np.nan, 0, 0, 0, 0, 0]))


def test_random_configuration_within_limits(rng):
    robot = fp.Robot.from_example_robot_data("panda")
    qs = np.array([robot.random_configuration(rng) for _ in range(200)])
    assert np.all(qs >= robot.lower) and np.all(qs <= robot.upper)
    mid = robot.middle_configuration()
    np.testing.assert_allclose(mid, 0.5 * (robot.lower + robot.upper))


def test_joints_without_a_urdf_range_get_no_limits_and_spread_starts(rng):
    from fpik_pin.calibration import excitation_poses
    from fpik_pin.trajectories import home_configuration

    chain = [("revolute", [0, 0, 0.3], [0, 0, 1]), ("revolute", [0, 0, 0.3], [0, 1, 0]),
             ("prismatic", [0, 0, 0.3], [1, 0, 0])]  # fmt: skip
    arm = fp.Robot.from_urdf_string(effort_only_limits(chain_urdf(chain, tool=[0, 0, 0.1])))
    assert arm.rangeless_joints == ["j1", "j2", "j3"]
    assert np.all(arm.lower == -np.inf) and np.all(arm.upper == np.inf)
    # Drawn in [-pi, pi] as a continuous joint, not all at the [0, 0] "range".
    qs = np.array([arm.random_configuration(rng) for _ in range(50)])
    assert np.all(np.abs(qs) <= np.pi) and np.all(qs.std(axis=0) > 0.5)
    assert np.all(np.abs(home_configuration(arm)) > 0)
    assert np.linalg.matrix_rank(excitation_poses(arm, 6, rng=rng)) == arm.nq
    locked = arm.with_locked_joints({"j3": 0.1})
    assert locked.rangeless_joints == ["j1", "j2"]


def test_has_continuous_is_a_read_only_property(prismatic_robot, exact):
    assert prismatic_robot.has_continuous and not exact.has_continuous
    with pytest.raises(AttributeError):
        exact.has_continuous = True  # type: ignore[misc]


def test_outside_limits_names_the_first_joint_its_unit_and_how_many(prismatic_robot):
    panda = fp.Robot.from_example_robot_data("panda")
    inside = panda.middle_configuration()
    assert panda.outside_limits(inside) is None
    assert panda.outside_limits(panda.upper.copy()) is None  # the limits themselves are in
    q = inside.copy()
    q[3], q[5] = -4.0, 40.0
    where = panda.outside_limits(q)
    assert where.startswith("panda_joint4 = -4 rad is outside its limits [")
    assert where.endswith("rad (2 joints are)")
    q = inside.copy()
    q[0] = 90.0  # degrees given as radians
    assert "(degrees? 90 deg is 1.571 rad)" in panda.outside_limits(q)
    arm = prismatic_robot
    q = arm.middle_configuration()
    q[1] = arm.upper[1] + 0.5  # the prismatic joint, in m
    assert arm.outside_limits(q).startswith(f"{arm.joint_names[1]} = ")
    assert " m is outside its limits [" in arm.outside_limits(q)
    q = arm.middle_configuration()
    q[3] = 1e6  # a continuous joint has no limits
    assert arm.outside_limits(q) is None
