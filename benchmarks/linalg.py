"""Part 1c of benchmarks/run.py: numba's LAPACK calls against the kernels' 6×n closed forms.

Per call, on the paper arm's weighted 12×8 task Jacobian Ĵ at one configuration: what a
compiled step would cost if it called numba's ``np.linalg`` (``pinv``, ``svd``, ``solve`` of
the n×n damped normal equations, each with the product by the error), against one whole
kernel call of the compiled lane (dispatch, measurement, the step by the 6×n forms of
:mod:`fpik_pin.kernels.task`, the commit) for the same solver.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

import fpik_pin as fp
from fpik_pin.batch import TrackTask
from fpik_pin.kernels import lockstep
from fpik_pin.tracking.fast import CompiledLane


@numba.njit(cache=True)
def _lapack_pinv(Jh, e, reps):
    s = 0.0
    for _ in range(reps):
        s += (np.linalg.pinv(Jh, rcond=1e-12) @ e)[0]
    return s


@numba.njit(cache=True)
def _lapack_svd(Jh, e, reps):
    s = 0.0
    for _ in range(reps):
        U, sig, Vt = np.linalg.svd(Jh, full_matrices=False)
        s += (Vt.T @ ((U.T @ e) / sig))[0]
    return s


@numba.njit(cache=True)
def _lapack_solve(Jh, e, reps):
    s = 0.0
    A = Jh.T @ Jh + 1e-4 * np.eye(Jh.shape[1])
    for _ in range(reps):
        s += np.linalg.solve(A, Jh.T @ e)[0]
    return s


def _per_call(fn, *args, reps: int = 2000) -> float:
    fn(*args, 1)
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        fn(*args, reps)
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def _kernel_call(solver) -> float:
    nominal, exact = fp.paper_arm("nominal"), fp.paper_arm("exact")
    q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
    targets = exact.pose12(q0 + 0.01)[None, :]
    lane = CompiledLane([TrackTask(nominal, fp.ModelPlant(exact), targets, q0, solver).prepared()])
    tab, W, kernel = lane.tab, lane.W, lane.kernel
    W0 = W.copy()

    def with_kernel():
        W[:] = W0
        lockstep.lockstep_step(tab, W, 0, 0, kernel)

    def copy_only():
        W[:] = W0

    return _burst(with_kernel) - _burst(copy_only)


def _burst(fn, reps: int = 300, bursts: int = 40) -> float:
    best = math.inf
    for _ in range(bursts):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def closed_forms() -> list[tuple[str, float, float]]:
    """(method, numba LAPACK µs per call, whole compiled kernel call µs)."""
    nominal = fp.paper_arm("nominal")
    q = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
    Jh = np.ascontiguousarray(nominal.jacobian12(q))
    e = np.linspace(-1e-3, 1e-3, 12)
    return [
        ("pinv: `np.linalg.pinv` (12×8)", _per_call(_lapack_pinv, Jh, e),
         _kernel_call(fp.PseudoinverseSolver())),
        ("svd: `np.linalg.svd` (12×8)", _per_call(_lapack_svd, Jh, e),
         _kernel_call(fp.TruncatedSVDSolver())),
        ("dls: `np.linalg.solve` (8×8)", _per_call(_lapack_solve, Jh, e),
         _kernel_call(fp.DampedLeastSquaresSolver())),
    ]  # fmt: skip


def report(rows: list[tuple[str, float, float]]) -> list[str]:
    """RESULTS.md lines of part 1c."""
    out = [
        "## 1c. numba's LAPACK against the 6×n closed forms",
        "",
        "Per call on the paper arm's 12×8 weighted task Jacobian: the LAPACK routine alone "
        "(inside numba, product with the error included), against one whole compiled kernel "
        "call of the same solver (dispatch, measurement, the step by `kernels/dense.py`'s LQ "
        "/ Cholesky forms, the commit).",
        "",
        "| method | numba LAPACK [µs] | whole kernel call, closed forms [µs] |",
        "| --- | ---: | ---: |",
    ]
    for label, lapack, kernel in rows:
        out.append(f"| {label} | {lapack * 1e6:.2f} | {kernel * 1e6:.2f} |")
    out.append("")
    return out
