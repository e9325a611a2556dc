"""A Kalman filter of three rows and their gradient, compiled: the secant solver's error model.

The twin of :class:`fpik_pin.solvers.kalman.ErrorFilter` on offsets into a run's row: state
[started, θ (3×(n+1), row-major: per row e and G), P ((n+1)², row-major)]. Prediction along a
joint step and the Joseph-form update with H = e_0, each rank-1 products and one scalar
division, in the reference's order of operations.
"""

from __future__ import annotations

import math

from fpik_pin.kernels.common import dot, inline


@inline
def predict(w, b, o_f, o_dq, n, prior, drift, o_Pd):
    """The filter at o_f moved along the joint step at o_dq (see ``ErrorFilter.predict``)."""
    m = n + 1
    dist = math.sqrt(dot(w, b, o_dq, o_dq, n))
    if dist == 0.0:
        return
    o_th = o_f + 1
    o_P = o_th + 3 * m
    for r in range(3):
        s = 0.0
        for j in range(n):
            s += w[b, o_th + r * m + 1 + j] * w[b, o_dq + j]
        w[b, o_th + r * m] += s
    for a in range(m):
        s = 0.0
        for j in range(n):
            s += w[b, o_P + a * m + 1 + j] * w[b, o_dq + j]
        w[b, o_Pd + a] = s
    for a in range(m):  # row 0, then column 0 (P[0, 0] takes Pd[0] twice, in that order)
        w[b, o_P + a] += w[b, o_Pd + a]
        w[b, o_P + a * m] += w[b, o_Pd + a]
    s = 0.0
    for j in range(n):
        s += w[b, o_dq + j] * w[b, o_Pd + 1 + j]
    w[b, o_P] += s
    curvature = 0.5 * drift * dist * dist
    w[b, o_P] += curvature * curvature
    g = drift * dist
    grow = g * g
    p2 = prior * prior
    for j in range(1, m):
        d = w[b, o_P + j * m + j]
        w[b, o_P + j * m + j] = d + min(grow, max(p2 - d, 0.0))


@inline
def variance(w, b, o_f, o_v, n):
    """vᵀ P[1:, 1:] v for the n-vector at o_v: the variance of G v (``ErrorFilter.variance``)."""
    m = n + 1
    o_P = o_f + 1 + 3 * m
    q = 0.0
    for a in range(n):
        s = 0.0
        for c in range(n):
            s += w[b, o_P + (1 + a) * m + 1 + c] * w[b, o_v + c]
        q += w[b, o_v + a] * s
    return q


@inline
def update(w, b, o_f, z0, z1, z2, noise, n, o_k, o_AP):
    """One measured error into the filter at o_f; returns the gain (``ErrorFilter.update``).

    Scratch: o_k (m) and o_AP (2m: P's row 0 and AP's column 0).
    """
    m = n + 1
    R = noise * noise
    o_th = o_f + 1
    o_P = o_th + 3 * m
    if w[b, o_f] == 0.0:
        w[b, o_th] = z0
        w[b, o_th + m] = z1
        w[b, o_th + 2 * m] = z2
        for a in range(m):
            w[b, o_P + a] = 0.0
            w[b, o_P + a * m] = 0.0
        w[b, o_P] = R
        w[b, o_f] = 1.0
        return 1.0
    s = w[b, o_P] + R
    if not (s > 0.0 and math.isfinite(s)):
        return 0.0
    for a in range(m):
        w[b, o_k + a] = w[b, o_P + a * m] / s
    d0 = z0 - w[b, o_th]
    d1 = z1 - w[b, o_th + m]
    d2 = z2 - w[b, o_th + 2 * m]
    for a in range(m):
        k = w[b, o_k + a]
        w[b, o_th + a] += d0 * k
        w[b, o_th + m + a] += d1 * k
        w[b, o_th + 2 * m + a] += d2 * k
    # Joseph form, as the reference: AP = P - k P[0]; P = AP - AP[:, 0] kᵀ + R k kᵀ; then
    # the mean of P and Pᵀ. One pass over the pairs (a, c), c >= a: the entries of both are
    # made from P[a, c], P[c, a] and the old row and column 0 (kept in o_AP first), each by
    # the reference's operations in its order, so no m×m temporary is needed.
    o_r0 = o_AP  # P's row 0
    o_c0 = o_AP + m  # AP's column 0: P[a, 0] - k_a P[0, 0]
    p00 = w[b, o_P]
    for a in range(m):
        w[b, o_r0 + a] = w[b, o_P + a]
        w[b, o_c0 + a] = w[b, o_P + a * m] - w[b, o_k + a] * p00
    for a in range(m):
        ka = w[b, o_k + a]
        ra = w[b, o_r0 + a]
        ca = w[b, o_c0 + a]
        o_a = o_P + a * m
        w[b, o_a + a] = ((w[b, o_a + a] - ka * ra) - ca * ka) + R * (ka * ka)
        for c in range(a + 1, m):
            kc = w[b, o_k + c]
            kk = R * (ka * kc)
            o_ca = o_P + c * m + a
            upper = ((w[b, o_a + c] - ka * w[b, o_r0 + c]) - ca * kc) + kk
            lower = ((w[b, o_ca] - kc * ra) - w[b, o_c0 + c] * ka) + kk
            v = 0.5 * (upper + lower)
            w[b, o_a + c] = v
            w[b, o_ca] = v
    return w[b, o_k]
