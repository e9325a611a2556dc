"""Base parameters: which columns of a regressor the data can tell apart (pivoted QR).

:func:`select_columns` is a column-pivoted QR (modified Gram-Schmidt, re-orthogonalized) that
takes the columns in groups of preference: it pivots within the first group until no column
there keeps a residual norm above the tolerance, then moves on. Within a group it is the
textbook pivoting (largest residual norm first). A column whose residual stays below the
tolerance is a linear combination of the columns chosen before it: :func:`redundancy` names
which ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Default relative tolerance: a column is dependent when its residual norm, after the chosen
#: columns are projected out, is below this times the largest column norm.
RANK_TOL = 1e-9
#: A column counts among another's "redundant with" when its share of the combination is at
#: least this fraction of the column's norm (1 %: the partners that matter).
SHARE_TOL = 0.01


@dataclass
class Selection:
    """The outcome of :func:`select_columns`.

    Attributes:
        selected: Chosen column indices, in the order they were chosen.
        residual: Each column's residual norm relative to the largest column norm when the
            selection ended (0 for chosen columns).
        norms: Each column's norm relative to the largest.
    """

    selected: list[int]
    residual: np.ndarray
    norms: np.ndarray

    @property
    def rank(self) -> int:
        """How many columns were chosen."""
        return len(self.selected)


def select_columns(
    J: np.ndarray, groups: Sequence[Sequence[int]] | None = None, tol: float = RANK_TOL
) -> Selection:
    """Chooses a maximal set of independent columns of J, preferring earlier groups.

    Args:
        J: The regressor, shape (m, P).
        groups: Column indices in order of preference (every column once); default one group.
        tol: Relative tolerance (see :data:`RANK_TOL`).

    Returns:
        The selection.
    """
    J = np.asarray(J, dtype=float)
    m, P = J.shape
    groups = [list(range(P))] if groups is None else [list(g) for g in groups]
    if m > P:  # the triangular factor has the same column geometry and is much smaller
        J = np.linalg.qr(J, mode="r")
    norms = np.linalg.norm(J, axis=0)
    scale = norms.max() if P and norms.max() > 0 else 1.0
    W = J / scale
    left = W.copy()  # the columns with the chosen ones projected out
    Q = np.zeros((W.shape[0], 0))
    selected: list[int] = []
    res = norms / scale
    for group in groups:
        while True:
            candidates = [j for j in group if j not in selected]
            if not candidates:
                break
            best = max(candidates, key=lambda j: res[j])
            if res[best] <= tol:
                break
            v = left[:, best] - Q @ (Q.T @ left[:, best])  # re-orthogonalized once
            v /= np.linalg.norm(v)
            Q = np.column_stack((Q, v))
            selected.append(best)
            left -= np.outer(v, v @ left)
            res = np.linalg.norm(left, axis=0)
            res[selected] = 0.0
    return Selection(selected, res, norms / scale)


def redundancy(J: np.ndarray, selected: Sequence[int], column: int) -> list[tuple[int, float]]:
    """Which chosen columns ``column`` is (numerically) a combination of.

    Returns:
        (index, coefficient) of each chosen column whose share of the least-squares
        combination is at least :data:`SHARE_TOL` of the column's norm, largest share first.
    """
    if not selected:
        return []
    J = np.asarray(J, dtype=float)
    B = J[:, list(selected)]
    coef, *_ = np.linalg.lstsq(B, J[:, column], rcond=None)
    target = np.linalg.norm(J[:, column])
    if target == 0:
        return []
    shares = np.abs(coef) * np.linalg.norm(B, axis=0) / target
    order = np.argsort(-shares)
    return [(int(selected[k]), float(coef[k])) for k in order if shares[k] >= SHARE_TOL]


def condition_number(J: np.ndarray) -> float:
    """2-norm condition number of J with unit-norm columns (units do not matter)."""
    J = np.asarray(J, dtype=float)
    if J.shape[1] == 0:
        return 1.0
    norms = np.linalg.norm(J, axis=0)
    if np.any(norms == 0):
        return float("inf")
    s = np.linalg.svd(J / norms, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


__all__ = ["RANK_TOL", "SHARE_TOL", "Selection", "condition_number", "redundancy", "select_columns"]
