"""CGLS on a 12×n matrix at an offset, compiled: the secant solver's steps and null directions.

The twin of :func:`fpik_pin.solvers.cgls.cgls` (the discrepancy stop, Steihaug's trust
radius and the Levenberg-Marquardt shift included): products with the matrix and its transpose
only.
"""

from __future__ import annotations

import math

from fpik_pin.kernels.common import dot, inline
from fpik_pin.kernels.dense import transpose_product


@inline
def matvec(w, b, o_A, o_x, o_out, n):
    """The product A x (12, into out) for the 12×n A at o_A."""
    for r in range(12):
        s = 0.0
        for j in range(n):
            s += w[b, o_A + r * n + j] * w[b, o_x + j]
        w[b, o_out + r] = s


@inline
def cgls(w, b, o_A, o_rhs, n, sweeps, floor, radius, rtol, o_y, o_r, o_s, o_p, o_Ap, shift):
    """CGLS from y = 0 for min |A y - rhs|² + shift |y|² into o_y (``solvers.cgls.cgls``).

    rhs is kept.
    """
    for j in range(n):
        w[b, o_y + j] = 0.0
    for r in range(12):
        w[b, o_r + r] = w[b, o_rhs + r]
    transpose_product(w, b, o_A, 12, n, o_r, o_s)
    gamma = 0.0
    for j in range(n):
        w[b, o_p + j] = w[b, o_s + j]
        gamma += w[b, o_s + j] * w[b, o_s + j]
    gamma0 = gamma
    for _ in range(sweeps):
        if gamma <= rtol * gamma0 or gamma == 0.0 or dot(w, b, o_r, o_r, 12) <= floor:
            break
        matvec(w, b, o_A, o_p, o_Ap, n)
        denom = dot(w, b, o_Ap, o_Ap, 12)
        if shift > 0.0:
            denom += shift * dot(w, b, o_p, o_p, n)
        if denom == 0.0:
            break
        alpha = gamma / denom
        yy_next = 0.0
        for j in range(n):
            v = w[b, o_y + j] + alpha * w[b, o_p + j]
            yy_next += v * v
        if yy_next > radius * radius:
            pp = yp = yy = 0.0
            for j in range(n):
                pj = w[b, o_p + j]
                yj = w[b, o_y + j]
                pp += pj * pj
                yp += yj * pj
                yy += yj * yj
            tau = (-yp + math.sqrt(max(yp * yp + pp * (radius * radius - yy), 0.0))) / pp
            for j in range(n):
                w[b, o_y + j] += tau * w[b, o_p + j]
            break
        for j in range(n):
            w[b, o_y + j] = w[b, o_y + j] + alpha * w[b, o_p + j]
        for r in range(12):
            w[b, o_r + r] -= alpha * w[b, o_Ap + r]
        transpose_product(w, b, o_A, 12, n, o_r, o_s)
        if shift > 0.0:
            for j in range(n):
                w[b, o_s + j] -= shift * w[b, o_y + j]
        gnew = dot(w, b, o_s, o_s, n)
        beta = gnew / gamma
        for j in range(n):
            w[b, o_p + j] = w[b, o_s + j] + beta * w[b, o_p + j]
        gamma = gnew
