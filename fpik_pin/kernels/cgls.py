"""CGLS on an m×n matrix at an offset, compiled: the secant's and the Krylov FPI's steps.

The twin of :func:`fpik_pin.solvers.cgls.cgls` (the discrepancy stop, Steihaug's trust
radius, the Levenberg-Marquardt shift and the two rounding stops included): products with the
matrix and its transpose only.
"""

from __future__ import annotations

import math

from fpik_pin.kernels.common import dot, inline


@inline
def matvec(w, b, o_A, o_x, o_out, m, n):
    """The product A x (m, into out) for the m×n A at o_A."""
    for r in range(m):
        s = 0.0
        for j in range(n):
            s += w[b, o_A + r * n + j] * w[b, o_x + j]
        w[b, o_out + r] = s


@inline
def cgls(
    w, b, o_A, o_rhs, m, n, sweeps, floor, radius, rtol, atol, o_y, o_r, o_s, o_p, o_Ap, shift,
    rest,
):  # fmt: skip
    """CGLS from y = 0 for min |A y - rhs|² + shift |y|² into o_y (``solvers.cgls.cgls``).

    A is m×n at o_A; ``rest`` is the residual's square outside its rows. rhs is kept unless
    o_rhs is o_r. Returns the sweeps run.
    """
    for j in range(n):
        w[b, o_y + j] = 0.0
    rr = 0.0
    for r in range(m):
        v = w[b, o_rhs + r]
        w[b, o_r + r] = v
        rr += v * v
    rr += rest
    gamma = _normal_residual(w, b, o_A, m, n, o_r, o_s, o_y, shift)
    for j in range(n):
        w[b, o_p + j] = w[b, o_s + j]
    gamma0 = gamma
    atol2 = dot(w, b, o_A, o_A, m * n) + n * shift
    atol2 *= atol * atol
    yy = 0.0  # |y|², kept for the shifted system's |r̄|²
    done = 0
    # Each pass over a vector also sums what the next test needs (the same sums, in order).
    while done < sweeps:
        if gamma <= rtol * gamma0 or gamma == 0.0 or rr <= floor:
            break
        if gamma <= atol2 * (rr + shift * yy if shift > 0.0 else rr):
            break
        denom = 0.0
        for r in range(m):
            v = 0.0
            for j in range(n):
                v += w[b, o_A + r * n + j] * w[b, o_p + j]
            w[b, o_Ap + r] = v
            denom += v * v
        if shift > 0.0:
            denom += shift * dot(w, b, o_p, o_p, n)
        if denom == 0.0:
            break
        alpha = gamma / denom
        yy_next = 0.0
        for j in range(n):
            v = w[b, o_y + j] + alpha * w[b, o_p + j]
            yy_next += v * v
        done += 1
        if yy_next > radius * radius:
            pp = yp = 0.0
            for j in range(n):
                pj = w[b, o_p + j]
                pp += pj * pj
                yp += w[b, o_y + j] * pj
            tau = (-yp + math.sqrt(max(yp * yp + pp * (radius * radius - yy), 0.0))) / pp
            for j in range(n):
                w[b, o_y + j] += tau * w[b, o_p + j]
            break
        for j in range(n):
            w[b, o_y + j] = w[b, o_y + j] + alpha * w[b, o_p + j]
        yy = yy_next
        rr = 0.0
        for r in range(m):
            v = w[b, o_r + r] - alpha * w[b, o_Ap + r]
            w[b, o_r + r] = v
            rr += v * v
        rr += rest
        gnew = _normal_residual(w, b, o_A, m, n, o_r, o_s, o_y, shift)
        beta = gnew / gamma
        for j in range(n):
            w[b, o_p + j] = w[b, o_s + j] + beta * w[b, o_p + j]
        gamma = gnew
    return done


@inline
def _normal_residual(w, b, o_A, m, n, o_r, o_s, o_y, shift):
    """The normal residual Aᵀ r - shift y into o_s (m×n A at o_A); returns its square norm."""
    g = 0.0
    for j in range(n):
        v = 0.0
        for r in range(m):
            v += w[b, o_r + r] * w[b, o_A + r * n + j]
        if shift > 0.0:
            v -= shift * w[b, o_y + j]
        w[b, o_s + j] = v
        g += v * v
    return g
