"""The weighted task system of the Jacobian solvers, compiled: Ĵ = F½ J̆ W½ and its 6×n form.

The pose12 Jacobian J̆ (12×n) is M J6 with J6 the 6×n frame Jacobian and M a fixed 12×6 map
(the position rows are the linear rows; rotation entry (r, c) of joint i is (ω_i × R[:, c])_r).
So Ĵ = Q H with Q (12×6) orthonormal, spanning F½ M, and H = Qᵀ Ĵ (6×n): Ĵ has the singular
values of H and pinv(Ĵ) = pinv(H) Qᵀ. This module lays the system out (:func:`reduce`,
:func:`reduced_system`); the kernels solve it with :mod:`fpik_pin.kernels.dense`'s
factorizations of 6×6 matrices, which is what beats LAPACK here.

Matrices live row-major at offsets into row b of the workspace (see
:mod:`fpik_pin.kernels.common`). Every solver's constants start with :data:`HEAD` numbers, then
sqrt(F) (12), sqrt(W) (n), F (12), W (n): :func:`pack`.
"""

from __future__ import annotations

import math

import numpy as np

from fpik_pin.kernels.common import (
    T_OFF,
    T_PAR,
    T_ST,
    T_TARGETS,
    T_XM,
    frame_pose,
    frame_rows,
    inline,
    jit,
)

#: Rows of the task's 6×n form (3 rotation + 3 translation directions).
TASK_ROWS = 6
#: Solver-specific numbers at the head of ``par``.
HEAD = 6
PAR_SF = HEAD
#: A rotation column of F½ M that keeps less than this fraction of its norm after the
#: Gram-Schmidt passes depends on the ones before it (a partial task): rounding, not a
#: direction (numpy's pinv cuts such a singular value too, at rcond 1e-15 · 12).
DEPENDENT_COLUMN = 1e-12


def pack(head: list[float], F: np.ndarray, W: np.ndarray) -> np.ndarray:
    """A solver's constants: its head numbers (at most :data:`HEAD`), sqrt(F), sqrt(W), F, W."""
    h = np.zeros(HEAD)
    h[: len(head)] = head
    # Compiled: numpy's five small calls cost more than a point-IK start's iterations.
    return _packed(h, np.asarray(F, dtype=float), np.asarray(W, dtype=float))


@jit
def _packed(h, F, W):
    m, n = F.size, W.size
    out = np.empty(h.size + 2 * (m + n))
    out[: h.size] = h
    o = h.size
    for x in range(m):
        out[o + x] = np.sqrt(F[x])
        out[o + m + n + x] = F[x]
    for x in range(n):
        out[o + m + x] = np.sqrt(W[x])
        out[o + 2 * m + n + x] = W[x]
    return out


def scratch_size(n: int) -> int:
    """Scratch the helpers below use for n joints (the solvers add their state before it)."""
    return 40 * n + 400


@inline
def offsets(w, b, t, n):
    """(o_sf, o_sw, o_F, o_W) of row b's constants."""
    o_sf = t[b, T_PAR] + PAR_SF
    o_sw = o_sf + 12
    o_F = o_sw + n
    o_W = o_F + 12
    return o_sf, o_sw, o_F, o_W


@inline
def frame(J6w, Rj, pj, w, b, o_off, o_xn, o_lin, n):
    """The frame pose (pose12 at o_xn) and the linear rows of its Jacobian (3×n at o_lin)."""
    frame_pose(Rj, pj, w, b, o_off, o_xn)
    frame_rows(J6w, w, b, o_xn, o_lin, n)


@inline
def jacobian12(J6w, w, b, o_xn, o_lin, o_J, n):
    """J̆, 12×n row-major at o_J (as :meth:`fpik_pin.robot.Robot.jacobian12`).

    Rotation entry (r, c) of joint i is (ω_i × R[:, c])_r; the position rows are the linear rows.
    """
    for i in range(n):
        w0 = J6w[3, i]
        w1 = J6w[4, i]
        w2 = J6w[5, i]
        for c in range(3):
            v0 = w[b, o_xn + c]
            v1 = w[b, o_xn + 3 + c]
            v2 = w[b, o_xn + 6 + c]
            w[b, o_J + c * n + i] = w1 * v2 - w2 * v1
            w[b, o_J + (3 + c) * n + i] = w2 * v0 - w0 * v2
            w[b, o_J + (6 + c) * n + i] = w0 * v1 - w1 * v0
        for r in range(3):
            w[b, o_J + (9 + r) * n + i] = w[b, o_lin + r * n + i]


@inline
def scale(w, b, o_J, o_sf, o_sw, o_out, n):
    """Scaled: out = F½ J W½ for a 12×n J (out may be J)."""
    for r in range(12):
        f = w[b, o_sf + r]
        for i in range(n):
            w[b, o_out + r * n + i] = f * w[b, o_J + r * n + i] * w[b, o_sw + i]


@inline
def weighted_error(w, b, o_xt, o_xm, o_sf, o_e):
    """ê = F½ (x^N - f(q)) at o_e (12)."""
    for x in range(12):
        w[b, o_e + x] = w[b, o_sf + x] * (w[b, o_xt + x] - w[b, o_xm + x])


