"""The Krylov (CGLS) FPI step compiled: twin of :meth:`fpik_pin.solvers.fpi_krylov.KrylovFPISolver.step`.

The same CGLS sweeps as :func:`fpik_pin.solvers.fpi_krylov.cgls`, on Ĵ = F½ J̆ W½ formed as
12×n (:func:`fpik_pin.kernels.task.jacobian12`), so the iterates follow the reference's.
``par``: head [gain, sweeps, tolerance, relative tolerance]; ``st``: scratch only. Diagnostic: sweeps run.
"""

from __future__ import annotations

from fpik_pin.kernels.common import (
    T_DIAG,
    T_NDIAG,
    T_OFF,
    T_ST,
    dot,
    jit,
    run_offsets,
)
from fpik_pin.kernels.task import frame, jacobian12, offsets, scale, scratch_size, weighted_error

DIAG_KEYS: tuple[str, ...] = ("sweeps",)


def state_size(n: int) -> int:
    """Length of ``st`` for n joints."""
    return scratch_size(n)


@jit
def core(w, b, t, J6w, Rj, pj, k, i):
    """Iteration i of run b at grid point k (see :mod:`fpik_pin.kernels.common`)."""
    n, o_q, o_qn, o_xm, o_xt, o_p = run_offsets(t, b, k)
    o_sf, o_sw, _, _ = offsets(w, b, t, n)
    o_xn = t[b, T_ST]
    o_lin = o_xn + 12
    o_r = o_lin + 3 * n
    o_J = o_r + 12
    o_y = o_J + 12 * n
    o_s = o_y + n
    o_pp = o_s + n
    o_Ap = o_pp + n
    frame(J6w, Rj, pj, w, b, t[b, T_OFF], o_xn, o_lin, n)
    jacobian12(J6w, w, b, o_xn, o_lin, o_J, n)
    scale(w, b, o_J, o_sf, o_sw, o_J, n)
    weighted_error(w, b, o_xt, o_xm, o_sf, o_r)
    for j in range(n):
        w[b, o_y + j] = 0.0
        s = 0.0
        for r in range(12):
            s += w[b, o_J + r * n + j] * w[b, o_r + r]
        w[b, o_s + j] = s
        w[b, o_pp + j] = s
    gamma = 0.0
    for j in range(n):
        gamma += w[b, o_s + j] * w[b, o_s + j]
    sweeps = int(w[b, o_p + 1])
    tol = w[b, o_p + 2]
    floor = 0.0  # CGLS_ATOL² |Ĵ|_F²: the normal residual rounding leaves, per |r|²
    for x in range(12 * n):
        floor += w[b, o_J + x] * w[b, o_J + x]
    floor *= w[b, o_p + 3] * w[b, o_p + 3]
    done = 0
    while done < sweeps and gamma >= tol and gamma > floor * dot(w, b, o_r, o_r, 12):
        aa = 0.0
        for r in range(12):
            s = 0.0
            for j in range(n):
                s += w[b, o_J + r * n + j] * w[b, o_pp + j]
            w[b, o_Ap + r] = s
            aa += s * s
        alpha = gamma / aa
        for j in range(n):
            w[b, o_y + j] += alpha * w[b, o_pp + j]
        for r in range(12):
            w[b, o_r + r] -= alpha * w[b, o_Ap + r]
        gnew = 0.0
        for j in range(n):
            s = 0.0
            for r in range(12):
                s += w[b, o_J + r * n + j] * w[b, o_r + r]
            w[b, o_s + j] = s
            gnew += s * s
        beta = gnew / gamma
        for j in range(n):
            w[b, o_pp + j] = w[b, o_s + j] + beta * w[b, o_pp + j]
        gamma = gnew
        done += 1
    gain = w[b, o_p]
    for j in range(n):
        w[b, o_qn + j] = w[b, o_q + j] + gain * w[b, o_sw + j] * w[b, o_y + j]
    w[b, t[b, T_DIAG] + t[b, T_NDIAG] * i] = done
