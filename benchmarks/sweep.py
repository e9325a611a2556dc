"""Part 4 of benchmarks/run.py: a Monte-Carlo sweep through ``track_batch`` at scale.

Perturbed twins of the paper arm × trajectories × solvers, run (a) in one process, every
compatible group in lockstep (``run_chunk``: the reference), (b) on a process pool of 2
workers and (c) on a dask ``LocalCluster`` of 2 single-threaded worker processes, through
the same ``track_batch`` call; then (d) on a cluster of separate processes started as
commands (``dask scheduler``, ``dask worker``), reached only by its scheduler's *address*,
a plain string, as a remote cluster would be. The dask clusters are set up as the recipe
says (docs/speed.md): :func:`fpik_pin.cluster.local_cluster`, workers started with
:data:`fpik_pin.cluster.WORKER_ENV`, :func:`fpik_pin.cluster.client` for both. Results are
``track_batch``'s default (no per-iteration diagnostics), the reference's likewise.
Throughput per core is iterations per second of wall time divided by the workers (1 for the
reference). Every result is checked bit-identical to the serial ``TrackTask.run()`` of the
same task.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

import fpik_pin as fp
from fpik_pin import cluster
from fpik_pin.batch import TrackTask, default_chunk_size, run_chunk, track_batch
from fpik_pin.perturb import perturbed_twin

WORKERS = 2
#: The sweep's solvers (each with its compiled twin).
SWEEP_SOLVERS = ("fpi", "dls", "pinv", "fpi-krylov")
#: Perturbed twins of the sweep (quick: 4). A Monte-Carlo sweep runs for minutes; at 16 twins
#: (128 runs, 1.2 s in one process) the executors' fixed costs per call (submitting, the last
#: chunk's tail, gathering) were a large part of what was measured.
SWEEP_TWINS = 48


def _tasks(quick: bool) -> list[TrackTask]:
    nominal = fp.paper_arm("nominal")
    q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
    points = 40 if quick else 300
    rng = np.random.default_rng(7)
    twins = [perturbed_twin(nominal, rng)[0] for _ in range(4 if quick else SWEEP_TWINS)]
    trajectories = []
    for rate in (1e-3, -7e-4):
        qs = np.tile(q0, (points, 1))
        qs[:, 0] += rate * np.arange(points)
        qs[:, 2] += 0.5 * rate * np.arange(points)
        trajectories.append(np.array([nominal.pose12(q) for q in qs]))
    tasks = []
    for name in SWEEP_SOLVERS:  # grouped by solver: each chunk holds whole lockstep groups
        for twin in twins:
            for targets in trajectories:
                tasks.append(TrackTask(nominal, fp.ModelPlant(twin), targets, q0, _solver(name)))
    return tasks


def warm() -> None:
    """Loads every sweep solver's compiled lane in this process (numba's cache), as a worker's
    start-up: the reference process has them loaded by the serial runs before it is timed."""
    nominal = fp.paper_arm("nominal")
    q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
    targets = nominal.pose12(q0)[None, :]
    once = fp.Schedule(first=1, first_points=1, rest=1)
    run_chunk([TrackTask(nominal, fp.ModelPlant(nominal), targets, q0, _solver(name), once)
               for name in SWEEP_SOLVERS])  # fmt: skip


def _solver(name: str) -> fp.Solver:
    return fp.FPISolver() if name == "fpi" else fp.make_solver(name)


def _iterations(results: list[fp.TrackResult]) -> int:
    return sum(r.measurements - 1 for r in results)


def _same(a: list[fp.TrackResult], b: list[fp.TrackResult]) -> bool:
    """Whether results a equal the serial runs b bit for bit (diagnostics: where a has them)."""
    arrays = (*fp.TrackResult._ARRAYS, *fp.TrackResult._OPTIONAL_ARRAYS)
    for x, y in zip(a, b, strict=True):
        if (x.status, x.measurements, x.dropped) != (y.status, y.measurements, y.dropped):
            return False
        if not all(np.array_equal(getattr(x, n), getattr(y, n)) for n in arrays):
            return False
        if x.diagnostics and list(x.diagnostics) != list(y.diagnostics):
            return False
        for key, value in x.diagnostics.items():
            if not np.array_equal(y.diagnostics[key], value, equal_nan=True):
                return False
    return True


def _best(fn, repeats: int) -> tuple[float, list[fp.TrackResult]]:
    best, out = math.inf, []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _children_cpu() -> float:
    """CPU seconds of this process's ended (and waited-for) descendants."""
    t = os.times()
    return t.children_user + t.children_system


