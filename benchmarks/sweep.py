"""Part 4 of benchmarks/run.py: a Monte-Carlo sweep through ``track_batch`` at scale.

Perturbed twins of the paper arm × trajectories × solvers, run (a) in one plain process,
every compatible group in lockstep (``run_chunk``: the reference); (b) in two plain processes
started together, a share of the tasks each in one ``run_chunk`` call (no executor, nothing
pickled: what this machine's two cores reach at all); (c) on a process pool of 2 workers and
(d) on a dask ``LocalCluster`` of 2 single-threaded worker processes, through the same
``track_batch`` call with its default chunks; then (e) on a cluster of separate processes
started as commands (``dask scheduler``, ``dask worker``), reached only by its
scheduler's *address*, a plain string, as a remote cluster would be. The dask clusters are
set up as the recipe says (docs/speed.md): :func:`fpik_pin.cluster.local_cluster` with
``pin=True``, workers started with :data:`fpik_pin.cluster.WORKER_ENV` and ``--preload
fpik_pin.cluster``, :func:`fpik_pin.cluster.client` for both. Results are ``track_batch``'s default (no
per-iteration diagnostics), the reference's likewise.

The reference runs in a process of its own (spawned, its kernels loaded), not in this one:
this process hosts the LocalCluster's scheduler and nannies, whose threads would slow a
reference timed here. Rounds interleave the rows (each round times the reference, the two
plain processes, the pool and the LocalCluster once), so a change in the machine's speed between rounds hits every
row alike; a row's figure is the median over rounds of its throughput per core against the
reference's in the same round. Throughput per core is iterations per second of wall time
divided by the workers (1 for the reference). Every result is checked bit-identical to the
serial ``TrackTask.run()`` of the same task.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

import fpik_pin as fp
from fpik_pin import cluster
from fpik_pin.batch import LOCKSTEP_MAX_RUNS, TrackTask, run_chunk, track_batch, transport
from fpik_pin.perturb import perturbed_twin

WORKERS = 2
#: The sweep's solvers (each with its compiled twin).
SWEEP_SOLVERS = ("fpi", "dls", "pinv", "fpi-krylov")
#: Perturbed twins of the sweep (quick: 4). A Monte-Carlo sweep runs for minutes; at 16 twins
#: (128 runs, 1.2 s in one process) the executors' fixed costs per call (submitting, the last
#: chunk's tail, gathering) were a large part of what was measured.
SWEEP_TWINS = 48
#: Rounds of the full run. One round's ratio varies by ±15 % on a shared 2-CPU machine, the
#: reference's own time by as much: 8 rounds put the median within a few percent.
ROUNDS = 8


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


class _Reference:
    """A plain process of its own (spawned, its kernels loaded) that runs the sweep's tasks,
    or its ``part``-th of ``parts`` shares of them, in one ``run_chunk`` call (lockstep) on
    request: :meth:`time` (or :meth:`start` then :meth:`wait`) returns its wall and CPU time
    [s]. One such process over every task is the reference; two over half the tasks each,
    started together, are the machine's own ceiling (no executor, nothing pickled)."""

    def __init__(self, quick: bool, part: int = 0, parts: int = 1, timeout: float = 600.0):
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_reference_loop, args=(child, quick, part, parts),
                                 daemon=True)  # fmt: skip
        self._proc.start()
        child.close()  # so that a reference process that dies ends the pipe here
        self._timeout = timeout
        self.results = self._recv()  # its first run, untimed (kernels loaded)

    def _recv(self):
        if not self._conn.poll(self._timeout):
            raise RuntimeError(f"the reference process sent nothing in {self._timeout:g} s")
        return self._conn.recv()

    def start(self) -> None:
        self._conn.send("run")

    def wait(self) -> tuple[float, float]:
        return self._recv()

    def time(self) -> tuple[float, float]:
        self.start()
        return self.wait()

    def close(self) -> None:
        self._conn.send("stop")
        self._proc.join(timeout=30)


