"""The cyclic Jacobi eigenvalue sweep (kernels.jacobi), against numpy's SVD.

The fallback of ``dense.smallest_eigenvalue``: on the same hard spectra as
``tests/test_kernels_dense.py`` (nearly repeated smallest pairs, a close third eigenvalue,
rank deficiency, a wide range of scales). The Jacobi SVD and its cut solve are checked
through the solvers' twins (``tests/test_kernels_solvers.py``, ``tests/test_kernels_narrow.py``).
"""

from __future__ import annotations

import numpy as np

from fpik_pin.kernels.jacobi import jacobi_smallest_eigenvalue
from tests.test_kernels_dense import EIG_TOL, _hard_grams


def _jacobi(G: np.ndarray) -> float:
    w = G.reshape(1, 36).copy()
    return jacobi_smallest_eigenvalue(w, 0, 0)


def test_the_jacobi_sweep_is_the_svds_on_hard_spectra():
    for name, G, expected in _hard_grams():
        assert abs(max(_jacobi(G), 0.0) - expected) <= EIG_TOL * np.trace(G), name


def test_a_diagonal_matrix_takes_no_rotation():
    G = np.diag([3.0, 2.0, 1.0, 0.5, 0.25, 0.125])
    assert _jacobi(G) == 0.125
