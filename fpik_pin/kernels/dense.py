"""Small dense factorizations in a workspace row, compiled: what the 6×n task system needs.

The Jacobian solvers' kernels (:mod:`fpik_pin.kernels.task` builds their 6×n system H, y)
solve it with these: an LQ factorization H = L Qr (two Gram-Schmidt passes), bounds on the
singular values of L, a triangular solve and the product Qᵀz, the one-sided Jacobi SVD of the
6×6 L and its cut solve (:mod:`fpik_pin.kernels.jacobi`; only when the bound says a singular
value may be cut: :func:`min_norm`), a Cholesky factorization and solve of a small symmetric
positive definite matrix, and the smallest eigenvalue of a 6×6 symmetric positive
semidefinite one (σ_min² of H from G = H Hᵀ: :func:`smallest_eigenvalue`). Written out for
6×6 (or m×m) matrices, they beat numba's LAPACK calls
(``np.linalg.svd`` of a 12×8 matrix about 20 µs, ``solve`` of an 8×8 about 1.5 µs;
benchmarks/run.py measures both). Matrices live row-major at offsets into row b of the
workspace (see :mod:`fpik_pin.kernels.common`).
"""

from __future__ import annotations

import math

from fpik_pin.kernels.common import dot, inline
from fpik_pin.kernels.jacobi import jacobi_smallest_eigenvalue, jacobi_svd_n, smallest, svd_solve
from fpik_pin.kernels.narrow import damped_norm_narrow, min_norm_narrow

#: Subspace iteration steps at most before :func:`smallest_eigenvalue` falls back to Jacobi
#: (each gains the factor (λ_min / λ_3)² on its estimate).
EIG_ITERATIONS = 24
#: :func:`smallest_eigenvalue`'s tolerances, times trace G: the shift that makes a singular G
#: factor (above the factor's rounding), the fall of the estimate in one step that ends the
#: iteration, and the certificate's margin (λ_min within it under the Rayleigh quotient).
EIG_SHIFT = 16 * 2.0**-52
EIG_SETTLE = 2.0**-52
EIG_MARGIN = 4 * 2.0**-52
#: :func:`smallest_eigenvalue`'s scratch at o_x: two pairs of 6-vectors, C⁻¹ and M (36 each).
EIG_SCRATCH = 96


@inline
def lq(w, b, o_H, n, o_L, o_Q):
    """H = L Q: L 6×6 lower triangular at o_L, Q 6×n orthonormal rows at o_Q (H kept).

    Two Gram-Schmidt passes per row; a row that vanishes exactly gets a zero row of Q.
    """
    for x in range(36):
        w[b, o_L + x] = 0.0
    for i in range(6):
        o_qi = o_Q + i * n
        for x in range(n):
            w[b, o_qi + x] = w[b, o_H + i * n + x]
        for _ in range(2):
            for j in range(i):
                o_qj = o_Q + j * n
                c = dot(w, b, o_qj, o_qi, n)
                w[b, o_L + 6 * i + j] += c
                for x in range(n):
                    w[b, o_qi + x] -= c * w[b, o_qj + x]
        nrm = math.sqrt(dot(w, b, o_qi, o_qi, n))
        w[b, o_L + 7 * i] = nrm
        inv = 1.0 / nrm if nrm > 0.0 else 0.0
        for x in range(n):
            w[b, o_qi + x] *= inv


@inline
def singular_bounds(w, b, o_L, o_Li):
    """(lower bound of σ_min, upper bound of σ_max) of the lower-triangular 6×6 L.

    σ_min = 1/|L⁻¹|₂ ≥ 1/|L⁻¹|_F and σ_max ≤ |L|_F; L⁻¹ is written at o_Li. A zero on L's
    diagonal gives (0, |L|_F).
    """
    fro = dot(w, b, o_L, o_L, 36)
    for i in range(6):
        if w[b, o_L + 7 * i] == 0.0:
            return 0.0, math.sqrt(fro)
    inv = 0.0
    for c in range(6):  # column c of L⁻¹ by forward substitution
        for i in range(6):
            if i < c:
                w[b, o_Li + 6 * i + c] = 0.0
                continue
            s = 1.0 if i == c else 0.0
            for j in range(c, i):
                s -= w[b, o_L + 6 * i + j] * w[b, o_Li + 6 * j + c]
            v = s / w[b, o_L + 7 * i]
            w[b, o_Li + 6 * i + c] = v
            inv += v * v
    if not math.isfinite(inv) or inv == 0.0:
        return 0.0, math.sqrt(fro)
    return 1.0 / math.sqrt(inv), math.sqrt(fro)


