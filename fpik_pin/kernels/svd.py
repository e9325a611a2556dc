"""The truncated-SVD step compiled: twin of :meth:`fpik_pin.solvers.svd.TruncatedSVDSolver.step`.

Singular values of F½ J̆ W½ below ``threshold`` are dropped, the rest inverted, on the 6×n
form of the system (:mod:`fpik_pin.kernels.task`). ``par``: head [gain, threshold];
``st``: scratch only. Diagnostic: the rank kept.
"""

from __future__ import annotations

from fpik_pin.kernels.common import T_DIAG, T_NDIAG, T_OFF, T_Q, T_QN, T_ST, T_TARGETS, T_XM, jit
from fpik_pin.kernels.task import frame, min_norm, offsets, reduce, scratch_size, weighted_error

DIAG_KEYS: tuple[str, ...] = ("rank",)
#: Smallest threshold the kernel takes (J̆'s structural zero singular values lie far below).
MIN_THRESHOLD = 1e-10


def state_size(n: int) -> int:
    """Length of ``st`` for n joints."""
    return scratch_size(n)


@jit
def core(w, b, t, J6w, Rj, pj, k, i):
    """Iteration i of run b at grid point k (see :mod:`fpik_pin.kernels.common`)."""
    n = t[b, 0]
    o_q = t[b, T_Q]
    o_qn = t[b, T_QN]
    o_xm = t[b, T_XM]
    o_xt = t[b, T_TARGETS] + 12 * k
    o_p = t[b, 5]
    o_sf, o_sw, _, _ = offsets(w, b, t, n)
    o_xn = t[b, T_ST]
    o_lin = o_xn + 12
    o_e = o_lin + 3 * n
    o_H = o_e + 12
    o_y = o_H + 6 * n
    o_x = o_y + 6
    o_s = o_x + n
    frame(J6w, Rj, pj, w, b, t[b, T_OFF], o_xn, o_lin, n)
    weighted_error(w, b, o_xt, o_xm, o_sf, o_e)
    reduce(J6w, w, b, o_xn, o_lin, o_sf, o_sw, o_e, n, o_H, o_y, o_s)
    rank, _, _ = min_norm(w, b, o_H, o_y, n, 0.0, w[b, o_p + 1], o_x, o_s)
    gain = w[b, o_p]
    for j in range(n):
        w[b, o_qn + j] = w[b, o_q + j] + gain * (w[b, o_sw + j] * w[b, o_x + j])
    w[b, t[b, T_DIAG] + t[b, T_NDIAG] * i] = rank
