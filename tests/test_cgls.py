"""The package's CGLS (solvers/cgls.py, the secant's and the Krylov FPI's): products only, its stops."""

from __future__ import annotations

import numpy as np

from fpik_pin.solvers.cgls import CGLS_ATOL, CGLS_RTOL, Krylov, cgls, cgls_shifted

#: Agreement with a dense solve of the same system, relative to the largest entry.
DENSE_TOL = 1e-10


def test_cgls_with_a_shift_is_the_levenberg_marquardt_step_in_the_row_space(rng):
    """cgls(shift=λ²) solves (AᵀA + λ² I) y = Aᵀ b (a rank-6 12×8 A: y has no null part)."""
    A = rng.standard_normal((12, 6)) @ rng.standard_normal((6, 8))
    b = rng.standard_normal(12)
    shift = 0.3
    y, _ = cgls(A, b, 40, shift=shift)
    want = np.linalg.solve(A.T @ A + shift * np.eye(8), A.T @ b)  # the test's check only
    np.testing.assert_allclose(y, want, rtol=0, atol=DENSE_TOL * np.abs(want).max())
    null = np.linalg.svd(A)[2][6:]
    np.testing.assert_allclose(null @ y, 0.0, atol=DENSE_TOL * np.abs(y).max())
    assert np.linalg.norm(y) < np.linalg.norm(cgls(A, b, 40)[0])


def test_cgls_without_stops_is_the_minimum_norm_least_squares_solution(rng):
    A = rng.standard_normal((12, 6)) @ rng.standard_normal((6, 8))  # rank 6 of 8 columns
    b = rng.standard_normal(12)
    want = np.linalg.pinv(A) @ b  # the test's check only
    np.testing.assert_allclose(cgls(A, b, 40)[0], want, rtol=0, atol=DENSE_TOL * np.abs(want).max())


def test_cgls_stops_on_the_trust_radius_boundary(rng):
    A = rng.standard_normal((12, 8))
    b = 10.0 * rng.standard_normal(12)
    free, _ = cgls(A, b, 40)
    radius = 0.25 * np.linalg.norm(free)
    y, _ = cgls(A, b, 40, radius=radius)
    assert abs(np.linalg.norm(y) - radius) <= 1e-12 * radius


def test_cgls_stops_once_the_residual_is_within_the_floor(rng):
    """The discrepancy stop: fewer sweeps than to convergence, the residual just below the floor."""
    A = rng.standard_normal((12, 8))
    b = rng.standard_normal(12)
    best = float(np.sum((A @ cgls(A, b, 40)[0] - b) ** 2))
    floor = best + 0.5 * float(b @ b - best)  # halfway between nothing done and converged
    y, _ = cgls(A, b, 40, floor=floor)
    residual = float(np.sum((A @ y - b) ** 2))
    assert best < residual <= floor


def test_a_rest_outside_the_rows_counts_in_the_stops(rng):
    """The residual no y changes ends the floor stop early, and the LSQR test sees it too."""
    A = rng.standard_normal((6, 8))
    b = rng.standard_normal(6)
    _, free = cgls(A, b, 40)
    floor = float(b @ b) + 0.5
    assert cgls(A, b, 40, floor=floor)[1] == 0  # |b|² is within the floor: no sweep
    y, done = cgls(A, b, 40, floor=floor, rest=1.0)  # |b|² + rest is not
    assert done > 0 and np.sum((A @ y - b) ** 2) + 1.0 <= floor
    _, tilted = cgls(A, b, 40, rest=1e30)  # |Aᵀ r| is rounding against |r̄| that large
    assert tilted < free


def _inconsistent(rng, n: int, rank: int) -> tuple[np.ndarray, np.ndarray]:
    """A 12×n A of the given rank and a b of unit parts in and out of A's range."""
    A = rng.standard_normal((12, rank)) @ rng.standard_normal((rank, n))
    u = np.linalg.svd(A)[0]  # the test's construction only
    b = u[:, :rank] @ rng.standard_normal(rank) + u[:, rank:] @ rng.standard_normal(12 - rank)
    return A, b


