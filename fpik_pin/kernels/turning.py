"""Continuous joints in the compiled lane: Pinocchio's configuration, the commit of turning joints.

fpik_pin's q holds a continuous joint as one angle [rad]; Pinocchio's configuration holds it as
its (cos, sin), one entry more per such joint. A run on a model with continuous joints has that
model's configuration and map in its table (``T_PIN_*`` for the nominal model, ``T_PPIN_*`` for
the plant's: :attr:`fpik_pin.robot.KinematicsBuffers.q_map`); :func:`write_configurations`
fills them from the run's q after each commit, with libm's cos and sin, as numpy's do in
:meth:`fpik_pin.robot.Robot.pinocchio_configuration` (compared bit for bit in the tests).

:func:`commit_turning` is the commit rule of a robot with continuous joints, as
:meth:`fpik_pin.tracking.Tracker.step` applies it: the rule of
:func:`~fpik_pin.kernels.commit.commit_rule` on the angles less q's whole turns (round half to
even, as numpy's ``round``), the turns added back after, so such a joint may wind on past
``DIVERGED_Q``; the same operations in the same order, so both lanes commit the same bits.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fpik_pin.kernels.commit import commit_status
from fpik_pin.kernels.common import (
    T_CLAMP,
    T_LIMITS,
    T_N,
    T_PIN_MAP,
    T_PIN_NQ,
    T_PIN_Q,
    T_PPIN_MAP,
    T_PPIN_NQ,
    T_PPIN_Q,
    T_Q,
    T_QN,
    T_TURNS,
    _as_int_pointer,
    _as_pointer,
    inline,
    jit,
)

#: A whole turn of a continuous joint [rad] (``tracking.commit.TURN``, the Tracker's).
TURN = 2.0 * math.pi


@inline
def write_configuration(W, b, o_q, n, address, size, map_address):
    """Run b's q (at W[b, o_q:], n) as Pinocchio's configuration (``size`` at ``address``)."""
    qp = numba.carray(_as_pointer(address), (size,))
    where = numba.carray(_as_int_pointer(map_address), (n,))
    for j in range(n):
        v = W[b, o_q + j]
        i = where[j]
        if i >= 0:
            qp[i] = v
        else:
            qp[-1 - i] = math.cos(v)
            qp[-i] = math.sin(v)


@inline
def write_configurations(tab, W, b):
    """Run b's q into the configurations of its models that have continuous joints (if any)."""
    if tab[b, T_PIN_Q] != 0:
        write_configuration(
            W, b, tab[b, T_Q], tab[b, T_N], tab[b, T_PIN_Q], tab[b, T_PIN_NQ], tab[b, T_PIN_MAP]
        )
    if tab[b, T_PPIN_Q] != 0:
        write_configuration(
            W, b, tab[b, T_Q], tab[b, T_N], tab[b, T_PPIN_Q], tab[b, T_PPIN_NQ],
            tab[b, T_PPIN_MAP],
        )  # fmt: skip


@jit
def store_configurations(tab, W, b):
    """:func:`write_configurations` as a call of its own (the lockstep loop's, on this path only)."""
    write_configurations(tab, W, b)


@jit
def load_configurations(tab, W):
    """Every live run's q into its models' configurations (a lane's start, a point-IK start)."""
    for b in range(W.shape[0]):
        if W[b, 0] != 0.0:
            write_configurations(tab, W, b)


@inline
def commit_turning(prop, o_prop, q, o_q, lim, o_lim, n, clamp, out, o_out, turning):
    """:func:`~fpik_pin.kernels.commit.commit_rule` on angles less q's whole turns.

    ``turning``: a map whose negative entries mark the joints that turn (continuous); their
    turns are 2π round(q / 2π), taken off the proposal and q before the rule and added back
    to the commanded q (out, may be prop). Returns (code, |commanded - q|).
    """
    finite = True
    big = 0.0
    step2 = 0.0
    for j in range(n):
        t = TURN * np.rint(q[o_q + j] / TURN) if turning[j] < 0 else 0.0
        v = prop[o_prop + j] - t
        if not math.isfinite(v):
            finite = False
        else:
            big = max(big, abs(v))
            if clamp:
                v = min(max(v, lim[o_lim + j]), lim[o_lim + n + j])
        d = v - (q[o_q + j] - t)
        step2 += d * d
        out[o_out + j] = v + t
    return commit_status(finite, big, step2)


@jit
def commit_row(tab, W, b):
    """:func:`commit_turning` of run b's proposal (qn, committed in place), a call of its own.

    Kept out of the lockstep loop's inlined code: runs without continuous joints pay only the
    branch that skips it.
    """
    n = tab[b, T_N]
    row = W[b]
    o_qn = tab[b, T_QN]
    where = numba.carray(_as_int_pointer(tab[b, T_TURNS]), (n,))
    return commit_turning(
        row, o_qn, row, tab[b, T_Q], row, tab[b, T_LIMITS], n, tab[b, T_CLAMP] != 0, row, o_qn,
        where,
    )  # fmt: skip


@jit
def commit_turning_proposal(proposal, q, limits, clamp, turning, out):
    """:func:`commit_turning` on plain arrays: (code, step norm [rad or m]) (tests use it).

    Raises:
        IndexError: The arrays' sizes do not fit q's (limits: 2 nq).
    """
    n = q.size
    if proposal.size != n or out.size != n or turning.size != n or limits.size != 2 * n:
        raise IndexError("commit_turning_proposal: the arrays do not fit q")
    return commit_turning(proposal, 0, q, 0, limits, 0, n, clamp, out, 0, turning)


__all__ = [
    "TURN",
    "commit_turning",
    "commit_turning_proposal",
    "load_configurations",
    "write_configuration",
    "write_configurations",
]
