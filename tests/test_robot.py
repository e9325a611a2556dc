"""The Pinocchio-backed robot model: loading, frames, FK and Jacobians."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import fpik_pin as fp
from fpik_pin.catalog import EXAMPLE_ARMS
from fpik_pin.exceptions import (
    FrameNotFoundError,
)
from tests.helpers import FD_TOL, chain_urdf, finite_difference_jacobian

PRISMATIC_CHAIN = [
    ("revolute", [0, 0, 0.3], [0, 0, 1]),
    ("prismatic", [0.2, 0, 0], [1, 0.2, 0]),
    ("revolute", [0, 0.1, 0.4], [0, 1, 0]),
    ("continuous", [0.1, 0, 0.2], [1, 1, 0]),
]


@pytest.fixture(scope="module")
def prismatic_robot():
    return fp.Robot.from_urdf_string(chain_urdf(PRISMATIC_CHAIN, tool=[0, 0, 0.1]))


def _check_jacobian(robot, rng, samples=5):
    for _ in range(samples):
        q = robot.random_configuration(rng)
        J = robot.jacobian12(q)
        assert J.shape == (12, robot.nq)
        np.testing.assert_allclose(J, finite_difference_jacobian(robot, q), atol=FD_TOL, rtol=0)


def _check_hot_path(robot, rng, samples=3):
    """world_jacobians: data.J and the parent joint's placement, which with the frame's
    offset give the frame's pose (the FPI kernel composes them)."""
    for _ in range(samples):
        q = robot.random_configuration(rng)
        J, Rj, pj, offset = robot.world_jacobians(q)
        frame = pin.SE3(Rj.copy(), pj.copy()) * fp.pose.to_se3(offset)
        x = robot.pose12(q)
        np.testing.assert_allclose(fp.pose.from_se3(frame), x, rtol=0, atol=1e-12)
        J6 = robot.jacobian6(q)
        np.testing.assert_allclose(J[3:], J6[3:], rtol=0, atol=1e-12)  # angular rows
        np.testing.assert_allclose(
            J[:3] - np.cross(x[9:], J[3:], axis=0), J6[:3], rtol=0, atol=1e-12
        )  # linear rows, shifted from the world origin to the frame


@pytest.mark.parametrize("variant", ["nominal", "exact"])
def test_paper_arm_jacobian_matches_finite_differences(variant, rng):
    _check_jacobian(fp.paper_arm(variant), rng, samples=10)
    _check_hot_path(fp.paper_arm(variant), rng)


@pytest.mark.parametrize("name", sorted(EXAMPLE_ARMS))
def test_example_robot_data_arms_load_with_correct_jacobians(name, rng):
    robot = fp.Robot.from_example_robot_data(name)
    assert robot.frame == EXAMPLE_ARMS[name].frame
    assert robot.nq >= 5
    assert "finger" not in robot.frame
    _check_jacobian(robot, rng, samples=2)
    assert robot.has_continuous == ("continuous" in robot.joint_types)
    if not robot.has_continuous:
        _check_hot_path(robot, rng)


def test_prismatic_and_continuous_chain(prismatic_robot, rng):
    assert prismatic_robot.joint_types == ["revolute", "prismatic", "revolute", "continuous"]
    assert prismatic_robot.nq == 4  # the continuous joint is one angle
    assert prismatic_robot.frame == "tool"
    assert prismatic_robot.frame_was_default
    assert np.isinf(prismatic_robot.upper[3])
    _check_jacobian(prismatic_robot, rng, samples=10)
    q = prismatic_robot.random_configuration(rng)
    np.testing.assert_allclose(
        prismatic_robot.pose12(q),
        prismatic_robot.pose12(q + np.array([0, 0, 0, 2 * np.pi])),
        atol=1e-12,
    )


def test_pose12_layout_is_rowmajor_rotation_then_position(exact, rng):
    q = exact.random_configuration(rng)
    placement = exact.placement(q)
    x = exact.pose12(q)
    np.testing.assert_array_equal(x[:9], placement.rotation.reshape(9))
    np.testing.assert_array_equal(x[9:], placement.translation)
    x2, _ = exact.pose12_and_jacobian12(q)
    np.testing.assert_allclose(x2, x, atol=1e-14)