def _pool_cpu(tasks, chunk: int, calls: int) -> float:
    """Workers' CPU seconds of a process pool's life: warm-up, then ``calls`` sweeps."""
    before = _children_cpu()
    with ProcessPoolExecutor(WORKERS, initializer=warm) as pool:
        list(pool.map(abs, range(WORKERS)))
        for _ in range(calls):
            track_batch(tasks, pool, chunk_size=chunk)
    return _children_cpu() - before


def _cluster_cpu(tasks, chunk: int, calls: int) -> float:
    """Worker processes' CPU seconds of a LocalCluster's life, likewise."""
    before = _children_cpu()
    with cluster.local_cluster(WORKERS) as local, cluster.client(local) as client:
        client.run(warm)
        for _ in range(calls):
            track_batch(tasks, client.get_executor(), chunk_size=chunk)
    return _children_cpu() - before


@contextlib.contextmanager
def remote_cluster(workers: int, timeout: float = 120.0):
    """A dask scheduler and a worker process of ``workers`` single-threaded workers, started
    as commands (``dask scheduler``, ``dask worker`` with :data:`fpik_pin.cluster.WORKER_ENV`,
    as the recipe says) on this machine; yields the address."""
    dask = shutil.which("dask") or str(Path(sys.executable).with_name("dask"))
    with tempfile.TemporaryDirectory() as tmp:
        info = Path(tmp) / "scheduler.json"
        # The workers import what the tasks name: fpik_pin and, for warm(), this folder.
        path = os.pathsep.join([str(Path(__file__).resolve().parent), *sys.path])
        env = {**os.environ, **cluster.WORKER_ENV, "PYTHONPATH": path}
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
        procs = [subprocess.Popen([dask, "scheduler", "--scheduler-file", str(info), "--port",
                                   "0", "--no-dashboard"], **quiet)]  # fmt: skip
        try:
            t0 = time.monotonic()
            while not info.exists() or not info.read_text().strip():
                if time.monotonic() - t0 > timeout or procs[0].poll() is not None:
                    raise RuntimeError("the dask scheduler did not start")
                time.sleep(0.2)
            address = json.loads(info.read_text())["address"]
            procs.append(subprocess.Popen([dask, "worker", address, "--nworkers", str(workers),
                                           "--nthreads", "1", "--no-dashboard"], **quiet))  # fmt: skip
            yield address
        finally:
            for proc in reversed(procs):  # only the processes started here
                proc.terminate()
            for proc in reversed(procs):
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()