@inline
def lower_solve(w, b, o_L, o_y, o_z):
    """Forward substitution: z = L⁻¹ y for the lower-triangular 6×6 L (nonzero diagonal)."""
    for i in range(6):
        s = w[b, o_y + i]
        for j in range(i):
            s -= w[b, o_L + 6 * i + j] * w[b, o_z + j]
        w[b, o_z + i] = s / w[b, o_L + 7 * i]


@inline
def transpose_product(w, b, o_A, m, n, o_z, o_x):
    """The product x = Aᵀ z for the m×n A at o_A (Q 6×n here, CGLS's 12×n).

    Each x_j is summed from 0 over the rows in order, in a register: the same sums as adding
    row by row into x, without a load and a store of x_j per row.
    """
    for x in range(n):
        s = 0.0
        for i in range(m):
            s += w[b, o_z + i] * w[b, o_A + i * n + x]
        w[b, o_x + x] = s


@inline
def jacobi_svd(w, b, o_L, o_X, o_V, o_s):
    """:func:`jacobi_svd_n` of the 6×6 L (X and V 6×6 at o_X and o_V, the σ_j at o_s)."""
    jacobi_svd_n(w, b, o_L, 6, o_X, o_V, o_s)


@inline
def cholesky_factor(w, b, o_A, m):
    """A = L Lᵀ in place (L below the diagonal, on it), for a symmetric m×m A.

    Returns False when a pivot is not positive (A not numerically positive definite).
    """
    for j in range(m):
        s = w[b, o_A + m * j + j]
        for k in range(j):
            s -= w[b, o_A + m * j + k] * w[b, o_A + m * j + k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        w[b, o_A + m * j + j] = d
        for i in range(j + 1, m):
            s = w[b, o_A + m * i + j]
            for k in range(j):
                s -= w[b, o_A + m * i + k] * w[b, o_A + m * j + k]
            w[b, o_A + m * i + j] = s / d
    return True


@inline
def cholesky_solve(w, b, o_A, m, o_r, o_x):
    """The solve x = A⁻¹ r for a symmetric positive definite m×m A (factored in place: L below).

    Returns False when a pivot is not positive (A not numerically positive definite).
    """
    if not cholesky_factor(w, b, o_A, m):
        return False
    for i in range(m):
        s = w[b, o_r + i]
        for k in range(i):
            s -= w[b, o_A + m * i + k] * w[b, o_x + k]
        w[b, o_x + i] = s / w[b, o_A + m * i + i]
    for i in range(m - 1, -1, -1):
        s = w[b, o_x + i]
        for k in range(i + 1, m):
            s -= w[b, o_A + m * k + i] * w[b, o_x + k]
        w[b, o_x + i] = s / w[b, o_A + m * i + i]
    return True


@inline
def _svd_scratch(o_s, n):
    """The offsets of :func:`min_norm`'s scratch at o_s: Q (6n), L, L⁻¹, U, V (36 each), σ, z."""
    o_L = o_s + 6 * n
    o_sg = o_L + 4 * 36
    return o_s, o_L, o_L + 36, o_L + 72, o_L + 108, o_sg, o_sg + 6


@inline
def min_norm(w, b, o_H, o_y, n, keep_rel, keep_abs, o_x, o_s):
    """The solve x = pinv(H) y, singular values cut by :func:`svd_solve`'s rule: (rank, σ_min, fast).

    The fast path (LQ and a triangular solve) when the bound on σ_min shows nothing is cut,
    else the Jacobi SVD of L. σ_min is exact on the SVD path and a lower bound on the fast
    path. With n < 6 joints H is tall: :func:`~fpik_pin.kernels.narrow.min_norm_narrow`'s QR of
    its columns. Scratch at o_s: 6n + 4·36 + 12.
    """
    if n < 6:
        return min_norm_narrow(w, b, o_H, o_y, n, keep_rel, keep_abs, o_x, o_s)
    o_Q, o_L, o_Li, o_X, o_V, o_sg, o_z = _svd_scratch(o_s, n)
    lq(w, b, o_H, n, o_L, o_Q)
    lo, hi = singular_bounds(w, b, o_L, o_Li)
    if lo > 0.0 and lo > keep_rel * hi and lo >= keep_abs:
        lower_solve(w, b, o_L, o_y, o_z)
        transpose_product(w, b, o_Q, 6, n, o_z, o_x)
        return 6, lo, True
    jacobi_svd(w, b, o_L, o_X, o_V, o_sg)
    rank = svd_solve(w, b, o_X, o_V, o_sg, o_y, keep_rel, keep_abs, o_z, 0.0, 6)
    transpose_product(w, b, o_Q, 6, n, o_z, o_x)
    return rank, smallest(w, b, o_sg, 6), False


@inline
def damped_norm(w, b, o_H, o_y, n, keep_rel, damping, o_x, o_s):
    """The solve x = Hᵀ (H Hᵀ + damping I)⁻¹ y from the SVD of H, singular values cut.

    For a damping that may be as small as rounding, where H Hᵀ + damping I has no Cholesky
    factor at a singular H: Σ v σ (uᵀ y) / (σ² + damping) over σ > keep_rel · σ_max (with
    n < 6 joints from R's SVD, :mod:`fpik_pin.kernels.narrow`). Scratch at o_s: as
    :func:`min_norm`'s.
    """
    if n < 6:
        damped_norm_narrow(w, b, o_H, o_y, n, keep_rel, damping, o_x, o_s)
        return
    o_Q, o_L, _, o_X, o_V, o_sg, o_z = _svd_scratch(o_s, n)
    lq(w, b, o_H, n, o_L, o_Q)
    jacobi_svd(w, b, o_L, o_X, o_V, o_sg)
    svd_solve(w, b, o_X, o_V, o_sg, o_y, keep_rel, 0.0, o_z, damping, 6)
    transpose_product(w, b, o_Q, 6, n, o_z, o_x)


@inline
def _shifted_cholesky(w, b, o_G, o_C, shift):
    """The Cholesky factor of G - shift · I (6×6) at o_C; False when it has none."""
    for x in range(36):
        w[b, o_C + x] = w[b, o_G + x]
    for r in range(6):
        w[b, o_C + 7 * r] -= shift
    return cholesky_factor(w, b, o_C, 6)


@inline
def _orthonormal_pair(w, b, o_Y, o_X):
    """X = the two 6-vectors at o_Y orthonormalized (Gram-Schmidt, twice for the second)."""
    inv = 1.0 / math.sqrt(dot(w, b, o_Y, o_Y, 6))
    for i in range(6):
        w[b, o_X + i] = w[b, o_Y + i] * inv
        w[b, o_X + 6 + i] = w[b, o_Y + 6 + i]
    for _ in range(2):
        c = dot(w, b, o_X, o_X + 6, 6)
        for i in range(6):
            w[b, o_X + 6 + i] -= c * w[b, o_X + i]
    inv = 1.0 / math.sqrt(dot(w, b, o_X + 6, o_X + 6, 6))
    for i in range(6):
        w[b, o_X + 6 + i] *= inv


@inline
def smallest_eigenvalue(w, b, o_G, o_C, o_x):
    """λ_min of the symmetric positive semidefinite 6×6 G, to about eps · trace G (G kept).

    σ_min² of H for G = H Hᵀ, without an SVD. Subspace iteration with two vectors on
    M = (G + τI)⁻¹, formed from the Cholesky factor (τ = EIG_SHIFT · trace G, so that a
    singular G factors), from the unit vectors of M's two largest diagonal entries: the
    larger Ritz value of M converges at the rate (λ_min / λ_3)², so a close second
    eigenvalue costs nothing. It ends when the estimate of λ_min falls by less than
    EIG_SETTLE · trace G in a step. ρ, the smaller Ritz value of G on the last pair (≥ λ_min),
    is kept when G - (ρ - EIG_MARGIN · trace G) I has a Cholesky factor too: then λ_min lies
    in that margin under ρ (to rounding). Otherwise (three close eigenvalues) cyclic Jacobi
    on G. Non-finite G: NaN. Scratch: 36 at o_C, EIG_SCRATCH at o_x.
    """
    tr = 0.0
    for r in range(6):
        tr += w[b, o_G + 7 * r]
    if not math.isfinite(tr):
        return math.nan
    if tr <= 0.0:  # positive semidefinite with a zero trace: G = 0
        return 0.0
    tau = EIG_SHIFT * tr
    o_X = o_x  # the pair, 6 each
    o_Y = o_X + 12
    o_N = o_Y + 12  # C⁻¹
    o_M = o_N + 36
    settled = False
    if _shifted_cholesky(w, b, o_G, o_C, -tau):
        # M = C⁻ᵀ C⁻¹: matrix-vector products per step instead of dependent substitutions.
        for c in range(6):
            for i in range(c, 6):
                s = 1.0 if i == c else 0.0
                for j in range(c, i):
                    s -= w[b, o_C + 6 * i + j] * w[b, o_N + 6 * j + c]
                w[b, o_N + 6 * i + c] = s / w[b, o_C + 7 * i]
        j1 = j2 = -1
        for r in range(6):
            for c in range(r + 1):
                s = 0.0
                for k in range(r, 6):
                    s += w[b, o_N + 6 * k + r] * w[b, o_N + 6 * k + c]
                w[b, o_M + 6 * r + c] = s
                w[b, o_M + 6 * c + r] = s
            if j1 < 0 or w[b, o_M + 7 * r] > w[b, o_M + 7 * j1]:
                j1, j2 = r, j1
            elif j2 < 0 or w[b, o_M + 7 * r] > w[b, o_M + 7 * j2]:
                j2 = r
        for i in range(12):
            w[b, o_X + i] = 0.0
        w[b, o_X + j1] = 1.0
        w[b, o_X + 6 + j2] = 1.0
        estimate = math.inf
        for _ in range(EIG_ITERATIONS):
            # Y = M X and T = Xᵀ M X (2×2): T's larger eigenvalue estimates 1 / (λ_min + τ).
            t11 = t12 = t22 = 0.0
            for i in range(6):
                y1 = y2 = 0.0
                for k in range(6):
                    y1 += w[b, o_M + 6 * i + k] * w[b, o_X + k]
                    y2 += w[b, o_M + 6 * i + k] * w[b, o_X + 6 + k]
                w[b, o_Y + i] = y1
                w[b, o_Y + 6 + i] = y2
                t11 += w[b, o_X + i] * y1
                t12 += w[b, o_X + i] * y2
                t22 += w[b, o_X + 6 + i] * y2
            last = estimate
            estimate = 1.0 / (0.5 * (t11 + t22) + math.hypot(0.5 * (t11 - t22), t12)) - tau
            _orthonormal_pair(w, b, o_Y, o_X)
            if last - estimate <= EIG_SETTLE * tr:
                settled = True
                break
    if settled:
        # The smaller eigenvalue of Xᵀ G X (2×2).
        a = c = g = 0.0
        for i in range(6):
            g1 = dot(w, b, o_G + 6 * i, o_X, 6)
            g2 = dot(w, b, o_G + 6 * i, o_X + 6, 6)
            a += w[b, o_X + i] * g1
            c += w[b, o_X + 6 + i] * g2
            g += w[b, o_X + i] * g2
        rho = 0.5 * (a + c) - math.hypot(0.5 * (a - c), g)
        if _shifted_cholesky(w, b, o_G, o_C, rho - EIG_MARGIN * tr):
            return max(rho, 0.0)
    for x in range(36):
        w[b, o_C + x] = w[b, o_G + x]
    return max(jacobi_smallest_eigenvalue(w, b, o_C), 0.0)
