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
def krylov_size(n, sweeps):
    """Length of the store :func:`cgls` keeps its Krylov space in (``solvers.cgls.Krylov``)."""
    return 3 + (2 * sweeps + 1) + (sweeps + 1) * n + sweeps * 12


@inline
def _krylov_offsets(o_kr, n, sweeps):
    """The store's parts: (γ_k, α_k, s_k (n each), A p_k (12 each)).

    Before them: the counts of γ_k and α_k kept (o_kr, o_kr + 1) and |A|_F² (o_kr + 2).
    """
    o_g = o_kr + 3
    o_a = o_g + sweeps + 1
    o_sk = o_a + sweeps
    return o_g, o_a, o_sk, o_sk + (sweeps + 1) * n


@inline
def _keep_residual(w, b, o_kr, n, sweeps, o_s, gamma):
    o_g, _, o_sk, _ = _krylov_offsets(o_kr, n, sweeps)
    k = int(w[b, o_kr])
    w[b, o_g + k] = gamma
    for j in range(n):
        w[b, o_sk + k * n + j] = w[b, o_s + j]
    w[b, o_kr] = k + 1.0


@inline
def _keep_step(w, b, o_kr, m, n, sweeps, alpha, o_Ap):
    _, o_a, _, o_ak = _krylov_offsets(o_kr, n, sweeps)
    k = int(w[b, o_kr + 1])
    w[b, o_a + k] = alpha
    for r in range(m):
        w[b, o_ak + 12 * k + r] = w[b, o_Ap + r]
    w[b, o_kr + 1] = k + 1.0


@inline
def _atol2(norm2, n, shift, atol):
    """atol² |Ā|_F² for Ā = [A; λ I] (``solvers.cgls._atol2``)."""
    return atol * atol * (norm2 + n * shift)


@inline
def cgls(
    w, b, o_A, o_rhs, m, n, sweeps, floor, radius, rtol, atol, o_y, o_r, o_s, o_p, o_Ap, shift,
    rest, o_kr,
):  # fmt: skip
    """CGLS from y = 0 for min |A y - rhs|² + shift |y|² into o_y (``solvers.cgls.cgls``).

    A is m×n at o_A; ``rest`` is the residual's square outside its rows. rhs is kept unless
    o_rhs is o_r. o_kr >= 0: the Krylov space is kept there (:func:`krylov_size`, for
    ``sweeps``). Returns the sweeps run.
    """
    rr = _start(w, b, o_rhs, o_y, o_r, m, n, rest)
    gamma = _normal_residual(w, b, o_A, m, n, o_r, o_s, o_y, shift)
    for j in range(n):
        w[b, o_p + j] = w[b, o_s + j]
    gamma0 = gamma
    norm2 = dot(w, b, o_A, o_A, m * n)
    if o_kr >= 0:
        w[b, o_kr] = 0.0
        w[b, o_kr + 1] = 0.0
        w[b, o_kr + 2] = norm2
        _keep_residual(w, b, o_kr, n, sweeps, o_s, gamma)
    atol2 = _atol2(norm2, n, shift, atol)
    yy = 0.0  # |y|², kept for the shifted system's |r̄|²
    done = 0
    while done < sweeps:
        if _stop(gamma, gamma0, rr, floor, rtol, atol2, shift, yy):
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
        if o_kr >= 0:
            _keep_step(w, b, o_kr, m, n, sweeps, alpha, o_Ap)
        done += 1
        boundary, yy, rr = _advance(w, b, o_y, o_p, o_r, o_Ap, m, n, alpha, radius, yy, rest)
        if boundary:
            break
        gnew = _normal_residual(w, b, o_A, m, n, o_r, o_s, o_y, shift)
        if o_kr >= 0:
            _keep_residual(w, b, o_kr, n, sweeps, o_s, gnew)
        beta = gnew / gamma
        for j in range(n):
            w[b, o_p + j] = w[b, o_s + j] + beta * w[b, o_p + j]
        gamma = gnew
    return done


@inline
def _start(w, b, o_rhs, o_y, o_r, m, n, rest):
    """Starts from y = 0 and r = rhs; returns |r|² + rest."""
    for j in range(n):
        w[b, o_y + j] = 0.0
    rr = 0.0
    for r in range(m):
        v = w[b, o_rhs + r]
        w[b, o_r + r] = v
        rr += v * v
    return rr + rest


@inline
def _stop(gamma, gamma0, rr, floor, rtol, atol2, shift, yy):
    """Whether CGLS stops at normal residual² gamma and residual² rr (with the rest)."""
    if gamma <= rtol * gamma0 or gamma == 0.0 or rr <= floor:
        return True
    return gamma <= atol2 * (rr + shift * yy if shift > 0.0 else rr)


