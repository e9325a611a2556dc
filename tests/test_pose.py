"""pose12 packing, validation and the pose errors, against Pinocchio's own algebra."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from fpik_pin.exceptions import PoseError
from fpik_pin.pose import (
    check_pose12,
    check_pose_array,
    frobenius_orientation_error,
    from_quaternion,
    from_se3,
    orientation_angle,
    orientation_error,
    pose12,
    position_error,
    small_rotation,
    to_quaternion,
    to_se3,
)

#: The angle against the one a rotation was built with: rounding only.
ANGLE_TOL = 1e-12
#: The norm of pin.log3 loses digits within ~0.1 rad of π (seen: 2e-11).
LOG3_TOL = 1e-10


def _random_pose(rng):
    return from_se3(pin.SE3(pin.exp3(rng.normal(0, 1.5, 3)), rng.normal(0, 1, 3)))


def test_se3_and_quaternion_round_trips(rng):
    for _ in range(20):
        x = _random_pose(rng)
        np.testing.assert_allclose(from_se3(to_se3(x)), x, atol=1e-15)
        np.testing.assert_allclose(from_quaternion(x[9:], to_quaternion(x)), x, atol=1e-12)


def test_orientation_error_is_the_geodesic_angle(rng):
    a = np.array([_random_pose(rng) for _ in range(50)])
    # Also angles next to 0 and to π, where the trace alone would lose precision.
    axis = rng.normal(size=(50, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angles = np.concatenate([np.logspace(-9, -1, 20), np.pi - np.logspace(-9, -1, 20), [0.0]])
    angles = np.concatenate([angles, rng.uniform(0, np.pi, 50 - len(angles))])
    rotated = zip(a, angles, axis, strict=True)
    b = np.array([pose12(x[:9].reshape(3, 3) @ pin.exp3(t * u), x[9:]) for x, t, u in rotated])
    relative = [ra[:9].reshape(3, 3).T @ rb[:9].reshape(3, 3) for ra, rb in zip(a, b, strict=True)]
    expected = [np.linalg.norm(pin.log3(m)) for m in relative]
    got = orientation_error(a, b)
    np.testing.assert_allclose(got, angles, rtol=0, atol=ANGLE_TOL)
    np.testing.assert_allclose(got, expected, rtol=0, atol=LOG3_TOL)
    assert float(orientation_error(a[0], b[0])) == pytest.approx(expected[0], abs=ANGLE_TOL)
    scalar = [orientation_angle(ra, rb) for ra, rb in zip(a, b, strict=True)]
    np.testing.assert_allclose(scalar, angles, rtol=0, atol=ANGLE_TOL)


def test_position_and_frobenius_errors(rng):
    a, b = _random_pose(rng), _random_pose(rng)
    assert position_error(a, b) == pytest.approx(np.linalg.norm(a[9:] - b[9:]))
    assert frobenius_orientation_error(a, b) == pytest.approx(np.linalg.norm(a[:9] - b[:9]))
    assert orientation_error(a, a) == pytest.approx(0.0, abs=1e-15)


def test_small_rotation_is_a_rotation(rng):
    R = small_rotation(rng, 0.1)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.zeros(11), "shape"),
        (np.full(12, np.nan), "non-finite"),
        (np.concatenate([2 * np.eye(3).reshape(9), np.zeros(3)]), "not a rotation"),
        (np.concatenate([-np.eye(3).reshape(9), np.zeros(3)]), "det"),
    ],
)
def test_bad_poses_are_named(bad, message):
    with pytest.raises(PoseError, match=message):
        check_pose12(bad, "target")


def test_bad_rows_are_named():
    good = from_se3(pin.SE3.Identity())
    with pytest.raises(PoseError, match="row 1"):
        check_pose_array(np.array([good, np.full(12, np.inf)]))
    with pytest.raises(PoseError, match="empty"):
        check_pose_array(np.zeros((0, 12)))
    with pytest.raises(PoseError, match="unit quaternion"):
        from_quaternion(np.zeros(3), np.array([0.0, 0.0, 0.0, 2.0]))
