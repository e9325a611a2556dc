"""The secant solver's CGLS (solvers/cgls.py): least squares by products only, with its stops."""

from __future__ import annotations

import numpy as np

from fpik_pin.solvers.cgls import cgls

#: Agreement with a dense solve of the same system, relative to the largest entry.
DENSE_TOL = 1e-10


def test_cgls_with_a_shift_is_the_levenberg_marquardt_step_in_the_row_space(rng):
    """cgls(shift=λ²) solves (AᵀA + λ² I) y = Aᵀ b (a rank-6 12×8 A: y has no null part)."""
    A = rng.standard_normal((12, 6)) @ rng.standard_normal((6, 8))
    b = rng.standard_normal(12)
    shift = 0.3
    y = cgls(A, b, 40, shift=shift)
    want = np.linalg.solve(A.T @ A + shift * np.eye(8), A.T @ b)  # the test's check only
    np.testing.assert_allclose(y, want, rtol=0, atol=DENSE_TOL * np.abs(want).max())
    null = np.linalg.svd(A)[2][6:]
    np.testing.assert_allclose(null @ y, 0.0, atol=DENSE_TOL * np.abs(y).max())
    assert np.linalg.norm(y) < np.linalg.norm(cgls(A, b, 40))


def test_cgls_without_stops_is_the_minimum_norm_least_squares_solution(rng):
    A = rng.standard_normal((12, 6)) @ rng.standard_normal((6, 8))  # rank 6 of 8 columns
    b = rng.standard_normal(12)
    want = np.linalg.pinv(A) @ b  # the test's check only
    np.testing.assert_allclose(cgls(A, b, 40), want, rtol=0, atol=DENSE_TOL * np.abs(want).max())


def test_cgls_stops_on_the_trust_radius_boundary(rng):
    A = rng.standard_normal((12, 8))
    b = 10.0 * rng.standard_normal(12)
    free = cgls(A, b, 40)
    radius = 0.25 * np.linalg.norm(free)
    y = cgls(A, b, 40, radius=radius)
    assert abs(np.linalg.norm(y) - radius) <= 1e-12 * radius


def test_cgls_stops_once_the_residual_is_within_the_floor(rng):
    """The discrepancy stop: fewer sweeps than to convergence, the residual just below the floor."""
    A = rng.standard_normal((12, 8))
    b = rng.standard_normal(12)
    best = float(np.sum((A @ cgls(A, b, 40) - b) ** 2))
    floor = best + 0.5 * float(b @ b - best)  # halfway between nothing done and converged
    y = cgls(A, b, 40, floor=floor)
    residual = float(np.sum((A @ y - b) ** 2))
    assert best < residual <= floor


def _twin(A: np.ndarray, rhs: np.ndarray, sweeps: int, floor=0.0, radius=np.inf, shift=0.0):
    """kernels.cgls.cgls on a one-row workspace laid out here: A, rhs, then y and its scratch."""
    from fpik_pin.kernels import cgls as kernel
    from fpik_pin.solvers.cgls import CGLS_RTOL

    n = A.shape[1]
    o_A, o_rhs = 0, 12 * n
    o_y = o_rhs + 12
    o_r, o_s = o_y + n, o_y + n + 12
    o_p, o_Ap = o_s + n, o_s + 2 * n
    w = np.full((1, o_Ap + 12), np.nan)  # every slot the kernel reads must be written first
    w[0, o_A:o_rhs] = A.reshape(-1)
    w[0, o_rhs:o_y] = rhs
    kernel.cgls(w, 0, o_A, o_rhs, n, sweeps, floor, radius, CGLS_RTOL, o_y, o_r, o_s, o_p, o_Ap,
                shift)  # fmt: skip
    return w[0, o_y : o_y + n].copy()


#: Reference and compiled twin: the same arithmetic, sums in another order [relative].
TWIN_TOL = 1e-11


def _cases():
    rng = np.random.default_rng(5)
    full = rng.standard_normal((12, 8))
    low = rng.standard_normal((12, 3)) @ rng.standard_normal((3, 8))  # rank 3
    tiny = 1e-150 * rng.standard_normal((12, 8))
    b = rng.standard_normal(12)
    return [
        ("full rank", full, b, {}),
        ("rank 3", low, b, {}),
        ("rank 3, shifted", low, b, {"shift": 0.7}),
        ("zero right-hand side", full, np.zeros(12), {}),
        ("zero matrix", np.zeros((12, 8)), b, {}),
        ("tiny matrix", tiny, b, {}),
        ("huge right-hand side", full, 1e150 * b, {}),
        ("trust radius binds", full, 10.0 * b, {"radius": 1e-3}),
        ("zero radius", full, b, {"radius": 0.0}),
        ("floor above the start", full, b, {"floor": 2.0 * float(b @ b)}),
        ("one sweep", full, b, {"sweeps": 1}),
        ("a column of zeros", np.hstack((full[:, :7], np.zeros((12, 1)))), b, {}),
    ]


def test_the_compiled_twin_follows_the_reference_on_adversarial_systems():
    for name, A, b, options in _cases():
        sweeps = options.pop("sweeps", 40)
        want = cgls(A, b, sweeps, **options)
        got = _twin(A, b, sweeps, **options)
        assert np.all(np.isfinite(got)), name
        scale = max(float(np.abs(want).max()), np.finfo(float).tiny)
        np.testing.assert_allclose(got, want, rtol=0, atol=TWIN_TOL * scale, err_msg=name)
