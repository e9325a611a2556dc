"""The pseudoinverse step compiled: twin of :meth:`fpik_pin.solvers.pinv.PseudoinverseSolver.step`.

``q ← q + gain · W½ pinv(F½ J̆ W½) F½ (x^N - f(q))`` on the 6×n form of the weighted system
(:mod:`fpik_pin.kernels.task`; with fewer than six joints, :mod:`fpik_pin.kernels.narrow`'s
QR of it): singular values below ``rcond · σ_max`` are cut, as numpy's
``pinv`` cuts them. The oracle runs this kernel on the exact model's Jacobians.
``par``: head [gain, rcond]; ``st``: scratch only.
"""

from __future__ import annotations

from fpik_pin.kernels.common import jit, run_offsets
from fpik_pin.kernels.dense import min_norm
from fpik_pin.kernels.task import reduced_system, scratch_size

DIAG_KEYS: tuple[str, ...] = ()
#: Smallest rcond the kernel takes: J̆'s structural zero singular values (rank 6 of 12 rows)
#: come out of numpy's SVD at about 1e-16 σ_max, and a smaller rcond would invert them.
MIN_RCOND = 1e-13


def state_size(n: int) -> int:
    """Length of ``st`` for n joints."""
    return scratch_size(n)


@jit
def core(w, b, t, J6w, Rj, pj, k, i):
    """Iteration i of run b at grid point k (see :mod:`fpik_pin.kernels.common`)."""
    n, o_q, o_qn, _, _, o_p = run_offsets(t, b, k)
    o_sw, o_H, o_y, o_x, o_s = reduced_system(J6w, Rj, pj, w, b, t, k, n, 0)
    min_norm(w, b, o_H, o_y, n, w[b, o_p + 1], 0.0, o_x, o_s)
    gain = w[b, o_p]
    for j in range(n):
        w[b, o_qn + j] = w[b, o_q + j] + gain * (w[b, o_sw + j] * w[b, o_x + j])
