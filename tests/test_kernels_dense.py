"""The smallest eigenvalue of a 6×6 Gram matrix (kernels.dense), against numpy's SVD.

The adaptive DLS kernel takes σ_min² of the 6×n task system H as the smallest eigenvalue of
G = H Hᵀ, without an SVD. These cases are the ones an inverse iteration finds hard: a nearly
repeated or repeated smallest eigenvalue, exactly singular G, G = 0, a wide range of scales.
"""

from __future__ import annotations

import numpy as np
import pytest

from fpik_pin.kernels.dense import EIG_SCRATCH, smallest_eigenvalue

#: Agreement with σ_min² from numpy's SVD of H, as a multiple of eps · trace G (the accuracy
#: the damping needs: an error e in σ_min² moves μ by μ_max e / ε²).
EIG_TOL = 8 * np.finfo(float).eps


def _smallest(G: np.ndarray) -> float:
    """smallest_eigenvalue on G in a workspace row; checks that G is left as it was."""
    w = np.zeros((2, 36 + 36 + EIG_SCRATCH))
    w[1, :36] = G.ravel()
    value = smallest_eigenvalue(w, 1, 0, 36, 72)
    np.testing.assert_array_equal(w[1, :36], G.ravel())
    return value


def _rotation(rng) -> np.ndarray:
    return np.linalg.qr(rng.standard_normal((6, 6)))[0]


def _spectra(rng):
    """Squared singular values of H, smallest first: the hard cases, each a few times."""
    for _ in range(4):
        rest = np.sort(rng.uniform(0.01, 5.0, 4))
        yield "spread", np.sort(rng.uniform(0.0, 4.0, 6) * 10.0 ** rng.uniform(-4, 0, 6))
        for gap in (1e-15, 1e-12, 1e-8, 1e-4, 1e-2):  # a nearly repeated smallest pair
            yield f"pair {gap:g}", np.r_[1e-3, 1e-3 * (1 + gap), rest]
        yield "close third", np.r_[1e-3, 0.9e-2, 1e-2, rest[1:]]
        yield "slow ratio", np.r_[0.5, 0.6, 0.7, 0.8, 0.9, 1.0] * rng.uniform(0.1, 3.0)
        yield "rank 5", np.r_[0.0, rng.uniform(0.01, 5.0, 5)]
        yield "rank 3", np.r_[0.0, 0.0, 0.0, rng.uniform(0.01, 5.0, 3)]
        yield "all equal", np.full(6, rng.uniform(0.1, 3.0))
    for scale in (1e-12, 1e-6, 1e6, 1e12):
        yield f"scale {scale:g}", scale * np.r_[1e-3, 0.02, 0.1, 0.5, 1.0, 2.0]


def _hard_grams():
    """(name, G = H Hᵀ, σ_min(H)²) for H with the hard spectra above, in random axes."""
    rng = np.random.default_rng(18)
    for name, squares in _spectra(rng):
        H = _rotation(rng) @ np.diag(np.sqrt(squares)) @ _rotation(rng)
        yield name, H @ H.T, np.linalg.svd(H, compute_uv=False)[-1] ** 2


def test_the_smallest_eigenvalue_is_the_svds_on_hard_spectra():
    for name, G, expected in _hard_grams():
        tol = EIG_TOL * np.trace(G)
        assert abs(_smallest(G) - expected) <= tol, name


def test_exact_zeros_give_zero():
    assert _smallest(np.zeros((6, 6))) == 0.0
    H = np.random.default_rng(1).standard_normal((6, 8))
    H[2] = 0.0  # a zero row of the task system (a zero weight in F)
    value = _smallest(H @ H.T)
    assert 0.0 <= value <= EIG_TOL * np.trace(H @ H.T)


def test_a_diagonal_gram_matrix_gives_its_smallest_entry():
    G = np.diag([3.0, 2.0, 1.0, 0.5, 0.25, 0.125])
    assert _smallest(G) == pytest.approx(0.125, rel=0, abs=EIG_TOL * np.trace(G))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_non_finite_task_system_gives_nan(bad):
    H = np.random.default_rng(2).standard_normal((6, 7))
    H[4, 3] = bad
    with np.errstate(invalid="ignore"):
        G = H @ H.T
    w = np.zeros((1, 36 + 36 + EIG_SCRATCH))
    w[0, :36] = G.ravel()
    assert np.isnan(smallest_eigenvalue(w, 0, 0, 36, 72))
