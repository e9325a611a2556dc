"""SO(3) and pose12 maps of the secant solver's model (numpy; the readable reference's).

The rotation vector of a rotation (the log map, angles below π), SO(3)'s exponential and left
Jacobian in closed form, a twist's pose12 change at a rotation, and the angular rows of a
frame Jacobian from its pose12 form. Their compiled forms: the log, exponential and left
Jacobian in :mod:`fpik_pin.kernels.so3`; the tangent map is written into the task system's rows
by :mod:`fpik_pin.kernels.pose_rows`; the kernel takes the angular rows from Pinocchio.
"""

from __future__ import annotations

import math

import numpy as np

from fpik_pin.kernels.so3 import SMALL_SINE, SMALL_THETA2


def vee_log(Q: np.ndarray) -> np.ndarray:
    """The rotation vector ω [rad] with exp([ω]x) = Q, for rotations of angle < π."""
    v = 0.5 * np.array([Q[2, 1] - Q[1, 2], Q[0, 2] - Q[2, 0], Q[1, 0] - Q[0, 1]])
    s = math.sqrt(float(v @ v))
    c = 0.5 * (Q[0, 0] + Q[1, 1] + Q[2, 2] - 1.0)
    if s < SMALL_SINE:
        return v * (1.0 + s * s / 6.0)
    return v * (math.atan2(s, c) / s)


def tangent_map(R: np.ndarray) -> np.ndarray:
    """T (12×6): a twist [v; ω] to the pose12 change [vec_rowmajor([ω]x R); v]."""
    T = np.zeros((12, 6))
    T[9:, :3] = np.eye(3)
    r1, r2, r3 = R
    # [e1]x R = [0; -r3; r2], [e2]x R = [r3; 0; -r1], [e3]x R = [-r2; r1; 0] (rows).
    T[3:6, 3], T[6:9, 3] = -r3, r2
    T[0:3, 4], T[6:9, 4] = r3, -r1
    T[0:3, 5], T[3:6, 5] = -r2, r1
    return T


def angular_rows(x: np.ndarray, J12: np.ndarray) -> np.ndarray:
    """Angular rows of the frame Jacobian from pose12 rows: [ω_i]x = (dR/dq_i) Rᵀ."""
    R = x[:9].reshape(3, 3)
    dR = J12[:9].reshape(3, 3, -1)
    S = np.einsum("ijn,kj->ikn", dR, R)
    return 0.5 * np.stack((S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]))


def skew(w: np.ndarray) -> np.ndarray:
    """[w]x: the cross-product matrix of w (3,), shape (3, 3)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp_and_left_jacobian(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """exp([w]x) and SO(3)'s left Jacobian J_l(w) (d exp(w) = [J_l dw]x exp(w)), closed form."""
    theta2 = float(w @ w)
    K = skew(w)
    K2 = K @ K
    if theta2 < SMALL_THETA2:
        return np.eye(3) + K + 0.5 * K2, np.eye(3) + 0.5 * K + K2 / 6.0
    theta = math.sqrt(theta2)
    s = math.sin(theta)
    # (1 - cos θ) / θ² by the half angle: 1 - cos θ cancels to a relative 1e-4 near θ = 1e-6,
    # which J_l's K term would carry (its K² terms are small enough not to mind).
    h = math.sin(0.5 * theta) / theta
    b = 2.0 * h * h
    R = np.eye(3) + (s / theta) * K + b * K2
    Jl = np.eye(3) + b * K + ((theta - s) / (theta2 * theta)) * K2
    return R, Jl


__all__ = ["angular_rows", "exp_and_left_jacobian", "skew", "tangent_map", "vee_log"]
