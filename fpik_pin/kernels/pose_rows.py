"""The steps' least squares F½ (x^N - pose) ≈ F½ T(R) J6 W½ y, compiled, in 6 rows or 12.

The twin of :func:`fpik_pin.solvers.pose_rows.task_system` (see there for the 6-row form)
on offsets into a run's row.
"""

from __future__ import annotations

import math

from fpik_pin.kernels.common import inline


@inline
def _rows12(w, b, o_A, o_J6, o_pose, o_sf, o_sw, n):
    """A = F½ T(R) J6 W½ (12×n): rotation entry (r, c) of column j is (ω_j × R[:, c])_r."""
    for j in range(n):
        sw = w[b, o_sw + j]
        a0 = w[b, o_J6 + 3 * n + j]
        a1 = w[b, o_J6 + 4 * n + j]
        a2 = w[b, o_J6 + 5 * n + j]
        for c in range(3):
            v0 = w[b, o_pose + c]
            v1 = w[b, o_pose + 3 + c]
            v2 = w[b, o_pose + 6 + c]
            w[b, o_A + c * n + j] = w[b, o_sf + c] * (a1 * v2 - a2 * v1) * sw
            w[b, o_A + (3 + c) * n + j] = w[b, o_sf + 3 + c] * (a2 * v0 - a0 * v2) * sw
            w[b, o_A + (6 + c) * n + j] = w[b, o_sf + 6 + c] * (a0 * v1 - a1 * v0) * sw
        for r in range(3):
            w[b, o_A + (9 + r) * n + j] = w[b, o_sf + 9 + r] * w[b, o_J6 + r * n + j] * sw


@inline
def task_system(w, b, o_A, o_e, o_J6, o_pose, o_xt, o_sf, o_sw, n, rows6, f):
    """A (6 or 12 rows × n) at o_A and e at o_e; returns rest (0 in 12 rows).

    The pose is at o_pose and the target at o_xt; ``rows6``: F's nine rotation weights are
    the one number ``f``.
    """
    rest = 0.0
    if rows6:
        s2f = math.sqrt(2.0 * f)
        for j in range(n):
            sw = w[b, o_sw + j]
            for r in range(3):
                w[b, o_A + r * n + j] = w[b, o_sf + 9 + r] * w[b, o_J6 + r * n + j] * sw
                w[b, o_A + (3 + r) * n + j] = s2f * w[b, o_J6 + (3 + r) * n + j] * sw
        # w_rot = ½ Σ_c R_c × R^N_c (columns of pose's rotation and of the target's).
        w0 = w1 = w2 = 0.0
        for c in range(3):
            a0, a1, a2 = w[b, o_pose + c], w[b, o_pose + 3 + c], w[b, o_pose + 6 + c]
            t0, t1, t2 = w[b, o_xt + c], w[b, o_xt + 3 + c], w[b, o_xt + 6 + c]
            w0 += a1 * t2 - a2 * t1
            w1 += a2 * t0 - a0 * t2
            w2 += a0 * t1 - a1 * t0
        w0 *= 0.5
        w1 *= 0.5
        w2 *= 0.5
        for r in range(3):
            w[b, o_e + r] = w[b, o_sf + 9 + r] * (w[b, o_xt + 9 + r] - w[b, o_pose + 9 + r])
        w[b, o_e + 3] = s2f * w0
        w[b, o_e + 4] = s2f * w1
        w[b, o_e + 5] = s2f * w2
        # rest = f |R^N - R - [w]x R|²: the residual no step changes.
        for r in range(3):
            for c in range(3):
                x0, x1, x2 = w[b, o_pose + c], w[b, o_pose + 3 + c], w[b, o_pose + 6 + c]
                if r == 0:
                    cr = w1 * x2 - w2 * x1
                elif r == 1:
                    cr = w2 * x0 - w0 * x2
                else:
                    cr = w0 * x1 - w1 * x0
                d = w[b, o_xt + 3 * r + c] - w[b, o_pose + 3 * r + c] - cr
                rest += d * d
        rest *= f
    else:
        _rows12(w, b, o_A, o_J6, o_pose, o_sf, o_sw, n)
        for x in range(12):
            w[b, o_e + x] = w[b, o_sf + x] * (w[b, o_xt + x] - w[b, o_pose + x])
    return rest
