"""The kernels' workspace view (kernels.rows) and the Kalman update written on it (kernels.kalman)."""

from __future__ import annotations

import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from fpik_pin.kernels import kalman
from fpik_pin.kernels.rows import rows


@numba.njit
def _copy_through_rows(W, b, src, dst, m):
    w = rows(W)
    for x in range(m):
        w[b, dst + x] = 2.0 * w[b, src + x]
        w[b, dst + x] += 1.0
    return w[b, src]


def test_rows_reads_and_writes_the_elements_numpy_indexes():
    rng = np.random.default_rng(7)
    W = rng.standard_normal((3, 40))
    expected = W.copy()
    expected[2, 25:35] = 2.0 * W[2, 3:13] + 1.0
    first = _copy_through_rows(W, 2, 3, 25, 10)
    assert first == expected[2, 3]
    np.testing.assert_array_equal(W, expected)  # other rows and columns untouched


def test_rows_takes_only_c_ordered_float64_workspaces():
    with pytest.raises(numba.TypingError):
        _copy_through_rows(np.asfortranarray(np.zeros((3, 40))), 0, 0, 10, 5)
    with pytest.raises(numba.TypingError):
        _copy_through_rows(np.zeros((3, 40), dtype=np.float32), 0, 0, 10, 5)


_OUT_OF_ROWS = """
import numba, numpy as np
from fpik_pin.kernels.rows import rows

@numba.njit
def read(W, b, x):
    return rows(W)[b, x]

W = np.zeros((2, 5))
print(read(W, 1, 4))
for b, x in ((0, 5), (2, 0), (0, -1), (-1, 0)):
    try:
        read(W, b, x)
    except IndexError:
        print("IndexError")
"""


def test_rows_checks_bounds_when_numba_checks_them(tmp_path):
    # NUMBA_BOUNDSCHECK=1 is how the kernels are audited: their view must honour it (a cache
    # of its own, so no bounds-checked code lands in the package's).
    env = {**os.environ, "NUMBA_BOUNDSCHECK": "1", "NUMBA_CACHE_DIR": str(tmp_path)}
    child = subprocess.run([sys.executable, "-c", _OUT_OF_ROWS], capture_output=True, text=True,
                           env=env, timeout=300)  # fmt: skip
    assert child.returncode == 0, child.stderr[-2000:]
    assert child.stdout.split() == ["0.0"] + ["IndexError"] * 4


def _joseph_three_passes(P, k, R):
    """The update as it was written before the one-pass form: AP, then P, then the mean."""
    m = len(k)
    AP = [[P[a][c] - k[a] * P[0][c] for c in range(m)] for a in range(m)]
    out = [[(AP[a][c] - AP[a][0] * k[c]) + R * (k[a] * k[c]) for c in range(m)] for a in range(m)]
    for a in range(m):
        for c in range(a + 1, m):
            v = 0.5 * (out[a][c] + out[c][a])
            out[a][c] = out[c][a] = v
    return np.array(out)


@pytest.mark.parametrize("n", [6, 7, 8])
def test_the_one_pass_update_is_bit_identical_to_the_three_passes(n):
    rng = np.random.default_rng(n)
    m = n + 1
    for _ in range(20):
        A = rng.standard_normal((m, m)) * rng.uniform(1e-4, 10.0)
        P = A @ A.T + 1e-6 * np.eye(m)
        noise = rng.uniform(1e-4, 1e-1)
        R = noise * noise
        theta = rng.standard_normal(3 * m)
        w = np.zeros((1, 1 + 3 * m + m * m + m + m * m))
        w[0, 0] = 1.0  # a started filter
        w[0, 1 : 1 + 3 * m] = theta
        w[0, 1 + 3 * m : 1 + 3 * m + m * m] = P.reshape(-1)
        o_k = 1 + 3 * m + m * m
        z = rng.standard_normal(3)
        gain = kalman.update(w, 0, 0, z[0], z[1], z[2], noise, n, o_k, o_k + m)
        s = P[0, 0] + R
        k = [P[a, 0] / s for a in range(m)]
        assert gain == k[0]
        Pn = w[0, 1 + 3 * m : 1 + 3 * m + m * m].reshape(m, m)
        np.testing.assert_array_equal(Pn, _joseph_three_passes(P.tolist(), k, R))
        np.testing.assert_array_equal(Pn, Pn.T)
