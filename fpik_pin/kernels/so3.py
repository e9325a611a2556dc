"""SO(3)'s log, exponential and left Jacobian compiled, for the secant kernel.

Twins of :func:`fpik_pin.solvers.so3.vee_log` and
:func:`~fpik_pin.solvers.so3.exp_and_left_jacobian` (used by :mod:`fpik_pin.kernels.secant`).
The same closed forms and the same series below θ² = 1e-12, written on offsets into row b of
the workspace (3×3 matrices row-major). Products sum in loop order, so the two agree to
rounding, not bit for bit.
"""

from __future__ import annotations

import math

from fpik_pin.kernels.common import inline

#: Below this θ² [rad²] the exponential and J_l take their series (the reference's too).
SMALL_THETA2 = 1e-12
#: Below this sin θ the log takes its series (the reference's too).
SMALL_SINE = 1e-12


@inline
def vee_log(q00, q01, q02, q10, q11, q12, q20, q21, q22):
    """The rotation vector (ω0, ω1, ω2) [rad] of the rotation Q (row-major), angle < π."""
    v0 = 0.5 * (q21 - q12)
    v1 = 0.5 * (q02 - q20)
    v2 = 0.5 * (q10 - q01)
    s = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    c = 0.5 * (q00 + q11 + q22 - 1.0)
    f = 1.0 + s * s / 6.0 if s < SMALL_SINE else math.atan2(s, c) / s
    return v0 * f, v1 * f, v2 * f


@inline
def exp_and_left_jacobian(w, b, e0, e1, e2, o_K, o_K2, o_E, o_Jl):
    """exp([e]x) at o_E and SO(3)'s left Jacobian J_l(e) at o_Jl, for e = (e0, e1, e2) [rad].

    o_K and o_K2 are scratch (9 each): [e]x and its square.
    """
    theta2 = e0 * e0 + e1 * e1 + e2 * e2
    w[b, o_K] = 0.0
    w[b, o_K + 1] = -e2
    w[b, o_K + 2] = e1
    w[b, o_K + 3] = e2
    w[b, o_K + 4] = 0.0
    w[b, o_K + 5] = -e0
    w[b, o_K + 6] = -e1
    w[b, o_K + 7] = e0
    w[b, o_K + 8] = 0.0
    for r in range(3):
        for c in range(3):
            w[b, o_K2 + 3 * r + c] = (
                w[b, o_K + 3 * r] * w[b, o_K + c]
                + w[b, o_K + 3 * r + 1] * w[b, o_K + 3 + c]
                + w[b, o_K + 3 * r + 2] * w[b, o_K + 6 + c]
            )
    small = theta2 < SMALL_THETA2
    ca = cb = jb = 0.0
    if not small:
        th = math.sqrt(theta2)
        sn = math.sin(th)
        ca = sn / th
        h = math.sin(0.5 * th) / th  # the half angle, as the reference (no 1 - cos θ)
        cb = 2.0 * h * h
        jb = (th - sn) / (theta2 * th)
    for x in range(9):
        eye = 1.0 if x % 4 == 0 else 0.0
        kx = w[b, o_K + x]
        k2 = w[b, o_K2 + x]
        if small:  # the series, as the reference writes it
            w[b, o_E + x] = eye + kx + 0.5 * k2
            w[b, o_Jl + x] = eye + 0.5 * kx + k2 / 6.0
        else:
            w[b, o_E + x] = eye + ca * kx + cb * k2
            w[b, o_Jl + x] = eye + cb * kx + jb * k2


__all__ = ["SMALL_SINE", "SMALL_THETA2", "exp_and_left_jacobian", "vee_log"]
