"""Broyden's step compiled: twin of :meth:`fpik_pin.solvers.broyden.BroydenSolver.step`.

The rank-1 secant update of the Jacobian estimate, the growth reset, and the damped
least-squares step on the estimate B (12×n, full rank in general, so an n×n Cholesky solve
of B̂ᵀB̂ + μI, as the reference's ``solve``). ``par``: head [mu, anchor (0 nominal, 1 none),
reset_on_growth (-1: never), min secant step]; ``st``: [has_prev, has_error, error_prev,
has_B, resets, q_prev (n), f_prev (12), B_prev (12n), D or B (12n)], then scratch.
Diagnostics: reset, correction_norm.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fpik_pin.kernels.common import (
    T_DIAG,
    T_NDIAG,
    T_OFF,
    T_ST,
    jit,
    run_offsets,
)
from fpik_pin.kernels.dense import cholesky_solve
from fpik_pin.kernels.task import frame, jacobian12, offsets, scratch_size

DIAG_KEYS: tuple[str, ...] = ("reset", "correction_norm")
HEAD = 5


def state_size(n: int) -> int:
    """Length of ``st`` for n joints."""
    return HEAD + 13 * n + 12 + 12 * n + scratch_size(n) + n * n


class StateViews(NamedTuple):
    """The kernel's state, read back (arrays are views of ``st``)."""

    has_prev: bool
    has_error: bool
    error_prev: float
    has_estimate: bool  # anchor "none": B was set from J̆(q0)
    q_prev: np.ndarray  # (n,)
    f_prev: np.ndarray  # (12,)
    B_prev: np.ndarray  # (12, n)
    estimate: np.ndarray  # (12, n): D (anchor "nominal") or B (anchor "none")


def state_views(st: np.ndarray, n: int) -> StateViews:
    """Read the layout of ``st`` (see the module doc) for n joints."""
    o = HEAD
    return StateViews(
        bool(st[0]),
        bool(st[1]),
        float(st[2]),
        bool(st[3]),
        st[o : o + n],
        st[o + n : o + n + 12],
        st[o + n + 12 : o + 13 * n + 12].reshape(12, n),
        st[o + 13 * n + 12 : o + 25 * n + 12].reshape(12, n),
    )


@jit
def core(w, b, t, J6w, Rj, pj, k, i):
    """Iteration i of run b at grid point k (see :mod:`fpik_pin.kernels.common`)."""
    n, o_q, o_qn, o_xm, o_xt, o_p = run_offsets(t, b, k)
    o_sf, o_sw, o_F, _ = offsets(w, b, t, n)
    o_st = t[b, T_ST]
    o_qp = o_st + HEAD
    o_fp = o_qp + n
    o_Bp = o_fp + 12
    o_D = o_Bp + 12 * n
    o_xn = o_D + 12 * n
    o_lin = o_xn + 12
    o_J = o_lin + 3 * n
    o_B = o_J + 12 * n
    o_e = o_B + 12 * n
    o_u = o_e + 12
    o_dq = o_u + 12
    o_A = o_dq + n
    o_rhs = o_A + n * n
    o_x = o_rhs + n
    nominal = w[b, o_p + 1] == 0.0
    frame(J6w, Rj, pj, w, b, t[b, T_OFF], o_xn, o_lin, n)
    jacobian12(J6w, w, b, o_xn, o_lin, o_J, n)
    if not nominal and w[b, o_st + 3] == 0.0:  # B = J̆(q0), as at the reference's reset
        for x in range(12 * n):
            w[b, o_D + x] = w[b, o_J + x]
        w[b, o_st + 3] = 1.0
    err = 0.0
    for x in range(12):
        v = w[b, o_F + x] * (w[b, o_xt + x] - w[b, o_xm + x])
        err += v * v
    err = math.sqrt(err)
    rog = w[b, o_p + 2]
    grew = rog > 0.0 and w[b, o_st + 1] != 0.0 and err > rog * w[b, o_st + 2]
    w[b, o_st + 1] = 1.0
    w[b, o_st + 2] = err
    if grew:
        w[b, o_st + 4] += 1.0
        for x in range(12 * n):
            w[b, o_D + x] = 0.0 if nominal else w[b, o_J + x]
    elif w[b, o_st] != 0.0:
        nn = 0.0
        for j in range(n):
            d = w[b, o_q + j] - w[b, o_qp + j]
            w[b, o_dq + j] = d
            nn += d * d
        ms = w[b, o_p + 3]
        if nn > ms * ms:
            for r in range(12):
                s = 0.0
                for j in range(n):
                    s += w[b, o_Bp + r * n + j] * w[b, o_dq + j]
                w[b, o_u + r] = w[b, o_xm + r] - w[b, o_fp + r] - s
            for r in range(12):
                for j in range(n):
                    w[b, o_D + r * n + j] += w[b, o_u + r] * w[b, o_dq + j] / nn
    corr = 0.0
    for x in range(12 * n):
        if nominal:
            w[b, o_B + x] = w[b, o_J + x] + w[b, o_D + x]
            c = w[b, o_D + x]
        else:
            w[b, o_B + x] = w[b, o_D + x]
            c = w[b, o_D + x] - w[b, o_J + x]
        corr += c * c
    # B̂ = F½ B W½ into J's place; A = B̂ᵀB̂ + μI, rhs = B̂ᵀ F½ (x^N - f).
    for r in range(12):
        f = w[b, o_sf + r]
        w[b, o_e + r] = f * (w[b, o_xt + r] - w[b, o_xm + r])
        for j in range(n):
            w[b, o_J + r * n + j] = f * w[b, o_B + r * n + j] * w[b, o_sw + j]
    mu = w[b, o_p]
    for a in range(n):
        s = 0.0
        for r in range(12):
            s += w[b, o_J + r * n + a] * w[b, o_e + r]
        w[b, o_rhs + a] = s
        for c in range(a + 1):
            s = 0.0
            for r in range(12):
                s += w[b, o_J + r * n + a] * w[b, o_J + r * n + c]
            w[b, o_A + n * a + c] = s
            w[b, o_A + n * c + a] = s
        w[b, o_A + (n + 1) * a] += mu
    if not cholesky_solve(w, b, o_A, n, o_rhs, o_x):
        for j in range(n):
            w[b, o_x + j] = math.nan
    for j in range(n):
        w[b, o_qn + j] = w[b, o_q + j] + w[b, o_sw + j] * w[b, o_x + j]
        w[b, o_qp + j] = w[b, o_q + j]
    for x in range(12):
        w[b, o_fp + x] = w[b, o_xm + x]
    for x in range(12 * n):
        w[b, o_Bp + x] = w[b, o_B + x]
    w[b, o_st] = 1.0
    o_d = t[b, T_DIAG] + t[b, T_NDIAG] * i
    w[b, o_d] = 1.0 if grew else 0.0
    w[b, o_d + 1] = math.sqrt(corr)