@inline
def _advance(w, b, o_y, o_p, o_r, o_Ap, m, n, alpha, radius, yy, rest):
    """The step y += α p, r -= α A p; returns (stopped on the boundary, |y|², |r|² + rest).

    Where y would leave the ball |y| ≤ radius it goes to its boundary instead. Each pass over
    a vector also sums what the next test needs (the same sums, in order).
    """
    yy_next = 0.0
    for j in range(n):
        v = w[b, o_y + j] + alpha * w[b, o_p + j]
        yy_next += v * v
    if yy_next > radius * radius:
        _to_boundary(w, b, o_y, o_p, n, radius, yy)
        return True, yy, 0.0
    for j in range(n):
        w[b, o_y + j] = w[b, o_y + j] + alpha * w[b, o_p + j]
    rr = 0.0
    for r in range(m):
        v = w[b, o_r + r] - alpha * w[b, o_Ap + r]
        w[b, o_r + r] = v
        rr += v * v
    return False, yy_next, rr + rest


@inline
def _to_boundary(w, b, o_y, o_p, n, radius, yy):
    """Moves y along p to the sphere |y| = radius (τ ≥ 0; |y|² = yy): Steihaug's stop."""
    pp = yp = 0.0
    for j in range(n):
        pj = w[b, o_p + j]
        pp += pj * pj
        yp += w[b, o_y + j] * pj
    tau = (-yp + math.sqrt(max(yp * yp + pp * (radius * radius - yy), 0.0))) / pp
    for j in range(n):
        w[b, o_y + j] += tau * w[b, o_p + j]


@inline
def cgls_shifted(
    w, b, o_A, o_rhs, m, n, sweeps, floor, radius, rtol, atol, o_y, o_r, o_s, o_p, o_Ap, shift,
    rest, o_kr,
):  # fmt: skip
    """:func:`cgls` with ``shift`` from the Krylov space an unshifted one kept at o_kr.

    The twin of ``solvers.cgls.cgls_shifted`` (multi-shift CG; the direct shifted solve where
    the space kept ends first). o_p and o_Ap receive the shifted p and A p.
    """
    o_g, o_a, o_sk, o_ak = _krylov_offsets(o_kr, n, sweeps)
    n_gamma = int(w[b, o_kr])
    n_alpha = int(w[b, o_kr + 1])
    rr = _start(w, b, o_rhs, o_y, o_r, m, n, rest)
    gamma0 = w[b, o_g]
    atol2 = _atol2(w[b, o_kr + 2], n, shift, atol)
    yy = 0.0
    z_prev = z = a_prev = 1.0
    b_prev = 0.0
    done = 0
    direct = False
    while done < sweeps:
        k = done
        if k >= n_gamma:
            direct = True
            break
        gamma = z * z * w[b, o_g + k]
        if _stop(gamma, gamma0, rr, floor, rtol, atol2, shift, yy):
            break
        if k >= n_alpha:
            direct = True
            break
        a = w[b, o_a + k]
        if k == 0:
            for j in range(n):
                w[b, o_p + j] = w[b, o_sk + j]
            for r in range(m):
                w[b, o_Ap + r] = w[b, o_ak + r]
        else:
            b_prev = w[b, o_g + k] / w[b, o_g + k - 1]
            bs = (z / z_prev) ** 2 * b_prev
            for j in range(n):
                w[b, o_p + j] = z * w[b, o_sk + k * n + j] + bs * w[b, o_p + j]
            for r in range(m):
                a_s = w[b, o_ak + 12 * k + r] - b_prev * w[b, o_ak + 12 * (k - 1) + r]
                w[b, o_Ap + r] = z * a_s + bs * w[b, o_Ap + r]
        den = a * b_prev * (z_prev - z) + z_prev * a_prev * (1.0 + shift * a)
        if not (den != 0.0 and math.isfinite(den)):
            break
        z_next = z * z_prev * a_prev / den
        alpha = a * z_next / z
        done += 1
        boundary, yy, rr = _advance(w, b, o_y, o_p, o_r, o_Ap, m, n, alpha, radius, yy, rest)
        if boundary:
            break
        z_prev = z
        z = z_next
        a_prev = a
    if direct:
        done = cgls(
            w, b, o_A, o_rhs, m, n, sweeps, floor, radius, rtol, atol, o_y, o_r, o_s, o_p, o_Ap,
            shift, rest, -1,
        )  # fmt: skip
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