def test_an_unreachable_target_stops_at_lsqr_s_test_not_at_the_sweep_cap(rng):
    """An inconsistent system keeps |r| large: the normal-equation test ends it by rank + 1."""
    for n, rank in ((5, 5), (8, 6), (8, 3)):
        A, b = _inconsistent(rng, n, rank)
        y, done = cgls(A, b, 40)
        assert done <= rank + 1, (n, rank, done)
        want = np.linalg.pinv(A) @ b  # the test's check only
        np.testing.assert_allclose(y, want, rtol=0, atol=DENSE_TOL * np.abs(want).max())
        r = b - A @ y
        assert np.linalg.norm(A.T @ r) <= 10 * CGLS_ATOL * np.linalg.norm(A) * np.linalg.norm(r)


def test_a_solved_least_squares_problem_runs_no_sweep(rng):
    """b already orthogonal to A's range (the steady state of an unreachable target)."""
    A, _ = _inconsistent(rng, 5, 5)
    u = np.linalg.svd(A)[0]
    b = u[:, 5:] @ rng.standard_normal(7)
    y, done = cgls(A, b, 6)
    assert done == 0
    assert not np.any(y)


def test_a_consistent_system_runs_until_the_relative_stop(rng):
    """|r| → 0 leaves |Aᵀ r| / (|A| |r|) above the LSQR bound: the relative stop ends it."""
    A = rng.standard_normal((12, 8))
    b = A @ rng.standard_normal(8)
    y, done = cgls(A, b, 40)
    np.testing.assert_allclose(A @ y, b, rtol=0, atol=DENSE_TOL * np.abs(b).max())
    assert 6 <= done < 40


def _twin(
    A: np.ndarray, rhs: np.ndarray, sweeps: int, floor=0.0, radius=np.inf, shift=0.0, rest=0.0
):
    """kernels.cgls.cgls on a one-row workspace laid out here: A, rhs, then y and its scratch."""
    from fpik_pin.kernels import cgls as kernel

    m, n = A.shape
    o_A, o_rhs = 0, m * n
    o_y = o_rhs + m
    o_r, o_s = o_y + n, o_y + n + m
    o_p, o_Ap = o_s + n, o_s + 2 * n
    w = np.full((1, o_Ap + m), np.nan)  # every slot the kernel reads must be written first
    w[0, o_A:o_rhs] = A.reshape(-1)
    w[0, o_rhs:o_y] = rhs
    done = kernel.cgls(
        w, 0, o_A, o_rhs, m, n, sweeps, floor, radius, CGLS_RTOL, CGLS_ATOL, o_y, o_r, o_s, o_p,
        o_Ap, shift, rest, -1,
    )  # fmt: skip
    return w[0, o_y : o_y + n].copy(), done


def _shifted_twin(A, rhs, sweeps, floor, radius, shift, rest=0.0):
    """kernels.cgls: an unshifted solve keeping its Krylov space, then cgls_shifted on it."""
    from fpik_pin.kernels import cgls as kernel

    m, n = A.shape
    o_A, o_rhs = 0, m * n
    o_y = o_rhs + m
    o_r, o_s = o_y + n, o_y + n + m
    o_p, o_Ap = o_s + n, o_s + 2 * n
    o_kr = o_Ap + m
    w = np.full((1, o_kr + kernel.krylov_size(n, sweeps)), np.nan)
    w[0, o_A:o_rhs] = A.reshape(-1)
    w[0, o_rhs:o_y] = rhs
    common = (floor, radius, CGLS_RTOL, CGLS_ATOL, o_y, o_r, o_s, o_p, o_Ap)
    kernel.cgls(w, 0, o_A, o_rhs, m, n, sweeps, *common, 0.0, rest, o_kr)
    done = kernel.cgls_shifted(w, 0, o_A, o_rhs, m, n, sweeps, *common, shift, rest, o_kr)
    return w[0, o_y : o_y + n].copy(), done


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
        ("5 columns, unreachable", *_inconsistent(rng, 5, 5), {}),
        ("rank 3, unreachable, shifted", *_inconsistent(rng, 8, 3), {"shift": 0.2}),
        ("solved already", full[:, :5], np.linalg.svd(full[:, :5])[0][:, 5:] @ b[:7], {}),
        ("6 rows", full[:6], b[:6], {}),
        ("6 rows, a rest under the floor", full[:6], b[:6], {"rest": 0.3, "floor": 0.5}),
        ("6 rows, a rest over the floor, shifted", full[:6], b[:6], {"rest": 2.0, "floor": 0.5,
                                                                     "shift": 0.1}),
    ]  # fmt: skip


