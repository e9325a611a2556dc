"""The commit rule (kernels.commit) on plain arrays: its order, and arrays it would overrun.

Both lanes commit through it; whole runs that stop on it are checked in
``tests/test_kernels.py`` (divergence in the compiled and the generic lane) and
``tests/test_kernels_turning.py`` (continuous joints).
"""

from __future__ import annotations

import numpy as np
import pytest

from fpik_pin.kernels.commit import DIVERGED, NON_FINITE, OK, commit_proposal


@pytest.mark.parametrize("clamp", [False, True])
def test_commit_rule_judges_the_proposal_before_the_clamp(rng, clamp):
    n = 5
    q = rng.uniform(-0.5, 0.5, n)
    limits = np.concatenate((np.full(n, -1.0), np.full(n, 1.0)))
    cases = (
        (np.full(n, np.nan), NON_FINITE), (np.full(n, np.inf), NON_FINITE),
        (np.full(n, 1e5), DIVERGED), (np.full(n, 3.0), OK), (q + 0.1, OK),
    )  # fmt: skip
    for proposal, expected in cases:
        out = np.empty(n)
        code, norm = commit_proposal(proposal, q, limits, clamp, out)
        assert code == expected, proposal
        if expected == OK:
            want = np.clip(proposal, -1.0, 1.0) if clamp else proposal
            np.testing.assert_array_equal(out, want)
            assert norm == pytest.approx(np.linalg.norm(want - q), rel=1e-15)
        if clamp and expected == DIVERGED:
            np.testing.assert_array_equal(out, limits[n:])  # clamped, yet reported


def test_commit_rule_refuses_arrays_it_would_index_out_of_bounds():
    # Limits of another robot (a smaller one's) were read past their end, unchecked.
    n = 4
    q, out, limits = np.zeros(n), np.empty(n), np.r_[np.full(n, -1.0), np.full(n, 1.0)]
    for proposal, lim, into in ((np.ones(n), limits[:-2], out), (np.ones(n + 1), limits, out),
                                (np.ones(n), limits, np.empty(n - 1))):  # fmt: skip
        with pytest.raises(IndexError, match="do not fit q"):
            commit_proposal(proposal, q, lim, True, into)
