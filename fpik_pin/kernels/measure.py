"""The plant's reading in the compiled lane: its frame pose, then its sensor noise.

:func:`measure` is the reading a kernel iterates on, :func:`lockstep_record` the one a grid
point keeps. For a noisy :class:`~fpik_pin.plant.ModelPlant` the run's table holds the address
of its noise drawn ahead (:meth:`~fpik_pin.plant.ModelPlant.draw_noise`, column ``T_NOISE``),
applied as :func:`fpik_pin.plant.with_noise` applies it.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from fpik_pin.kernels.common import (
    T_MREC,
    T_N,
    T_NOISE,
    T_NOISE_ROWS,
    T_POFF,
    T_PPJ,
    T_PRJ,
    T_Q,
    T_QREC,
    _as_pointer,
    frame_pose,
    inline,
    jit,
)

#: Below this angle [rad] :func:`exp3` takes Taylor series, as Pinocchio's exp3 does (ε^¼).
EXP3_TAYLOR = float(np.finfo(float).eps) ** 0.25
_EPS2 = float(np.finfo(float).eps) ** 2


@inline
def exp3(w0, w1, w2):
    """exp([w]x) [rad] row-major as 9 scalars, by Pinocchio's exp3 formula (to rounding)."""
    t2 = w0 * w0 + w1 * w1 + w2 * w2 + _EPS2
    t = math.sqrt(t2)
    if t > EXP3_TAYLOR:
        ct = math.cos(t)
        a = math.sin(t) / t
        c = (1.0 - ct) / t2
    else:
        ct = 1.0 - t2 / 2.0
        a = 1.0 - t2 / 6.0
        c = 0.5 - t2 / 24.0
    return (
        c * w0 * w0 + ct, c * w0 * w1 - a * w2, c * w0 * w2 + a * w1,
        c * w1 * w0 + a * w2, c * w1 * w1 + ct, c * w1 * w2 - a * w0,
        c * w2 * w0 - a * w1, c * w2 * w1 + a * w0, c * w2 * w2 + ct,
    )  # fmt: skip


@inline
def add_noise(W, b, o, nz):
    """The reading at W[b, o:] as a noisy sensor gives it: R exp([w]x), p + n (nz = w, n)."""
    e = exp3(nz[0], nz[1], nz[2])
    for r in range(3):
        a0 = W[b, o + 3 * r]
        a1 = W[b, o + 3 * r + 1]
        a2 = W[b, o + 3 * r + 2]
        for c in range(3):
            W[b, o + 3 * r + c] = a0 * e[c] + a1 * e[3 + c] + a2 * e[6 + c]
    for r in range(3):
        W[b, o + 9 + r] += nz[3 + r]


@intrinsic
def noise_row(typingctx, address, m, rows):
    """The address of row m of noise draws (``rows`` × 6 float64 at ``address``).

    No test in the normal build (the callers keep m below the rows: a reading per iteration,
    draws for every reading the run can take); compiled with ``NUMBA_BOUNDSCHECK=1`` an m
    outside [0, rows) raises IndexError, as :func:`fpik_pin.kernels.rows.rows` does.
    """
    if not all(isinstance(a, types.Integer) for a in (address, m, rows)):
        return None
    sig = types.CPointer(types.float64)(address, m, rows)

    def codegen(context, builder, signature, args):
        pairs = zip(args, signature.args, strict=True)
        base, row, count = (context.cast(builder, v, t, types.int64) for v, t in pairs)
        if context.enable_boundscheck:
            cgutils.do_boundscheck(context, builder, row, count, 0)
        at = builder.add(base, builder.mul(row, ir.Constant(ir.IntType(64), 48)))
        return builder.inttoptr(at, ir.PointerType(ir.DoubleType()))

    return sig, codegen


@inline
def measure(tab, b, W, o, m):
    """The plant's reading m (0: at q0, then one per iteration) as a pose12 into W[b, o:].

    Its parent joint's placement, which the plant's forwardKinematics wrote into Pinocchio's
    memory, composed with the frame offset; for a noisy plant, then its noise draws' row m
    (:meth:`fpik_pin.plant.ModelPlant.draw_noise`), applied as
    :func:`fpik_pin.plant.with_noise` does. The caller keeps m below the draws' rows
    (``tab[b, T_NOISE_ROWS]``; checked only under ``NUMBA_BOUNDSCHECK=1``: :func:`noise_row`).
    """
    Rj = numba.farray(_as_pointer(tab[b, T_PRJ]), (3, 3))
    pj = numba.carray(_as_pointer(tab[b, T_PPJ]), (3,))
    frame_pose(Rj, pj, W, b, tab[b, T_POFF], o)
    if tab[b, T_NOISE] != 0:
        row = noise_row(tab[b, T_NOISE], m, tab[b, T_NOISE_ROWS])
        add_noise(W, b, o, numba.carray(row, (6,)))


@jit
def lockstep_record(tab, W, k, m):
    """Grid point k's joint position and measured pose (reading m) of every live run."""
    for b in range(W.shape[0]):
        if W[b, 0] == 0.0:
            continue
        n = tab[b, T_N]
        at = tab[b, T_QREC] + n * k
        for j in range(n):
            W[b, at + j] = W[b, tab[b, T_Q] + j]
        measure(tab, b, W, tab[b, T_MREC] + 12 * k, m)


__all__ = ["EXP3_TAYLOR", "add_noise", "exp3", "lockstep_record", "measure", "noise_row"]