def test_the_compiled_twin_follows_the_reference_on_adversarial_systems():
    for name, A, b, options in _cases():
        sweeps = options.pop("sweeps", 40)
        want, want_done = cgls(A, b, sweeps, **options)
        got, done = _twin(A, b, sweeps, **options)
        assert np.all(np.isfinite(got)), name
        assert done == want_done, name
        scale = max(float(np.abs(want).max()), np.finfo(float).tiny)
        np.testing.assert_allclose(got, want, rtol=0, atol=TWIN_TOL * scale, err_msg=name)


#: The shifted solve from the kept Krylov space against the direct one: two roundings of one
#: recurrence (multi-shift CG's scalars against CGLS's vectors), amplified by κ [relative].
SHIFTED_TOL = 1e-8


def _shifted_cases():
    """Random systems: 6 or 12 rows, any rank, scales 1e-3 to 1e3, shifts 1e-8 to 1e2 of
    |A|²/n, floors, radii and sweep caps that bind or not."""
    rng = np.random.default_rng(11)
    for _ in range(120):
        m = int(rng.choice([6, 12]))
        n = int(rng.integers(1, 10))
        rank = int(rng.integers(1, min(m, n) + 1))
        A = rng.standard_normal((m, rank)) @ rng.standard_normal((rank, n))
        A *= 10.0 ** rng.uniform(-3, 3)
        b = rng.standard_normal(m)
        shift = 10.0 ** rng.uniform(-8, 2) * float(np.sum(A * A)) / n
        sweeps = int(rng.integers(1, 8))
        floor = 0.0 if rng.random() < 0.6 else rng.uniform(0, 1) * float(b @ b)
        radius = np.inf if rng.random() < 0.6 else 10.0 ** rng.uniform(-3, 1)
        rest = 0.0 if rng.random() < 0.7 else rng.uniform(0, 1) * float(b @ b)
        yield A, b, sweeps, floor, radius, shift, rest


def test_the_shifted_solve_on_the_kept_space_is_the_direct_shifted_solve():
    for A, b, sweeps, floor, radius, shift, rest in _shifted_cases():
        want, want_done = cgls(A, b, sweeps, floor, radius, shift, rest)
        kept = Krylov()
        cgls(A, b, sweeps, floor, radius, 0.0, rest, keep=kept)
        got, done = cgls_shifted(A, b, kept, sweeps, floor, radius, shift, rest)
        assert done == want_done
        scale = max(float(np.abs(want).max()), np.finfo(float).tiny)
        np.testing.assert_allclose(got, want, rtol=0, atol=SHIFTED_TOL * scale)


def test_the_kept_space_serves_most_shifted_solves_without_a_product():
    """Only where the unshifted solve stopped first (floor, radius) does the direct one run."""
    import fpik_pin.solvers.cgls as module

    direct = 0
    total = 0
    for A, b, sweeps, floor, radius, shift, rest in _shifted_cases():
        kept = Krylov()
        cgls(A, b, sweeps, floor, radius, 0.0, rest, keep=kept)
        seen = len(kept.alpha)
        real = module.cgls
        calls: list[int] = []

        def counted(*args, calls=calls, real=real, **kwargs):
            calls.append(1)
            return real(*args, **kwargs)

        module.cgls = counted
        try:
            cgls_shifted(A, b, kept, sweeps, floor, radius, shift, rest)
        finally:
            module.cgls = real
        total += 1
        direct += bool(calls)
        if calls:  # the unshifted solve ended before its sweeps by its floor or radius
            assert seen < sweeps
    assert direct < 0.2 * total


def test_the_compiled_shifted_solve_follows_the_reference():
    for A, b, sweeps, floor, radius, shift, rest in _shifted_cases():
        kept = Krylov()
        cgls(A, b, sweeps, floor, radius, 0.0, rest, keep=kept)
        want, want_done = cgls_shifted(A, b, kept, sweeps, floor, radius, shift, rest)
        got, done = _shifted_twin(A, b, sweeps, floor, radius, shift, rest)
        assert done == want_done
        scale = max(float(np.abs(want).max()), np.finfo(float).tiny)
        # The seed's rounding (sums in another order) carried through the shifted recurrence.
        np.testing.assert_allclose(got, want, rtol=0, atol=SHIFTED_TOL * scale)
