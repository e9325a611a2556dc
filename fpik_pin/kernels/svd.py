"""The truncated-SVD step compiled: twin of :meth:`fpik_pin.solvers.svd.TruncatedSVDSolver.step`.

Singular values of F½ J̆ W½ below ``threshold`` are dropped, the rest inverted, on the 6×n
form of the system (:mod:`fpik_pin.kernels.task`; with fewer than six joints,
:mod:`fpik_pin.kernels.narrow`'s QR of it). ``par``: head [gain, threshold];
``st``: scratch only. Diagnostic: the rank kept.
"""

from __future__ import annotations

from fpik_pin.kernels.common import T_DIAG, T_NDIAG, jit, run_offsets
from fpik_pin.kernels.dense import min_norm
from fpik_pin.kernels.task import reduced_system, scratch_size

DIAG_KEYS: tuple[str, ...] = ("rank",)
#: Smallest threshold the kernel takes (J̆'s structural zero singular values lie far below).
MIN_THRESHOLD = 1e-10


def state_size(n: int) -> int:
    """Length of ``st`` for n joints."""
    return scratch_size(n)


@jit
def core(w, b, t, J6w, Rj, pj, k, i):
    """Iteration i of run b at grid point k (see :mod:`fpik_pin.kernels.common`)."""
    n, o_q, o_qn, _, _, o_p = run_offsets(t, b, k)
    o_sw, o_H, o_y, o_x, o_s = reduced_system(J6w, Rj, pj, w, b, t, k, n, 0)
    rank, _, _ = min_norm(w, b, o_H, o_y, n, 0.0, w[b, o_p + 1], o_x, o_s)
    gain = w[b, o_p]
    for j in range(n):
        w[b, o_qn + j] = w[b, o_q + j] + gain * (w[b, o_sw + j] * w[b, o_x + j])
    w[b, t[b, T_DIAG] + t[b, T_NDIAG] * i] = rank