def test_jacobian6_is_pinocchio_local_world_aligned(exact, rng):
    q = exact.random_configuration(rng)
    J6 = exact.jacobian6(q)
    J12 = exact.jacobian12(q)
    np.testing.assert_allclose(J6[:3], J12[9:], atol=1e-14)


def test_frame_override_and_unknown_frame_lists_valid_names():
    robot = fp.Robot.from_example_robot_data("panda", frame="panda_link8")
    assert robot.frame == "panda_link8"
    with pytest.raises(FrameNotFoundError, match=r'Frame "tol" not found; frames: .*tool'):
        fp.paper_arm("nominal").__class__.from_urdf_string(
            fp.paper_arms.arm_urdf_string("nominal"), frame="tol"
        )


def test_a_one_joint_arm_steps_every_solver_in_the_generic_lane():
    arm = fp.Robot.from_urdf_string(
        chain_urdf([("revolute", [0, 0, 0.3], [0, 0, 1])], tool=[0.2, 0, 0.1])
    )
    J, *_ = arm.world_jacobians(np.array([0.3]))
    assert J.shape == (6, 1)
    plant = fp.ModelPlant(arm)
    target = arm.pose12(np.array([0.5]))
    for name in fp.SOLVERS:  # the Tracker's path: each solver's own step, one reading each
        tracker = fp.Tracker(arm, fp.make_solver(name, plant=plant))
        q = np.array([0.3])
        tracker.reset(q, plant.measure(q))
        for _ in range(3):
            q = tracker.step(target)
            tracker.observe(plant.measure(q))
        assert np.isfinite(q).all() and abs(q[0] - 0.3) > 1e-4, name  # it moved toward 0.5


def test_a_urdf_path_may_start_at_the_home_directory(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    (tmp_path / "arm.urdf").write_text(chain_urdf([("revolute", [0, 0, 0.3], [0, 0, 1])]))
    assert fp.load_robot("~/arm.urdf").source == str((tmp_path / "arm.urdf").resolve())


def test_repr_reports_frame_choice(prismatic_robot):
    assert "frame='tool' (default)" in repr(prismatic_robot)


def test_geometry_placements_compose_joint_placements_and_offsets(rng):
    panda = fp.Robot.from_example_robot_data("panda")
    geometry = pin.buildGeomFromUrdfString(
        panda.model, panda.urdf_xml, pin.GeometryType.VISUAL, package_dirs=panda.package_dirs
    )
    assert len(geometry.geometryObjects) > 5
    data = pin.GeometryData(geometry)
    for _ in range(2):
        q = panda.random_configuration(rng)
        joints = panda.joint_placements(q)
        placements = panda.geometry_placements(geometry, data, q)
        for obj, T in zip(geometry.geometryObjects, placements, strict=True):
            parent = joints[obj.parentJoint - 1] if obj.parentJoint > 0 else pin.SE3.Identity()
            np.testing.assert_allclose(T, (parent * obj.placement).homogeneous, atol=1e-12)


def test_pickled_robots_get_models_of_their_own():
    """The models travel as pickles made once per robot; each unpickled robot owns copies."""
    import pickle

    robot = fp.paper_arm("nominal")
    locked = robot.with_locked_joints({robot.joint_names[2]: 0.3})
    for original in (robot, locked):
        data = pickle.dumps(original)
        a, b = pickle.loads(data), pickle.loads(data)
        assert a.model == original.model and a.full_model == original.full_model
        assert a.model is not b.model and a.model is not original.model
        assert (a.full_model is a.model) == (original.full_model is original.model)
        q = original.random_configuration(np.random.default_rng(4))
        np.testing.assert_array_equal(a.pose12(q), original.pose12(q))
        np.testing.assert_array_equal(b.jacobian12(q), original.jacobian12(q))
    assert locked.full_model is not locked.model