@inline
def reduce(J6w, w, b, o_xn, o_lin, o_sf, o_sw, o_e, n, o_H, o_y, o_s):
    """H = Qᵀ Ĵ (6×n at o_H) and y = Qᵀ ê (6 at o_y), without forming Ĵ.

    Q's position columns are unit vectors (F½ is diagonal); its rotation columns are the
    orthonormalized columns a = 0, 1, 2 of F½ M (entry (r, c): sqrt(F)·(e_a × R[:, c])_r).
    Scratch at o_s: 27 (the columns) + 9.
    """
    o_A = o_s
    o_G = o_s + 27
    for c in range(3):
        v0 = w[b, o_xn + c]
        v1 = w[b, o_xn + 3 + c]
        v2 = w[b, o_xn + 6 + c]
        f0 = w[b, o_sf + c]
        f1 = w[b, o_sf + 3 + c]
        f2 = w[b, o_sf + 6 + c]
        w[b, o_A + c] = 0.0
        w[b, o_A + 3 + c] = -f1 * v2
        w[b, o_A + 6 + c] = f2 * v1
        w[b, o_A + 9 + c] = f0 * v2
        w[b, o_A + 12 + c] = 0.0
        w[b, o_A + 15 + c] = -f2 * v0
        w[b, o_A + 18 + c] = -f0 * v1
        w[b, o_A + 21 + c] = f1 * v0
        w[b, o_A + 24 + c] = 0.0
    # Q from two Gram-Schmidt passes over the columns (written over them). A partial task
    # (zero weights on rotation entries) can leave a column zero or dependent on the ones
    # before it: that column of Q is zero, so its row of H and its entry of y are zero.
    for a in range(3):
        o_a = o_A + 9 * a
        before = 0.0
        for x in range(9):
            before += w[b, o_a + x] * w[b, o_a + x]
        for _ in range(2):
            for p in range(a):
                o_p = o_A + 9 * p
                c = 0.0
                for x in range(9):
                    c += w[b, o_p + x] * w[b, o_a + x]
                for x in range(9):
                    w[b, o_a + x] -= c * w[b, o_p + x]
        nrm = 0.0
        for x in range(9):
            nrm += w[b, o_a + x] * w[b, o_a + x]
        if nrm > DEPENDENT_COLUMN * DEPENDENT_COLUMN * before:
            nrm = math.sqrt(nrm)
            for x in range(9):
                w[b, o_a + x] /= nrm
        else:
            for x in range(9):
                w[b, o_a + x] = 0.0
    # F½ M = Q G: G[j, a] = q_jᵀ (F½ M)_a, from the columns' closed form again.
    for j in range(3):
        o_q = o_A + 9 * j
        g0 = g1 = g2 = 0.0
        for c in range(3):
            v0 = w[b, o_xn + c]
            v1 = w[b, o_xn + 3 + c]
            v2 = w[b, o_xn + 6 + c]
            qa = w[b, o_q + c] * w[b, o_sf + c]
            qb = w[b, o_q + 3 + c] * w[b, o_sf + 3 + c]
            qc = w[b, o_q + 6 + c] * w[b, o_sf + 6 + c]
            g0 += -qb * v2 + qc * v1
            g1 += qa * v2 - qc * v0
            g2 += -qa * v1 + qb * v0
        w[b, o_G + 3 * j] = g0
        w[b, o_G + 3 * j + 1] = g1
        w[b, o_G + 3 * j + 2] = g2
    for i in range(n):
        s = w[b, o_sw + i]
        for r in range(3):
            w[b, o_H + r * n + i] = w[b, o_sf + 9 + r] * w[b, o_lin + r * n + i] * s
        w0 = J6w[3, i]
        w1 = J6w[4, i]
        w2 = J6w[5, i]
        for j in range(3):
            w[b, o_H + (3 + j) * n + i] = (
                w[b, o_G + 3 * j] * w0 + w[b, o_G + 3 * j + 1] * w1 + w[b, o_G + 3 * j + 2] * w2
            ) * s
    for r in range(3):
        w[b, o_y + r] = w[b, o_e + 9 + r]
    for j in range(3):
        o_q = o_A + 9 * j
        s = 0.0
        for x in range(9):
            s += w[b, o_q + x] * w[b, o_e + x]
        w[b, o_y + 3 + j] = s


@inline
def reduced_system(J6w, Rj, pj, w, b, t, k, n, extra):
    """Iteration k's weighted error reduced to the 6×n system, for the least-squares kernels.

    Lays out the frame pose, its linear rows, the weighted error e, the reduced H (6×n) and y
    (6) from the start of row b's state, then x (n) and ``extra`` free slots before the
    scratch. Returns (o_sw, o_H, o_y, o_x, o_s).
    """
    o_sf, o_sw, _, _ = offsets(w, b, t, n)
    o_xn = t[b, T_ST]
    o_lin = o_xn + 12
    o_e = o_lin + 3 * n
    o_H = o_e + 12
    o_y = o_H + 6 * n
    o_x = o_y + 6
    o_s = o_x + n + extra
    frame(J6w, Rj, pj, w, b, t[b, T_OFF], o_xn, o_lin, n)
    weighted_error(w, b, t[b, T_TARGETS] + 12 * k, t[b, T_XM], o_sf, o_e)
    reduce(J6w, w, b, o_xn, o_lin, o_sf, o_sw, o_e, n, o_H, o_y, o_s)
    return o_sw, o_H, o_y, o_x, o_s
