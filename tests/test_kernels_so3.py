"""The compiled SO(3) maps against their numpy references, on adversarial angles."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from fpik_pin.kernels import so3 as twin
from fpik_pin.solvers import so3

#: Twin against reference: the products sum in another order, so they agree to rounding.
ROUNDING = 1e-14
#: The log near π loses digits as the sine of the angle does (atan2 of a small s).
NEAR_PI = 1e-7

SWITCH = math.sqrt(twin.SMALL_THETA2)


def _directions(rng, k):
    d = rng.standard_normal((k, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _angles():
    """Zero, denormal-small, both sides of the series switch, moderate, near and past π."""
    return [
        0.0, 1e-300, 1e-12, 0.5 * SWITCH, SWITCH * (1 - 1e-12), SWITCH, SWITCH * (1 + 1e-12),
        2.0 * SWITCH, 1e-4, 0.3, 1.0, 2.5, math.pi - 1e-6, math.pi, 4.0, 10.0,
    ]  # fmt: skip


def _twin_exp(e):
    w = np.full((2, 40), np.nan)  # NaN scratch: any read before a write shows
    twin.exp_and_left_jacobian(w, 1, e[0], e[1], e[2], 0, 9, 18, 27)
    return w[1, 18:27].reshape(3, 3), w[1, 27:36].reshape(3, 3)


def test_exp_and_left_jacobian_match_the_reference():
    rng = np.random.default_rng(3)
    for theta in _angles():
        for u in _directions(rng, 8):
            e = theta * u
            R, Jl = so3.exp_and_left_jacobian(e)
            Rt, Jlt = _twin_exp(e)
            assert np.all(np.isfinite(Rt)) and np.all(np.isfinite(Jlt))
            assert np.max(np.abs(Rt - R)) <= ROUNDING, theta
            assert np.max(np.abs(Jlt - Jl)) <= ROUNDING * max(1.0, theta), theta


def test_exp_is_a_rotation_and_left_jacobian_is_the_derivative():
    """Checked against finite differences: d exp(e) = [J_l de]x exp(e)."""
    rng = np.random.default_rng(4)
    h = 1e-7
    for theta in (1e-3, 0.7, 2.0, 3.0):
        e = theta * _directions(rng, 1)[0]
        R, Jl = _twin_exp(e)
        assert np.max(np.abs(R @ R.T - np.eye(3))) <= 10 * ROUNDING
        for i in range(3):
            de = np.zeros(3)
            de[i] = h
            dR = (_twin_exp(e + de)[0] - _twin_exp(e - de)[0]) / (2 * h)
            S = dR @ R.T  # [J_l e_i]x
            omega = 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])
            assert np.max(np.abs(omega - Jl[:, i])) <= 1e-7


@pytest.mark.parametrize("theta", [0.0, 1e-14, 1e-9, 1e-4, 0.5, 2.0, 3.0, math.pi - 1e-6])
def test_vee_log_matches_the_reference(theta):
    rng = np.random.default_rng(5)
    for u in _directions(rng, 8):
        Q = pin.exp3(theta * u)
        ref = so3.vee_log(Q)
        got = np.array(twin.vee_log(*Q.reshape(-1)))
        tol = NEAR_PI if theta > 3.0 else ROUNDING
        assert np.max(np.abs(got - ref)) <= tol
        assert np.max(np.abs(got - theta * u)) <= max(tol, 1e-12)


@pytest.mark.parametrize("theta", [SWITCH * (1 + 1e-9), 2.0 * SWITCH, 1e-5, 1e-4, 1e-3])
def test_left_jacobian_keeps_its_digits_just_past_the_series(theta):
    """1 - cos θ cancels there; J_l's K term must not (it did by 5e-11 at θ = 1e-6)."""
    rng = np.random.default_rng(6)
    t2 = theta * theta
    a = 0.5 - t2 / 24.0 + t2 * t2 / 720.0  # the Taylor series, exact to rounding here
    c = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
    for u in _directions(rng, 4):
        K = so3.skew(theta * u)
        series = np.eye(3) + a * K + c * (K @ K)
        for Jl in (so3.exp_and_left_jacobian(theta * u)[1], _twin_exp(theta * u)[1]):
            assert np.max(np.abs(Jl - series)) <= ROUNDING
