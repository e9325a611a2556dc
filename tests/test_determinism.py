"""Determinism: the same inputs and seed give bit-identical results.

Run to run in one process, across processes (another interpreter, another hash seed) and
between the comparison's process pool and a serial loop. ``fpik_pin.batch.track_batch``
(batched tracking) is checked against serial ``track`` calls when it exists.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import textwrap
import warnings
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import fpik_pin as fp

Q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
SHORT = fp.Schedule(first=8, first_points=2, rest=3)
#: Sensor noise of the determinism runs [m and rad]: exercises the seeded generator.
NOISE = 1e-3
SEED = 20261213


def run(nominal, exact, name: str, seed: int = SEED) -> fp.TrackResult:
    plant = fp.ModelPlant(exact, NOISE, NOISE, np.random.default_rng(seed))
    solver = fp.make_solver(name, plant=plant)
    qs = np.tile(Q0, (25, 1))
    qs[:, 0] += 1e-3 * np.arange(25)
    targets = np.array([nominal.pose12(q) for q in qs])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fp.solvers.AbstractRadiusWarning)
        return fp.track(nominal, plant, targets, Q0, solver, SHORT)


def digest(result: fp.TrackResult) -> str:
    """SHA-256 of every array a result holds (diagnostics included), in a fixed order."""
    h = hashlib.sha256()
    for name in result._ARRAYS:
        h.update(np.ascontiguousarray(getattr(result, name)).tobytes())
    for key in sorted(result.diagnostics):
        h.update(key.encode())
        h.update(np.ascontiguousarray(result.diagnostics[key]).tobytes())
    h.update(f"{result.measurements} {result.dropped} {result.status}".encode())
    return h.hexdigest()


@pytest.mark.parametrize("name", list(fp.SOLVERS))
def test_same_seed_same_bits_run_to_run(nominal, exact, name):
    a, b = run(nominal, exact, name), run(nominal, exact, name)
    assert digest(a) == digest(b)
    np.testing.assert_array_equal(a.q, b.q)
    c = run(nominal, exact, name, seed=SEED + 1)
    assert digest(c) != digest(a), "the seed must matter"


_CHILD = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {tests!r})
    import fpik_pin as fp
    from test_determinism import digest, run
    nominal, exact = fp.paper_arm("nominal"), fp.paper_arm("exact")
    print(" ".join(digest(run(nominal, exact, name)) for name in {names!r}))
    """
)


def test_same_seed_same_bits_in_another_process(nominal, exact):
    names = ["fpi", "pinv", "broyden"]
    here = " ".join(digest(run(nominal, exact, name)) for name in names)
    code = _CHILD.format(tests=os.path.dirname(__file__), names=names)
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    child = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    assert child.stdout.split() == here.split()


def test_the_noise_study_is_deterministic():
    from fpik_pin.experiments.reliability import noise_study

    kwargs = {"levels": (1e-3,), "solvers": ("pinv",), "points": 12, "repeats": 2}
    a, b = noise_study(**kwargs), noise_study(**kwargs)
    np.testing.assert_array_equal(a.position_error, b.position_error)
    np.testing.assert_array_equal(a.position_error_p95, b.position_error_p95)
    np.testing.assert_array_equal(a.orientation_error, b.orientation_error)


def test_process_pool_and_serial_comparison_runs_are_bit_identical():
    """``run_all`` promises results that do not depend on the executor."""
    from fpik_pin.experiments.runs import RunSpec, run_all

    specs = [RunSpec("S1", "fpi", quick=True), RunSpec("S4", "pinv", quick=True)]
    serial = run_all(specs, workers=1)
    with ProcessPoolExecutor(max_workers=2) as pool:
        parallel = run_all(specs, executor=pool)
    for spec in specs:
        assert digest(serial[spec]) == digest(parallel[spec]), spec.name


def batch_tasks(nominal, exact, batch) -> list:
    """Fresh tasks: FPI runs that go in lockstep, other solvers and a noisy plant."""
    qs = np.tile(Q0, (20, 1))
    qs[:, 0] += 1e-3 * np.arange(20)
    targets = np.array([nominal.pose12(q) for q in qs])
    tasks = [
        batch.TrackTask(
            nominal, fp.ModelPlant(exact), targets, Q0 + 0.01 * i, fp.FPISolver(), SHORT
        )
        for i in range(3)
    ]
    tasks.append(
        batch.TrackTask(
            nominal, fp.ModelPlant(exact), targets, Q0, fp.DampedLeastSquaresSolver(), SHORT
        )
    )
    noisy = fp.ModelPlant(exact, NOISE, NOISE, np.random.default_rng(SEED))
    tasks.append(batch.TrackTask(nominal, noisy, targets, Q0, fp.PseudoinverseSolver(), SHORT))
    tasks.append(
        batch.TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, fp.FPISolver(R_a="auto"), SHORT)
    )
    return tasks


def test_batch_and_serial_tracking_are_bit_identical(nominal, exact):
    batch = pytest.importorskip("fpik_pin.batch", reason="fpik_pin.batch is not there yet")
    serial = [digest(task.run()) for task in batch_tasks(nominal, exact, batch)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fp.solvers.AbstractRadiusWarning)
        with ProcessPoolExecutor(max_workers=2) as pool:
            pooled = batch.track_batch(
                batch_tasks(nominal, exact, batch), pool, chunk_size=4, diagnostics=True
            )
        in_process = batch.track_batch(
            batch_tasks(nominal, exact, batch),
            ThreadPoolExecutor(max_workers=1),
            chunk_size=6,
            diagnostics=True,
        )
    assert [digest(r) for r in pooled] == serial
    assert [digest(r) for r in in_process] == serial
