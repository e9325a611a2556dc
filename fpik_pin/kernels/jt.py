"""The Jacobian-transpose step compiled: twin of :meth:`fpik_pin.solvers.jt.JacobianTransposeSolver.step`.

``q ← q + gain · W J̆ᵀ F (x^N - f(q))``, the projection made from the 6×n joint Jacobians
(:func:`fpik_pin.kernels.common.project`). ``par``: :func:`fpik_pin.kernels.task.pack` with
head [gain]; ``st``: scratch only.
"""

from __future__ import annotations

from fpik_pin.kernels.common import (
    T_OFF,
    T_ST,
    jit,
    project,
    run_offsets,
)
from fpik_pin.kernels.task import frame, offsets, scratch_size

DIAG_KEYS: tuple[str, ...] = ()


def state_size(n: int) -> int:
    """Length of ``st`` for n joints."""
    return scratch_size(n)


@jit
def core(w, b, t, J6w, Rj, pj, k, i):
    """Iteration i of run b at grid point k (see :mod:`fpik_pin.kernels.common`)."""
    n, o_q, o_qn, o_xm, o_xt, o_p = run_offsets(t, b, k)
    _, _, o_F, o_W = offsets(w, b, t, n)
    o_xn = t[b, T_ST]
    o_lin = o_xn + 12
    o_d = o_lin + 3 * n
    o_g = o_d + 12
    frame(J6w, Rj, pj, w, b, t[b, T_OFF], o_xn, o_lin, n)
    for x in range(12):
        w[b, o_d + x] = w[b, o_xt + x] - w[b, o_xm + x]
    project(J6w, w, b, o_lin, o_xn, o_F, o_d, o_g, n)
    gain = w[b, o_p]
    for j in range(n):
        w[b, o_qn + j] = w[b, o_q + j] + gain * w[b, o_W + j] * w[b, o_g + j]
