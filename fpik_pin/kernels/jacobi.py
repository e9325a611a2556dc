"""Jacobi rotations on small square matrices in a workspace row, compiled.

The one-sided Jacobi SVD of an m×m factor (:func:`jacobi_svd_n`: the 6×6 L of
:mod:`fpik_pin.kernels.dense`'s LQ, the n×n R of :mod:`fpik_pin.kernels.narrow`'s QR), the
cut solve from its factors (:func:`svd_solve`) and their smallest σ, and the cyclic Jacobi
eigenvalue sweep of a symmetric 6×6 matrix without vectors (the fallback of
:func:`fpik_pin.kernels.dense.smallest_eigenvalue`); both sweeps take one rotation angle
(:func:`jacobi_rotation`). Matrices live row-major at offsets into row b of the workspace
(see :mod:`fpik_pin.kernels.common`).
"""

from __future__ import annotations

import math

from fpik_pin.kernels.common import inline

#: Jacobi sweeps at most (a 6×6 matrix converges in 5-8).
JACOBI_SWEEPS = 40
#: Columns count as orthogonal when |cos| between them is below this.
JACOBI_TOL = 1e-15


@inline
def jacobi_rotation(app, aqq, apq):
    """(t, c, s): tan, cos and sin of the Jacobi rotation that zeroes apq between app and aqq."""
    zeta = (aqq - app) / (2.0 * apq)
    t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
    c = 1.0 / math.sqrt(1.0 + t * t)
    return t, c, c * t


@inline
def jacobi_svd_n(w, b, o_R, n, o_X, o_V, o_s):
    """One-sided Jacobi SVD of the n×n R: R V = X with orthogonal columns, σ_j = |X[:, j]|.

    X and V (n×n) at o_X and o_V, the σ_j at o_s (in column order, not sorted).
    """
    for x in range(n * n):
        w[b, o_X + x] = w[b, o_R + x]
        w[b, o_V + x] = 0.0
    for j in range(n):
        w[b, o_V + n * j + j] = 1.0
    for _ in range(JACOBI_SWEEPS):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                al = be = ga = 0.0
                for r in range(n):
                    xp = w[b, o_X + n * r + p]
                    xq = w[b, o_X + n * r + q]
                    al += xp * xp
                    be += xq * xq
                    ga += xp * xq
                if ga == 0.0 or abs(ga) <= JACOBI_TOL * math.sqrt(al * be):
                    continue
                rotated = True
                _, c, s = jacobi_rotation(al, be, ga)
                for r in range(n):
                    xp = w[b, o_X + n * r + p]
                    xq = w[b, o_X + n * r + q]
                    w[b, o_X + n * r + p] = c * xp - s * xq
                    w[b, o_X + n * r + q] = s * xp + c * xq
                    vp = w[b, o_V + n * r + p]
                    vq = w[b, o_V + n * r + q]
                    w[b, o_V + n * r + p] = c * vp - s * vq
                    w[b, o_V + n * r + q] = s * vp + c * vq
        if not rotated:
            break
    for j in range(n):
        s = 0.0
        for r in range(n):
            s += w[b, o_X + n * r + j] * w[b, o_X + n * r + j]
        w[b, o_s + j] = math.sqrt(s)


@inline
def svd_solve(w, b, o_X, o_V, o_s, o_y, keep_rel, keep_abs, o_z, damping, m):
    """The solve z = Σ_kept v_j σ_j (u_jᵀ y) / (σ_j² + damping) from :func:`jacobi_svd_n`'s factors.

    For m×m factors (6 from :func:`jacobi_svd`). Returns the rank kept: σ > keep_rel · σ_max
    (the pseudoinverse's rule) and σ ≥ keep_abs (truncation). damping 0: the pseudoinverse's
    1 / σ_j.
    """
    smax = 0.0
    for j in range(m):
        smax = max(smax, w[b, o_s + j])
    for i in range(m):
        w[b, o_z + i] = 0.0
    rank = 0
    for j in range(m):
        sj = w[b, o_s + j]
        if not (sj > keep_rel * smax and sj >= keep_abs) or sj == 0.0:
            continue
        rank += 1
        c = 0.0
        for r in range(m):
            c += w[b, o_X + m * r + j] * w[b, o_y + r]
        c = c / (sj * sj + damping)
        for i in range(m):
            w[b, o_z + i] += c * w[b, o_V + m * i + j]
    return rank


@inline
def smallest(w, b, o_s, m):
    """The smallest of m σ."""
    s = w[b, o_s]
    for j in range(1, m):
        s = min(s, w[b, o_s + j])
    return s


@inline
def jacobi_smallest_eigenvalue(w, b, o_A):
    """The smallest eigenvalue of the symmetric 6×6 A by cyclic Jacobi rotations (A overwritten).

    No eigenvectors: each rotation zeroes A[p, q] and turns rows and columns p, q of A. The
    eigenvalues are A's diagonal at the end, to about eps · |A| absolute.
    """
    for _ in range(JACOBI_SWEEPS):
        rotated = False
        for p in range(5):
            for q in range(p + 1, 6):
                apq = w[b, o_A + 6 * p + q]
                app = w[b, o_A + 7 * p]
                aqq = w[b, o_A + 7 * q]
                if apq == 0.0 or abs(apq) <= JACOBI_TOL * math.sqrt(abs(app * aqq)):
                    continue
                rotated = True
                t, c, s = jacobi_rotation(app, aqq, apq)
                w[b, o_A + 7 * p] = app - t * apq
                w[b, o_A + 7 * q] = aqq + t * apq
                w[b, o_A + 6 * p + q] = 0.0
                w[b, o_A + 6 * q + p] = 0.0
                for r in range(6):
                    if r != p and r != q:
                        arp = w[b, o_A + 6 * r + p]
                        arq = w[b, o_A + 6 * r + q]
                        ap = c * arp - s * arq
                        aq = s * arp + c * arq
                        w[b, o_A + 6 * r + p] = ap
                        w[b, o_A + 6 * p + r] = ap
                        w[b, o_A + 6 * r + q] = aq
                        w[b, o_A + 6 * q + r] = aq
        if not rotated:
            break
    m = w[b, o_A]
    for j in range(1, 6):
        m = min(m, w[b, o_A + 7 * j])
    return m


__all__ = [
    "JACOBI_SWEEPS",
    "JACOBI_TOL",
    "jacobi_rotation",
    "jacobi_smallest_eigenvalue",
    "jacobi_svd_n",
    "smallest",
    "svd_solve",
]
