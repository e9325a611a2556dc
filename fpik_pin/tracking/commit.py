"""The commit rule in Python: what the generic lane, the Tracker and point IK command.

The rule itself (finite, then divergence, then the joint-limit clamp) is one compiled function,
:func:`fpik_pin.kernels.commit.commit_rule`, which the compiled lane calls on its workspace;
here it is called on plain arrays: :func:`commit_command` (the Tracker's, with continuous
joints judged on their angles less q's whole turns, as :mod:`fpik_pin.kernels.turning` does)
and :func:`commanded` (point IK's). :func:`stop_status` says why a proposal was not commanded,
in both lanes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from fpik_pin.exceptions import ConfigurationError
from fpik_pin.kernels.commit import DIVERGED_Q, NON_FINITE, commit_proposal

if TYPE_CHECKING:
    from fpik_pin.tracking.run import Run

#: A whole turn of a continuous joint [rad].
TURN = 2.0 * np.pi


def commit_command(
    solver: str,
    proposal: Any,
    q: np.ndarray,
    limits: np.ndarray,
    clamp: bool,
    turning: np.ndarray | None,
) -> tuple[np.ndarray, int, float]:
    """The Tracker's commit: (the q to command, OK or why not, the step's norm [rad or m]).

    ``turning`` marks the continuous joints (None: none): the rule judges their angles less
    q's whole turns (their limits are ±inf: no clamp), so they may wind on.

    Raises:
        ConfigurationError: ``solver`` proposed a q of another shape than q's.
    """
    proposal = np.ascontiguousarray(proposal, dtype=float)
    if proposal.shape != q.shape:
        raise ConfigurationError(
            f"solver {solver} proposed a q of shape {proposal.shape}; expected {q.shape}"
        )
    command = np.empty_like(q)
    if turning is None:
        code, norm = commit_proposal(proposal, q, limits, clamp, command)
    else:  # the rule on angles less q's whole turns (their limits are ±inf: no clamp)
        turns = np.where(turning, TURN * np.round(q / TURN), 0.0)
        code, norm = commit_proposal(proposal - turns, q - turns, limits, clamp, command)
        command += turns
    return command, code, norm


def commanded(proposal: Any, q: np.ndarray, run: Run) -> tuple[np.ndarray, int, float]:
    """Point IK's commit: (the q to command, OK or why not, the step's norm).

    The rule is the compiled lane's (:func:`fpik_pin.kernels.commit.commit_rule`).
    """
    prop = np.ascontiguousarray(proposal, dtype=float)
    if prop.shape != q.shape:
        raise ConfigurationError(
            f"solver {run.solver.name} proposed a q of shape {prop.shape}; expected {q.shape}"
        )
    out = np.empty_like(q)
    code, norm = commit_proposal(prop, q, run.limits, run.joint_limits == "clamp", out)
    return out, code, norm


def stop_status(code: int, k: int | None = None) -> str:
    """A run's status for a proposal that was not commanded (at grid point k, if given)."""
    where = "" if k is None else f" at grid point {k}"
    if code == NON_FINITE:
        return f"non-finite step{where}"
    return f"diverged{where}: |q| > {DIVERGED_Q:g}"


__all__ = [
    "TURN",
    "commanded",
    "commit_command",
    "stop_status",
]
