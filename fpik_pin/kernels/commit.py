"""The commit rule, compiled: what becomes of a solver's proposal, in both lanes.

One definition of the order "finite, then divergence, then clamp" (:func:`commit_rule`):
the compiled lane calls it on the workspace (:mod:`fpik_pin.kernels.lockstep`; with continuous
joints :mod:`fpik_pin.kernels.turning` on their angles less whole turns), the generic lane and
point IK on plain arrays (:func:`commit_proposal`).
"""

from __future__ import annotations

import math

from fpik_pin.kernels.common import inline, jit

#: A joint coordinate beyond this magnitude [rad or m] means the iteration diverged.
DIVERGED_Q = 1e4
#: What the commit rule returns.
OK, NON_FINITE, DIVERGED = 0, 1, 2


@inline
def commit_status(finite, big, step2):
    """The commit rule's verdict: (NON_FINITE, DIVERGED beyond ±DIVERGED_Q or OK, |step|)."""
    if not finite:
        return NON_FINITE, math.sqrt(step2)
    if big > DIVERGED_Q:
        return DIVERGED, math.sqrt(step2)
    return OK, math.sqrt(step2)


@inline
def commit_rule(prop, o_prop, q, o_q, lim, o_lim, n, clamp, out, o_out):
    """The driver's rule for a proposal: non-finite, then diverged, then the clamp.

    Divergence is judged on the proposal itself, so a blown-up step is reported, not pinned to
    a limit; the clamp is into [lower, upper] (at lim[o_lim:], n each). Writes the commanded
    q to out (may be prop) and returns (code, |commanded - q|).
    """
    finite = True
    big = 0.0
    step2 = 0.0
    for j in range(n):
        v = prop[o_prop + j]
        if not math.isfinite(v):
            finite = False
        else:
            big = max(big, abs(v))
            if clamp:
                v = min(max(v, lim[o_lim + j]), lim[o_lim + n + j])
        out[o_out + j] = v
        d = v - q[o_q + j]
        step2 += d * d
    return commit_status(finite, big, step2)


@jit
def commit_proposal(proposal, q, limits, clamp, out):
    """The commit rule on plain arrays (the generic lane): (code, step norm [rad or m]).

    Raises:
        IndexError: The arrays' sizes do not match q's (limits: 2 nq), which the rule would
            read or write out of bounds (a caller's bug: its limits belong to another robot).
    """
    n = q.size
    if proposal.size != n or out.size != n or limits.size != 2 * n:
        raise IndexError("commit_proposal: proposal, out (nq) and limits (2 nq) do not fit q")
    return commit_rule(proposal, 0, q, 0, limits, 0, q.size, clamp, out, 0)


__all__ = [
    "DIVERGED",
    "DIVERGED_Q",
    "NON_FINITE",
    "OK",
    "commit_proposal",
    "commit_rule",
    "commit_status",
]