def sweep(quick: bool) -> dict:
    """The sweep's timings, ratios and checks (see the module doc)."""
    tasks = _tasks(quick)
    repeats = 1 if quick else 3
    serial = [t.run() for t in tasks]
    its = _iterations(serial)
    # Four chunks per worker (track_batch's default), each within one solver's lockstep
    # groups (grouped by solver above). The solvers' chunks cost unequal CPU time (here
    # 0.32-0.47 s for 32 runs): with two chunks per worker the last one leaves a worker
    # idle for about 6 % of the sweep.
    chunk = default_chunk_size(len(tasks), WORKERS)
    lock_wall, lock = _best(lambda: run_chunk(tasks, diagnostics=False), repeats)
    cpu0 = time.process_time()
    run_chunk(tasks, diagnostics=False)
    lock_cpu = time.process_time() - cpu0
    ref = its / lock_wall  # iterations per second, one core
    rows = [("one process, lockstep (`run_chunk`)", 1, lock_wall, 1.0, 1.0, _same(lock, serial))]
    # CPU time per sweep on the workers: a life with `repeats` sweeps minus one without.
    pool_cpu = (_pool_cpu(tasks, chunk, repeats) - _pool_cpu(tasks, chunk, 0)) / repeats
    with ProcessPoolExecutor(WORKERS, initializer=warm) as pool:
        list(pool.map(abs, range(WORKERS)))  # the workers started (and warmed) before timing
        wall, out = _best(lambda: track_batch(tasks, pool, chunk_size=chunk), repeats)
    rows.append((f"process pool, {WORKERS} workers", WORKERS, wall, its / wall / WORKERS / ref,
                 lock_cpu / pool_cpu, _same(out, serial)))  # fmt: skip
    dask_cpu = (_cluster_cpu(tasks, chunk, repeats) - _cluster_cpu(tasks, chunk, 0)) / repeats
    with cluster.local_cluster(WORKERS) as local, cluster.client(local) as client:
        executor = client.get_executor()
        client.run(warm)  # on every worker
        wall, out = _best(lambda: track_batch(tasks, executor, chunk_size=chunk), repeats)
        rows.append((f"dask LocalCluster, {WORKERS} workers", WORKERS, wall,
                     its / wall / WORKERS / ref, lock_cpu / dask_cpu,
                     _same(out, serial)))  # fmt: skip
    # A cluster of separate processes (`dask scheduler`, `dask worker`), reached by its
    # address only, as a remote one: the same track_batch call.
    with remote_cluster(WORKERS) as address, cluster.client(address) as client:
        client.wait_for_workers(WORKERS)
        client.run(warm)
        wall, out = _best(lambda: track_batch(tasks, client.get_executor(), chunk_size=chunk), 1)
        rows.append((f"dask scheduler + worker processes, `Client(\"{address.split(':')[0]}"
                     "://...\")`", WORKERS, wall, its / wall / WORKERS / ref, None,
                     _same(out, serial)))  # fmt: skip
    return {"tasks": len(tasks), "iterations": its, "solvers": SWEEP_SOLVERS, "rows": rows,
            "load": os.getloadavg()}  # fmt: skip


def report(part: dict) -> list[str]:
    """RESULTS.md lines of the sweep."""
    out = [
        "## 4. Monte-Carlo sweep at scale (`track_batch`)",
        "",
        f"{part['tasks']} runs: perturbed twins of the paper arm × 2 trajectories × solvers "
        f"{', '.join(part['solvers'])}; {part['iterations']} iterations in all. Throughput "
        "per core against the one-process lockstep reference, whole calls (checks, Pinocchio "
        "data, results, and for the executors pickling and scheduling), all returning "
        "`track_batch`'s default results (no per-iteration diagnostics). dask as the recipe "
        "sets it up: `fpik_pin.cluster.local_cluster`, `cluster.client`, remote workers "
        "started with `cluster.WORKER_ENV` (docs/speed.md). The workers are "
        "started, and have loaded the kernels, before the timed calls. Goal (issue 18): "
        "≥ 0.9 on a 2-worker LocalCluster, bit-identical to serial runs.",
        "",
        "The machine is shared: with other processes running, two workers get less than two "
        "cores. So the table also gives throughput per CPU-second the workers used (their "
        "processes' CPU time over a life with the timed sweeps, minus a life without), "
        "against the reference's CPU time. Load average at the end of the sweep (1, 5, "
        f"15 min): {', '.join(f'{x:.1f}' for x in part['load'])}.",
        "",
        "| where | workers | wall [s] | throughput per core (wall) / reference | per "
        "CPU-second / reference | bit-identical to serial |",
        "| --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for label, workers, wall, ratio, cpu, same in part["rows"]:
        c = "-" if cpu is None else f"{cpu:.2f}"
        out.append(
            f"| {label} | {workers} | {wall:.2f} | {ratio:.2f} | {c} | {'yes' if same else 'NO'} |"
        )
    out.append("")
    return out
