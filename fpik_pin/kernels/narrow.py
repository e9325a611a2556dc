"""The 6×n task system of an arm with fewer than six joints, compiled: its least-squares solve.

With n < 6 joints the task's H (6×n, :mod:`fpik_pin.kernels.task`) has more rows than
columns, so :mod:`fpik_pin.kernels.dense`'s LQ of its six rows does not apply (its last
6 - n rows vanish only to rounding). Here H = Q R instead: Q (6×n) with orthonormal columns
from two Gram-Schmidt passes over H's columns, R (n×n) upper triangular, and pinv(H) y =
pinv(R) Qᵀ y. As in :func:`fpik_pin.kernels.dense.min_norm`, a triangular solve when a bound
shows no singular value is cut, else the one-sided Jacobi SVD of R and its cut solve
(:mod:`fpik_pin.kernels.jacobi`, the loops the 6×6 L's takes too).
Matrices are row-major at offsets into row b of the workspace.
"""

from __future__ import annotations

import math

from fpik_pin.kernels.common import inline
from fpik_pin.kernels.jacobi import jacobi_svd_n, smallest, svd_solve


@inline
def qr(w, b, o_H, n, o_Q, o_R):
    """H = Q R: Q (6×n, orthonormal columns) at o_Q, R (n×n upper triangular) at o_R (H kept).

    A column that vanishes exactly gets a zero column of Q (and a zero row of R).
    """
    for x in range(n * n):
        w[b, o_R + x] = 0.0
    for j in range(n):
        for r in range(6):
            w[b, o_Q + r * n + j] = w[b, o_H + r * n + j]
        for _ in range(2):
            for i in range(j):
                c = 0.0
                for r in range(6):
                    c += w[b, o_Q + r * n + i] * w[b, o_Q + r * n + j]
                w[b, o_R + n * i + j] += c
                for r in range(6):
                    w[b, o_Q + r * n + j] -= c * w[b, o_Q + r * n + i]
        s = 0.0
        for r in range(6):
            s += w[b, o_Q + r * n + j] * w[b, o_Q + r * n + j]
        nrm = math.sqrt(s)
        w[b, o_R + n * j + j] = nrm
        inv = 1.0 / nrm if nrm > 0.0 else 0.0
        for r in range(6):
            w[b, o_Q + r * n + j] *= inv


@inline
def upper_bounds(w, b, o_R, n, o_Ri):
    """(lower bound of σ_min, upper bound of σ_max) of the upper-triangular n×n R.

    σ_min = 1/|R⁻¹|₂ ≥ 1/|R⁻¹|_F and σ_max ≤ |R|_F; R⁻¹ is written at o_Ri. A zero on R's
    diagonal gives (0, |R|_F).
    """
    fro = 0.0
    for x in range(n * n):
        fro += w[b, o_R + x] * w[b, o_R + x]
    for i in range(n):
        if w[b, o_R + n * i + i] == 0.0:
            return 0.0, math.sqrt(fro)
    inv = 0.0
    for c in range(n):  # column c of R⁻¹ by back substitution
        for i in range(n - 1, -1, -1):
            if i > c:
                w[b, o_Ri + n * i + c] = 0.0
                continue
            s = 1.0 if i == c else 0.0
            for j in range(i + 1, c + 1):
                s -= w[b, o_R + n * i + j] * w[b, o_Ri + n * j + c]
            v = s / w[b, o_R + n * i + i]
            w[b, o_Ri + n * i + c] = v
            inv += v * v
    if not math.isfinite(inv) or inv == 0.0:
        return 0.0, math.sqrt(fro)
    return 1.0 / math.sqrt(inv), math.sqrt(fro)


@inline
def _layout(o_s, n):
    """The scratch at o_s: Q (6n), R, R⁻¹, X, V (n² each), σ and c (n each)."""
    o_R = o_s + 6 * n
    o_X = o_R + 2 * n * n
    o_sg = o_X + 2 * n * n
    return o_s, o_R, o_R + n * n, o_X, o_X + n * n, o_sg, o_sg + n


