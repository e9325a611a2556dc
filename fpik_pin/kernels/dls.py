"""The damped-least-squares step compiled: twin of :meth:`fpik_pin.solvers.dls.DampedLeastSquaresSolver.step`.

``(ĴᵀĴ + μI)⁻¹ Ĵᵀ ê = Hᵀ (H Hᵀ + μI)⁻¹ y`` on the 6×n form of the weighted system
(:mod:`fpik_pin.kernels.task`): a 6×6 Cholesky solve whatever n. The adaptive damping needs
the smallest singular value only when it may be under the threshold ε, when H Hᵀ − ε² I has
no Cholesky factor; then σ_min² is the smallest eigenvalue of H Hᵀ (a subspace iteration,
:func:`fpik_pin.kernels.dense.smallest_eigenvalue`), to about eps · |H|² where the
reference's SVD of Ĵ has σ_min to eps · |H|: the difference in μ is about
eps · μ_max |H|² / ε². The error-bounded damping takes min(μ, |ê|²) after that, ê = F½ (x^N - f)
summed in index order; where |ê|² is the smaller, the step is solved from the SVD of L, its
singular values below rounding cut, as the reference does. With fewer than six joints the
task rank's σ is the n-th (the smallest eigenvalue of Hᵀ H, padded to 6×6) and H is tall:
the error-bounded step takes :mod:`fpik_pin.kernels.narrow`'s QR. ``par``: head [gain, mu,
adaptive, sigma_threshold, mu_max, error_damping]; ``st``: scratch only. Diagnostic: μ.
"""

from __future__ import annotations

import math

from fpik_pin.kernels.common import T_DIAG, T_NDIAG, jit, run_offsets
from fpik_pin.kernels.dense import (
    cholesky_factor,
    cholesky_solve,
    damped_norm,
    smallest_eigenvalue,
)
from fpik_pin.kernels.narrow import padded_gram
from fpik_pin.kernels.task import PAR_SF, TASK_ROWS, reduced_system, scratch_size

DIAG_KEYS: tuple[str, ...] = ("mu",)
#: The error-bounded damping's solve keeps the singular values of Ĵ (12 × n) above
#: RCOND · max(12, n) · σ_max (numpy's pinv cut; the reference's too).
RCOND = 1e-15


def state_size(n: int) -> int:
    """Length of ``st`` for n joints."""
    return scratch_size(n)


@jit
def core(w, b, t, J6w, Rj, pj, k, i):
    """Iteration i of run b at grid point k (see :mod:`fpik_pin.kernels.common`)."""
    n, o_q, o_qn, o_xm, o_xt, o_p = run_offsets(t, b, k)
    # G (6×6), z (6) and C (6×6) sit between x and the scratch.
    o_sw, o_H, o_y, o_x, o_s = reduced_system(J6w, Rj, pj, w, b, t, k, n, 36 + 6 + 36)
    o_G = o_x + n
    o_z = o_G + 36
    o_C = o_z + 6
    for r in range(6):
        for c in range(r + 1):
            s = 0.0
            for x in range(n):
                s += w[b, o_H + r * n + x] * w[b, o_H + c * n + x]
            w[b, o_G + 6 * r + c] = s
            w[b, o_G + 6 * c + r] = s
    mu = w[b, o_p + 1]
    if w[b, o_p + 2] != 0.0:
        eps = w[b, o_p + 3]
        # The matrix whose smallest eigenvalue is the task rank's σ², 6×6: H Hᵀ, or with
        # fewer joints than task rows (H Hᵀ singular, the n-th σ wanted) Hᵀ H padded with
        # its trace on the diagonal (no smaller than its largest eigenvalue).
        o_A, o_t = o_G, o_s  # the matrix, and the eigenvalue's scratch
        if n < TASK_ROWS:
            o_A, o_t = o_s, o_s + 36
            padded_gram(w, b, o_H, n, o_A)
        for x in range(36):
            w[b, o_C + x] = w[b, o_A + x]
        for r in range(6):
            w[b, o_C + 7 * r] -= eps * eps
        # A - ε² I positive definite: σ_min > ε, no damping to add and nothing to pay for.
        if not cholesky_factor(w, b, o_C, 6):
            smin2 = smallest_eigenvalue(w, b, o_A, o_C, o_t)  # σ_min² (NaN: H not finite)
            if smin2 < eps * eps:
                mu = mu + (1.0 - smin2 / (eps * eps)) * w[b, o_p + 4]
    bounded = False  # the error bound set μ
    if w[b, o_p + 5] != 0.0:
        o_sf = o_p + PAR_SF
        ee = 0.0
        for j in range(12):
            e = w[b, o_sf + j] * (w[b, o_xt + j] - w[b, o_xm + j])
            ee += e * e
        if 0.0 < ee < mu:
            mu = ee
            bounded = True
    if bounded:
        # μ may be at rounding's level, where H Hᵀ + μ I of a singular H has no Cholesky
        # factor (the step was NaN where the reference's SVD converged): the SVD, cut.
        damped_norm(w, b, o_H, o_y, n, RCOND * max(12, n), mu, o_x, o_s)
    else:
        for r in range(6):
            w[b, o_G + 7 * r] += mu
        if not cholesky_solve(w, b, o_G, 6, o_y, o_z):
            for j in range(6):
                w[b, o_z + j] = math.nan
        for x in range(n):
            s = 0.0
            for r in range(6):
                s += w[b, o_H + r * n + x] * w[b, o_z + r]
            w[b, o_x + x] = s
    gain = w[b, o_p]
    for j in range(n):
        w[b, o_qn + j] = w[b, o_q + j] + gain * (w[b, o_sw + j] * w[b, o_x + j])
    w[b, t[b, T_DIAG] + t[b, T_NDIAG] * i] = mu