def _share(n: int, part: int, parts: int) -> list[int]:
    """The task indices of share ``part`` of ``parts`` of ``n`` tasks: blocks of a lockstep
    group (fewer where the tasks are few) in turn, so each share holds every solver."""
    block = max(1, min(LOCKSTEP_MAX_RUNS, n // (2 * parts)))
    return [i for i in range(n) if (i // block) % parts == part]


def _reference_loop(conn, quick: bool, part: int, parts: int) -> None:
    tasks = _tasks(quick)
    tasks = [tasks[i] for i in _share(len(tasks), part, parts)]
    conn.send(run_chunk(tasks, diagnostics=False))
    while conn.recv() == "run":
        wall, cpu = time.perf_counter(), time.process_time()
        run_chunk(tasks, diagnostics=False)
        conn.send((time.perf_counter() - wall, time.process_time() - cpu))


def _timed(fn) -> tuple[float, list[fp.TrackResult]]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _children_cpu() -> float:
    """CPU seconds of this process's ended (and waited-for) descendants."""
    t = os.times()
    return t.children_user + t.children_system


def _pool_cpu(tasks, calls: int) -> float:
    """Workers' CPU seconds of a process pool's life: warm-up, then ``calls`` sweeps."""
    before = _children_cpu()
    with ProcessPoolExecutor(WORKERS, initializer=warm) as pool:
        list(pool.map(abs, range(WORKERS)))
        for _ in range(calls):
            track_batch(tasks, pool, workers=WORKERS)
    return _children_cpu() - before


@contextlib.contextmanager
def remote_cluster(workers: int, timeout: float = 120.0):
    """A dask scheduler and a worker process of ``workers`` single-threaded workers, started
    as commands (``dask scheduler``, ``dask worker`` with :data:`fpik_pin.cluster.WORKER_ENV`
    and ``--preload fpik_pin.cluster``, as the recipe says) on this machine; yields the
    address."""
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
                                           "--nthreads", "1", "--no-dashboard", "--name", "w",
                                           "--preload", "fpik_pin.cluster"], **quiet))  # fmt: skip
            yield address
        finally:
            for proc in reversed(procs):  # only the processes started here
                proc.terminate()
            for proc in reversed(procs):
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()


def _worker_cpu(client) -> float:
    """The dask workers' processes' CPU time so far [s], summed."""
    return sum(client.run(time.process_time).values())


def _threads_cpu() -> dict[str, float]:
    """CPU seconds so far of each thread of this process (Linux), by id: ``task`` in the name of
    a dask worker's task threads."""
    import threading

    names = {t.native_id: t.name for t in threading.enumerate()}
    tick, out = os.sysconf("SC_CLK_TCK"), {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:  # the thread ended
            continue
        kind = "task" if "Dask-Default-Threads" in names.get(int(tid), "") else "other"
        out[f"{kind}-{tid}"] = (int(fields[11]) + int(fields[12])) / tick
    return out


def _split(before: dict, after: dict) -> tuple[float, float]:
    """(task threads, other threads) CPU seconds between two :func:`_threads_cpu` readings of
    every worker (by worker)."""
    parts = [0.0, 0.0]
    for worker, now in after.items():
        for tid, cpu in now.items():
            parts[tid.startswith("other")] += cpu - before.get(worker, {}).get(tid, 0.0)
    return parts[0], parts[1]


_PHASES: list[tuple[float, float, float]] = []


def _phased_run_packed(chunk, lockstep, first, diagnostics):
    """``transport.run_packed`` with its three phases' thread CPU time noted in the worker:
    reading the chunk, ``run_chunk`` (checks, Pinocchio data, layouts, the loops, results),
    packing the results."""
    t0 = time.thread_time()
    tasks = chunk.unpack()
    t1 = time.thread_time()
    results = run_chunk(tasks, lockstep, first, True, diagnostics)
    t2 = time.thread_time()
    transport._leave_out_targets(tasks, results)
    out = transport.Packed.of(results)
    _PHASES.append((t1 - t0, t2 - t1, time.thread_time() - t2))
    return out


def _phases() -> list[tuple[float, float, float]]:
    out = list(_PHASES)
    _PHASES.clear()
    return out


def _phase_sweep(tasks, executor, client) -> list[float]:
    """One sweep on the LocalCluster with the workers' phases timed (not a timed round):
    [read chunks, run_chunk, pack results] CPU seconds, both workers."""
    plain = transport.run_packed
    transport.run_packed = _phased_run_packed  # the workers import it from this module
    try:
        track_batch(tasks, executor, workers=WORKERS)
    finally:
        transport.run_packed = plain
    return np.sum([p for ps in client.run(_phases).values() for p in ps], axis=0).tolist()


def sweep(quick: bool) -> dict:
    """The sweep's timings, ratios and checks (see the module doc)."""
    tasks = _tasks(quick)
    rounds = 1 if quick else ROUNDS
    serial = [t.run() for t in tasks]
    its = _iterations(serial)
    rows: dict[str, dict] = {}

    def record(label, workers, wall, ref_wall, cpu=None, ref_cpu=None, out=None):
        row = rows.setdefault(label, {"workers": workers, "walls": [], "ratios": [],
                                      "cpu": [], "same": True})  # fmt: skip
        row["walls"].append(wall)
        row["ratios"].append(ref_wall / (wall * workers))
        if cpu is not None:
            row["cpu"].append(ref_cpu / cpu)
        if out is not None:
            row["same"] = row["same"] and _same(out, serial)

    reference = _Reference(quick)
    halves: list[_Reference] = []
    ref_label = "one process, lockstep (`run_chunk`)"
    ceiling_label = (f"{WORKERS} plain processes, a share of the tasks each in one `run_chunk` "
                     "(no executor: this machine's ceiling)")  # fmt: skip
    pool_label = f"process pool, {WORKERS} workers"
    dask_label = f"dask LocalCluster, {WORKERS} workers"
    submit_cpu, ref_cpus, threads = [], [], []
    try:
        halves += [_Reference(quick, part, WORKERS) for part in range(WORKERS)]
        shares = [[serial[i] for i in _share(len(tasks), part, WORKERS)]
                  for part in range(WORKERS)]  # fmt: skip
        ceiling_same = all(_same(h.results, s) for h, s in zip(halves, shares, strict=True))
        with (
            ProcessPoolExecutor(WORKERS, initializer=warm) as pool,
            cluster.local_cluster(WORKERS, pin=True) as local,
            cluster.client(local) as client,
        ):
            list(pool.map(abs, range(WORKERS)))  # the workers started (and warmed) first
            client.run(warm)  # on every worker
            executor = client.get_executor()
            for _ in range(rounds):
                ref_wall, ref_cpu = reference.time()
                ref_cpus.append(ref_cpu)
                record(ref_label, 1, ref_wall, ref_wall, ref_cpu, ref_cpu, reference.results)
                wall = time.perf_counter()
                for half in halves:
                    half.start()
                cpu = sum(half.wait()[1] for half in halves)
                wall = time.perf_counter() - wall
                record(ceiling_label, WORKERS, wall, ref_wall, cpu, ref_cpu)
                rows[ceiling_label]["same"] = ceiling_same
                wall, out = _timed(lambda: track_batch(tasks, pool, workers=WORKERS))
                record(pool_label, WORKERS, wall, ref_wall, out=out)
                cpu0, thr0 = _worker_cpu(client), client.run(_threads_cpu)
                own0 = time.process_time()
                wall, out = _timed(lambda: track_batch(tasks, executor, workers=WORKERS))
                own = time.process_time() - own0
                cpu, thr = _worker_cpu(client) - cpu0, _split(thr0, client.run(_threads_cpu))
                submit_cpu.append(own)
                threads.append((thr[0] / ref_cpu, thr[1] / ref_cpu, own / ref_cpu))
                record(dask_label, WORKERS, wall, ref_wall, cpu, ref_cpu, out)
            phases = [
                x / statistics.median(ref_cpus) for x in _phase_sweep(tasks, executor, client)
            ]
        # The pool's workers' CPU time: a life with the rounds' sweeps minus one without.
        pool_cpu = (_pool_cpu(tasks, rounds) - _pool_cpu(tasks, 0)) / rounds
        rows[pool_label]["cpu"] = [statistics.median(ref_cpus) / pool_cpu]
        # A cluster of separate processes (`dask scheduler`, `dask worker`), reached by its
        # address only, as a remote one: the same track_batch call.
        with remote_cluster(WORKERS) as address, cluster.client(address) as client:
            client.wait_for_workers(WORKERS)
            client.run(warm)
            ref_wall, _ = reference.time()
            wall, out = _timed(lambda: track_batch(tasks, client.get_executor(), workers=WORKERS))
            label = f'dask scheduler + worker processes, `Client("{address.split(":")[0]}://...")`'
            record(label, WORKERS, wall, ref_wall, out=out)
    finally:
        for ref in (reference, *halves):
            ref.close()
    table = [(label, row["workers"], min(row["walls"]), statistics.median(row["ratios"]),
              statistics.median(row["cpu"]) if row["cpu"] else None, row["same"])
             for label, row in rows.items()]  # fmt: skip
    return {"tasks": len(tasks), "iterations": its, "solvers": SWEEP_SOLVERS, "rows": table,
            "rounds": rounds, "submit_cpu": statistics.median(submit_cpu),
            "threads": [statistics.median(t[i] for t in threads) for i in range(3)],
            "phases": phases,
            "round_ratios": {label: row["ratios"] for label, row in rows.items()},
            "of_ceiling": statistics.median(
                c / d for c, d in zip(rows[ceiling_label]["walls"], rows[dask_label]["walls"],
                                      strict=True)),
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
        "`track_batch`'s default results (no per-iteration diagnostics), in its default "
        "chunks. dask as the recipe sets it up: `fpik_pin.cluster.local_cluster(pin=True)`, "
        "`cluster.client`, remote workers started with `cluster.WORKER_ENV` and `--preload "
        "fpik_pin.cluster` (docs/speed.md). The workers are started, and have loaded the "
        "kernels, before the timed calls. Goal (issue 18): ≥ 0.9 on a 2-worker LocalCluster, "
        "bit-identical to serial runs.",
        "",
        f"The reference runs in a spawned process of its own. {part['rounds']} rounds, each "
        "timing the reference, the two plain processes, the pool and the LocalCluster once; a row's ratio is the "
        "median over rounds of its throughput per core against the reference's in the same "
        "round (the remote row: one sweep, against the reference timed just before it), its "
        "wall time the fastest round's. The pool and the LocalCluster stand idle meanwhile "
        "(their housekeeping: about 3 % of one core, docs/speed.md). Throughput per "
        "CPU-second: the reference's CPU time "
        "over the workers' (the LocalCluster's read from its workers around each sweep, the "
        "pool's from a life with the rounds' sweeps minus a life without). The process that "
        "submits (on a LocalCluster also the scheduler and the nannies) used "
        f"{part['submit_cpu']:.2f} s of CPU per LocalCluster sweep (median). Load average at "
        f"the end of the sweep (1, 5, 15 min): {', '.join(f'{x:.1f}' for x in part['load'])}.",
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
    for label, ratios in part["round_ratios"].items():
        if len(ratios) > 1 and label.startswith(("process", "dask LocalCluster", f"{WORKERS} ")):
            out.append(f"- {label}, round by round: {', '.join(f'{r:.2f}' for r in ratios)}")
    out += [
        f"- The LocalCluster's throughput against the {WORKERS} plain processes' in the same "
        f"round (median): {part['of_ceiling']:.2f}. The plain processes' own gap to 1 is the "
        "machine's (its cores slow each other when both are busy); the cluster's gap to them is "
        "the executor's (pickling, scheduling, the submitting process, the chunks' tail).",
        "- Where the LocalCluster's CPU goes, as fractions of the reference's CPU time in the "
        "same round (medians; per thread, from /proc): the workers' task threads "
        f"{part['threads'][0]:.3f}, the workers' other threads (dask's event loops: messages, "
        f"heartbeats, sending results) {part['threads'][1]:.3f}, the submitting process "
        f"{part['threads'][2]:.3f}. One more sweep with the task threads' phases timed (not "
        "a round): reading the chunks (tasks, robots, plants) "
        f"{part['phases'][0]:.3f}, `run_chunk` (checks, Pinocchio data, layouts, the loops, "
        f"results) {part['phases'][1]:.3f}, packing the results {part['phases'][2]:.3f}.",
        "",
    ]
    return out