@inline
def _factors(w, b, o_H, o_y, n, o_s):
    """QR of H and c = Qᵀ y at o_s; returns the offsets (o_R, o_Ri, o_X, o_V, o_sg, o_c)."""
    o_Q, o_R, o_Ri, o_X, o_V, o_sg, o_c = _layout(o_s, n)
    qr(w, b, o_H, n, o_Q, o_R)
    for j in range(n):
        s = 0.0
        for r in range(6):
            s += w[b, o_Q + r * n + j] * w[b, o_y + r]
        w[b, o_c + j] = s
    return o_R, o_Ri, o_X, o_V, o_sg, o_c


@inline
def _cut_solve(w, b, o_R, n, o_X, o_V, o_sg, o_c, keep_rel, keep_abs, damping, o_x):
    """From R's Jacobi SVD, ``jacobi.svd_solve``'s cut solve of R x = c; (rank, σ_min)."""
    jacobi_svd_n(w, b, o_R, n, o_X, o_V, o_sg)
    rank = svd_solve(w, b, o_X, o_V, o_sg, o_c, keep_rel, keep_abs, o_x, damping, n)
    return rank, smallest(w, b, o_sg, n)


@inline
def min_norm_narrow(w, b, o_H, o_y, n, keep_rel, keep_abs, o_x, o_s):
    """The solve x = pinv(H) y for the 6×n H of n < 6 joints, cut as ``dense.min_norm`` cuts.

    Singular values are kept when σ > keep_rel · σ_max and σ ≥ keep_abs. Returns (rank,
    σ_min, fast) as ``min_norm`` does. Scratch at o_s: 6n + 4n² + 2n (within ``min_norm``'s).
    """
    o_R, o_Ri, o_X, o_V, o_sg, o_c = _factors(w, b, o_H, o_y, n, o_s)
    lo, hi = upper_bounds(w, b, o_R, n, o_Ri)
    if lo > 0.0 and lo > keep_rel * hi and lo >= keep_abs:
        for i in range(n - 1, -1, -1):  # x = R⁻¹ c by back substitution
            s = w[b, o_c + i]
            for j in range(i + 1, n):
                s -= w[b, o_R + n * i + j] * w[b, o_x + j]
            w[b, o_x + i] = s / w[b, o_R + n * i + i]
        return n, lo, True
    rank, smin = _cut_solve(w, b, o_R, n, o_X, o_V, o_sg, o_c, keep_rel, keep_abs, 0.0, o_x)
    return rank, smin, False


@inline
def damped_norm_narrow(w, b, o_H, o_y, n, keep_rel, damping, o_x, o_s):
    """The damped solve of ``dense.damped_norm`` for the 6×n H of n < 6 joints, from R's SVD."""
    o_R, _, o_X, o_V, o_sg, o_c = _factors(w, b, o_H, o_y, n, o_s)
    _cut_solve(w, b, o_R, n, o_X, o_V, o_sg, o_c, keep_rel, 0.0, damping, o_x)


@inline
def padded_gram(w, b, o_H, n, o_A):
    """A = [Hᵀ H, 0; 0, t I] (6×6 at o_A) for the 6×n H of n < 6 joints, t = trace(Hᵀ H).

    A's smallest eigenvalue is Hᵀ H's, σ_n² of H (t is at least Hᵀ H's largest): what
    ``dense.smallest_eigenvalue`` finds in a 6×6 matrix.
    """
    for x in range(36):
        w[b, o_A + x] = 0.0
    tr = 0.0
    for r in range(n):
        for c in range(r + 1):
            s = 0.0
            for x in range(6):
                s += w[b, o_H + x * n + r] * w[b, o_H + x * n + c]
            w[b, o_A + 6 * r + c] = s
            w[b, o_A + 6 * c + r] = s
        tr += w[b, o_A + 7 * r]
    for r in range(n, 6):
        w[b, o_A + 7 * r] = tr


__all__ = [
    "damped_norm_narrow",
    "min_norm_narrow",
    "padded_gram",
    "qr",
    "upper_bounds",
]
