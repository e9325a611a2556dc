"""The Krylov (CGLS) FPI step compiled: twin of :meth:`fpik_pin.solvers.fpi_krylov.KrylovFPISolver.step`.

The package's one compiled CGLS (:func:`fpik_pin.kernels.cgls.cgls`) on Ĵ = F½ J̆ W½ formed as
12×n (:func:`fpik_pin.kernels.task.jacobian12`), so the iterates follow the reference's.
``par``: head [gain, sweeps, CGLS_RTOL, CGLS_ATOL, CGLS_FLOOR]; ``st``: scratch only. Diagnostic: sweeps
run.
"""

from __future__ import annotations

import math

from fpik_pin.kernels.cgls import cgls
from fpik_pin.kernels.common import T_DIAG, T_NDIAG, T_OFF, T_ST, jit, run_offsets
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
    done = cgls(
        w, b, o_J, o_r, 12, n, int(w[b, o_p + 1]), w[b, o_p + 4], math.inf, w[b, o_p + 2],
        w[b, o_p + 3], o_y, o_r, o_s, o_pp, o_Ap, 0.0, 0.0, -1,
    )  # fmt: skip
    gain = w[b, o_p]
    for j in range(n):
        w[b, o_qn + j] = w[b, o_q + j] + gain * w[b, o_sw + j] * w[b, o_y + j]
    w[b, t[b, T_DIAG] + t[b, T_NDIAG] * i] = done
