"""The steps' least squares in 6 rows or 12 (solvers/pose_rows.py) and its compiled twin."""

from __future__ import annotations

import numpy as np
import pytest

from fpik_pin.solvers.pose_rows import rotation_weight_uniform, task_system
from fpik_pin.solvers.so3 import exp_and_left_jacobian

#: The 6-row and the 12-row forms of one system, and the twin against the reference:
#: rounding of sums over a dozen terms [relative to the largest entry].
ROWS_TOL = 1e-13


def _rotation(rng, angle=None):
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    return exp_and_left_jacobian(axis * (rng.uniform(0, np.pi) if angle is None else angle))[0]


def _cases():
    rng = np.random.default_rng(3)
    for k in range(40):
        n = int(rng.integers(1, 9))
        F = np.concatenate((np.full(9, rng.uniform(0.1, 1.0)), rng.uniform(0.0, 1.0, 3)))
        if k % 8 == 0:
            F[:9] = 0.0  # a position-only task
        angle = [None, 1e-9, np.pi - 1e-9, 0.0][k % 4]  # near and at the target; near π
        R = _rotation(rng)
        Rt = _rotation(rng, angle) @ R
        pose = np.concatenate((R.reshape(9), rng.standard_normal(3)))
        target = np.concatenate((Rt.reshape(9), rng.standard_normal(3)))
        yield F, rng.uniform(0.2, 1.0, n), pose, rng.standard_normal((6, n)), target


def _normal_form(A, e, rest):
    return A.T @ A, A.T @ e, float(e @ e) + rest


def test_the_six_rows_are_the_twelve_rows_least_squares():
    for F, W, pose, J6, target in _cases():
        six = task_system(F, W, pose, J6, target)
        off = F.copy()
        off[4] = np.nextafter(F[4], 1.0)  # one ulp off: the 12-row form
        twelve = task_system(off, W, pose, J6, target)
        assert six[0].shape[0] == 6 and twelve[0].shape[0] == 12
        assert six[2] >= 0.0 and twelve[2] == 0.0
        for got, want in zip(_normal_form(*six), _normal_form(*twelve), strict=True):
            scale = max(float(np.abs(want).max()), 1.0)
            np.testing.assert_allclose(got, want, rtol=0, atol=ROWS_TOL * scale)


def test_a_reachable_rotation_leaves_no_rest(rng):
    """A target a small rotation away: the tangent plane holds it to second order."""
    R = _rotation(rng)
    for angle in (1e-2, 1e-4, 1e-6):
        Rt = _rotation(rng, angle) @ R
        pose = np.concatenate((R.reshape(9), np.zeros(3)))
        target = np.concatenate((Rt.reshape(9), np.zeros(3)))
        _, e, rest = task_system(np.ones(12), np.ones(3), pose, np.ones((6, 3)), target)
        assert rest <= angle**3  # rest ~ angle⁴, e ~ angle
        assert float(e @ e) > 0.5 * angle**2


@pytest.mark.parametrize("index", [0, 4, 8])
def test_any_rotation_weight_apart_means_twelve_rows(index):
    F = np.ones(12)
    assert rotation_weight_uniform(F)
    F[index] = 0.5
    assert not rotation_weight_uniform(F)


def test_the_compiled_twin_writes_the_references_system():
    from fpik_pin.kernels.pose_rows import task_system as twin

    for F, W, pose, J6, target in _cases():
        for weights in (F, np.concatenate((np.linspace(0.2, 1.0, 9), F[9:]))):
            A, e, rest = task_system(weights, W, pose, J6, target)
            m, n = A.shape
            o_A, o_e, o_J6 = 0, 12 * n, 12 * n + 12
            o_pose, o_xt, o_sf = o_J6 + 6 * n, o_J6 + 6 * n + 12, o_J6 + 6 * n + 24
            o_sw = o_sf + 12
            w = np.full((1, o_sw + n), np.nan)
            w[0, o_J6:o_pose] = J6.reshape(-1)
            w[0, o_pose:o_xt] = pose
            w[0, o_xt:o_sf] = target
            w[0, o_sf:o_sw] = np.sqrt(weights)
            w[0, o_sw:] = np.sqrt(W)
            got_rest = twin(
                w, 0, o_A, o_e, o_J6, o_pose, o_xt, o_sf, o_sw, n, m == 6, float(weights[0])
            )
            scale = max(float(np.abs(A).max()), float(np.abs(e).max()), 1.0)
            np.testing.assert_allclose(w[0, : m * n], A.reshape(-1), rtol=0, atol=ROWS_TOL * scale)
            np.testing.assert_allclose(w[0, o_e : o_e + m], e, rtol=0, atol=ROWS_TOL * scale)
            assert abs(got_rest - rest) <= ROWS_TOL * max(rest, 1.0)
