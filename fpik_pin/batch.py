"""Many independent runs: :func:`track_batch` on any executor, lockstep groups per chunk.

:func:`track_batch` runs independent :func:`~fpik_pin.tracking.track` calls (several
trajectories, or one trajectory against many model-error samples: a Monte-Carlo over
:func:`fpik_pin.perturb.perturbed_twin` plants) on a :class:`concurrent.futures.Executor`:
a process pool by default, or e.g. a dask.distributed client's ``client.get_executor()``.
The tasks are cut into chunks, one per submission. Inside a chunk, runs of the compiled lane
(:mod:`fpik_pin.tracking.fast`: a solver with a compiled kernel on a noise-free model plant)
that share the kernel, grid and schedule go in lockstep, in groups of at most
:data:`LOCKSTEP_MAX_RUNS`: each iteration is one compiled call for all of them, then one
Python pass over the runs per Pinocchio routine; a noisy model plant joins a group when no
other task of the chunk reads its generator. The other runs (noisy model plants that share a
generator, in the compiled lane alone; everything else in the generic lane) run one by one
as they come, so tasks that share a noise generator read it in task order; such tasks always
share a chunk
(:func:`shared_state_spans`), since each chunk carries its own copy of what its tasks hold.
Every result is bit-identical to
the serial ``track`` call of the same task (only ``wall_time`` differs), except that
:func:`track_batch` leaves out the per-iteration ``diagnostics`` unless asked
(``diagnostics=True``): they are most of a result's size, and a sweep's results travel back
from its workers.
"""

from __future__ import annotations

import copy
import os
import pickle
import threading
import uuid
import warnings
from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import BatchError, ParameterError
from fpik_pin.generators import generator_ids, joined, keep_together, shared_state_spans
from fpik_pin.plant import Plant
from fpik_pin.progress import progress_bar
from fpik_pin.robot import Robot
from fpik_pin.solvers import Solver
from fpik_pin.tracking import PAPER_SCHEDULE, Schedule, TrackResult, fast
from fpik_pin.tracking.driver import run_one
from fpik_pin.tracking.run import MAX_GRID_POINTS, Run, prepare

#: Runs per lockstep group at most: larger groups cost more per run (their Pinocchio data and
#: workspaces no longer stay in the CPU caches; measured in benchmarks/run.py).
LOCKSTEP_MAX_RUNS = 32
#: Runs per chunk at least in :func:`default_chunks` (where there are enough): a lockstep
#: group of 8 cost about 7 % more per run than one of 32, one of 16 about 2 %.
MIN_CHUNK = 8


class SharedGeneratorWarning(UserWarning):
    """Tasks of :func:`track_batch` share a noise generator, so fewer chunks run at once."""


#: What a failing task does in :func:`track_batch`.
ERRORS = ("raise", "return")


@dataclass
class TrackTask:
    """The arguments of one :func:`~fpik_pin.tracking.track` call.

    Attributes:
        robot: The nominal model.
        plant: The real arm (must be picklable for a process pool or a cluster).
        targets: Target poses, pose12 rows, shape (K, 12).
        q0: Start configuration, shape (nq,).
        solver: Default: the paper's FPI. Each run works on its own copy.
        schedule: Iterations per grid point.
        s: Grid values (default as in ``track``).
        joint_limits: ``"clamp"`` (default) or ``"ignore"`` (as in ``track``).
    """

    robot: Robot
    plant: Plant
    targets: np.ndarray
    q0: np.ndarray
    solver: Solver | None = None
    schedule: Schedule | Callable[[int], int] = field(default=PAPER_SCHEDULE)
    s: np.ndarray | None = None
    joint_limits: str = "clamp"

    def __dask_tokenize__(self) -> str:
        """The task's key for dask: a new random token at every submission.

        dask hashes a submission's arguments to name it; hashing the robots, plants and
        arrays field by field costs about as much as running the task (measured: 40 ms per
        chunk of 16 paper-arm tasks, in the submitting process). A fresh token also keeps
        dask from handing back a result still held from an earlier submission of the same
        task instead of running it (a token kept per object did, between two calls).
        """
        return uuid.uuid4().hex

    def run(self) -> TrackResult:
        """The serial run: ``track`` on a fresh copy of the solver."""
        return run_one(self.prepared())

    def prepared(self, checked: dict[int, np.ndarray] | None = None) -> Run:
        """The run's checked inputs, on a fresh copy of the solver (reset at q0).

        ``checked``: targets arrays already validated, by ``id`` (see
        :func:`fpik_pin.tracking.driver.prepare`).
        """
        # The copy shares the task's robots (models are not state): an oracle's exact model
        # stays its plant's, as the compiled lane requires.
        shared = {
            id(r): r for r in (self.robot, getattr(self.plant, "robot", None)) if r is not None
        }
        solver = copy.deepcopy(self.solver, shared) if self.solver is not None else None
        return prepare(
            self.robot, self.plant, self.targets, self.q0, solver, self.schedule, self.s,
            self.joint_limits, checked=checked,
        )  # fmt: skip


@dataclass(frozen=True)
class TaskFailure:
    """A task of :func:`track_batch` that raised instead of returning a result.

    Attributes:
        index: The task's position in ``tasks``.
        error: The exception's class name (e.g. ``"ParameterError"``).
        message: Its message (one line).
    """

    index: int
    error: str
    message: str

    def __str__(self) -> str:
        return f"task {self.index} failed: {self.error}: {self.message}"


def _failure(index: int, exc: BaseException) -> TaskFailure:
    # Plain data: an exception object may not pickle back from a worker.
    return TaskFailure(index, type(exc).__name__, (str(exc).splitlines() or [""])[0])


def run_chunk(
    tasks: Sequence[TrackTask],
    lockstep: bool = True,
    first: int = 0,
    keep_going: bool = False,
    diagnostics: bool = True,
) -> list[TrackResult | TaskFailure]:
    """Runs tasks in this process: lockstep groups where possible, the rest one by one.

    Args:
        tasks: The runs.
        lockstep: Allow lockstep groups (False: every task alone, as ``track`` runs it).
        first: The index of ``tasks[0]`` in the whole batch (for :class:`TaskFailure`).
        keep_going: A task that raises becomes a :class:`TaskFailure` in the list and the
            others still run (False: the exception propagates).
        diagnostics: Keep each result's per-iteration ``diagnostics`` (False: an empty dict;
            every other field as the serial run's).

    Returns:
        The results (or failures), in the order of ``tasks``.
    """
    results: list[TrackResult | TaskFailure | None] = [None] * len(tasks)
    groups: dict[tuple, list[tuple[int, Run]]] = {}
    # The tasks keep their targets alive, so their ids stay unique here.
    checked: dict[int, np.ndarray] = {}
    # A generator that one task alone reads may be read out of task order, in a group.
    reads = [generator_ids(task.plant) for task in tasks]
    readers = Counter(key for ids in reads for key in ids)
    for idx, task in enumerate(tasks):
        try:
            run = task.prepared(checked)
            own = all(readers[key] == 1 for key in reads[idx])
            key = fast.lockstep_key(run, noise=own) if lockstep else None
            if key is None:  # alone: in the compiled lane when it can, else the generic one
                results[idx] = run_one(run)
            else:
                groups.setdefault(key, []).append((idx, run))
        except Exception as exc:  # one task's failure must not lose the others
            if not keep_going:
                raise
            results[idx] = _failure(first + idx, exc)
    for members in groups.values():
        # Within the memory cap, by the largest row: a noisy run's draws make its row larger.
        size = min(LOCKSTEP_MAX_RUNS, *(fast.group_size(run) for _, run in members))
        for at in range(0, len(members), size):
            idxs, runs = zip(*members[at : at + size], strict=True)
            try:
                done = fast.track_compiled(runs, keep_going=keep_going)
                for idx, result in zip(idxs, done, strict=True):
                    ok = not isinstance(result, Exception)
                    results[idx] = result if ok else _failure(first + idx, result)
            except Exception as exc:  # the group as a whole (its workspace, say)
                if not keep_going:
                    raise
                for idx in idxs:
                    results[idx] = _failure(first + idx, exc)
    if not diagnostics:
        for result in results:
            if isinstance(result, TrackResult):
                result.diagnostics = {}
    return results  # type: ignore[return-value]


class _Packed:
    """A chunk's tasks, or its results, pickled once: one buffer for an executor to carry.

    A dask cluster otherwise serializes the objects itself, each array its own frame, and
    its scheduler unpickles a submission's arguments: in the sweep of benchmarks/sweep.py
    that cost the submitting process over twice the CPU time (0.7 s against 0.3 s a
    sweep). Pickled with protocol 5 (dask's), the buffer goes out of band, a frame of its
    own that is not copied into the message. The token is random for dask's key (see
    :meth:`TrackTask.__dask_tokenize__`): the same bytes submitted again must run again.
    """

    __slots__ = ("data",)

    def __init__(self, data: bytes | memoryview) -> None:
        self.data = data

    @classmethod
    def of(cls, obj: object) -> _Packed:
        """``obj`` pickled (raises what ``pickle.dumps`` raises for an object that cannot)."""
        return cls(pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))

    def unpack(self) -> Any:
        """The object packed."""
        return pickle.loads(self.data)

    def __reduce_ex__(self, protocol: int) -> tuple:
        if protocol >= 5:
            return (_Packed, (pickle.PickleBuffer(self.data),))
        return (_Packed, (bytes(self.data),))

    def __dask_tokenize__(self) -> str:
        return uuid.uuid4().hex


class _Targets:
    """A worker's result's ``targets`` left out: the first ``rows`` rows of its task's.

    The submitting process has them; they are about a third of a result's bytes (the sweep
    of benchmarks/sweep.py).
    """

    __slots__ = ("rows",)

    def __init__(self, rows: int) -> None:
        self.rows = rows


def _task_targets(task: TrackTask) -> np.ndarray:
    # As the run's checks see them (float, no copy when they are float already).
    return checks.real_array("targets", task.targets)


def _leave_out_targets(tasks: Sequence[TrackTask], results: list) -> None:
    """Leaves out each result's ``targets`` that are its task's first rows, bit for bit.

    In place: such a result's ``targets`` becomes a :class:`_Targets`.
    """
    for task, result in zip(tasks, results, strict=True):
        if isinstance(result, TrackResult):
            own, rows = _task_targets(task), len(result.targets)
            if own.dtype == result.targets.dtype and np.array_equal(own[:rows], result.targets):
                result.targets = _Targets(rows)  # type: ignore[assignment]


def _restore_targets(tasks: Sequence[TrackTask], results: list) -> None:
    """Undoes :func:`_leave_out_targets` from the submitting process's tasks, in place.

    Each result gets a copy: a result that travelled owns its arrays.
    """
    for task, result in zip(tasks, results, strict=True):
        if isinstance(result, TrackResult) and isinstance(result.targets, _Targets):
            result.targets = _task_targets(task)[: result.targets.rows].copy()


def _pack(tasks: list[TrackTask], indices: list[int], out: list) -> _Packed | None:
    """The tasks at ``indices``, packed; a task that does not pickle fails alone.

    Such a task's failure goes to ``out`` at its index, and the index leaves ``indices``
    (in place); None when none is left. So do the later tasks that read a noise generator
    it reads: the serial runs read that stream after it.
    """
    try:
        return _Packed.of([tasks[i] for i in indices])
    except Exception:
        unread: dict[int, int] = {}  # generator id -> the task left out that reads it first
        for i in list(indices):
            failure = _pickling_failure(tasks[i], i)
            keys = generator_ids(tasks[i].plant)
            after = sorted({unread[key] for key in keys if key in unread})
            if failure is None and after:
                failure = TaskFailure(
                    i, "PicklingError",
                    f"task {after[0]}, which cannot be sent to the executor, reads a noise "
                    "generator this task reads, before it: its noise would not be the serial "
                    "run's",
                )  # fmt: skip
            if failure is not None:
                out[i] = failure
                indices.remove(i)
                for key in keys:
                    unread.setdefault(key, i)
        return _Packed.of([tasks[i] for i in indices]) if indices else None


def _run_packed(chunk: _Packed, lockstep: bool, first: int, diagnostics: bool) -> _Packed:
    """:func:`run_chunk` on a packed chunk, in the worker; its results packed likewise.

    The results leave out the targets the submitting process has (:func:`_leave_out_targets`).
    """
    tasks = chunk.unpack()
    results = run_chunk(tasks, lockstep, first, True, diagnostics)
    _leave_out_targets(tasks, results)
    return _Packed.of(results)


def _run_copied(
    chunk: Sequence[TrackTask],
    lockstep: bool,
    first: int,
    diagnostics: bool,
    alone: threading.Lock,
) -> list[TrackResult | TaskFailure]:
    """:func:`run_chunk` on a thread, on the chunk's own copy of what its tasks hold.

    A Robot computes in its one Pinocchio data, so chunks on threads that read one robot (a
    sweep's nominal model) would read each other's kinematics. One copy for the chunk keeps
    what its tasks share shared, as a pickle does for a worker. A chunk that cannot be copied
    (a task holds a lock, say) runs on the caller's objects with ``alone`` held: one at a time.
    """
    try:
        own = copy.deepcopy(list(chunk))
    except Exception:  # what does not copy does not pickle either: no other worker has it
        with alone:
            return run_chunk(chunk, lockstep, first, True, diagnostics)
    return run_chunk(own, lockstep, first, True, diagnostics)


def _check_tasks(tasks: object) -> list[TrackTask]:
    try:
        tasks = list(tasks)  # type: ignore[call-overload]
    except TypeError:
        raise ParameterError(
            f"tasks must be a sequence of TrackTask, got {type(tasks).__name__}"
        ) from None
    for i, task in enumerate(tasks):
        if not isinstance(task, TrackTask):
            raise ParameterError(
                f"tasks[{i}] is a {type(task).__name__}, not a TrackTask "
                "(e.g. TrackTask(robot, plant, targets, q0))"
            )
        try:
            rows = np.shape(task.targets)[0] if np.ndim(task.targets) else 0
        except ValueError:  # ragged: the task's run names it
            rows = 0
        if rows > MAX_GRID_POINTS:  # before pickling it for a worker would copy it whole
            raise ParameterError(
                f"tasks[{i}].targets has {rows} rows; at most {MAX_GRID_POINTS:g} grid points "
                "in one run"
            )
    return tasks


def _pickling_failure(task: TrackTask, index: int) -> TaskFailure | None:
    """The failure of a task that does not pickle (None if it does)."""
    try:
        pickle.dumps(task)
    except Exception as why:
        cause = (str(why).splitlines() or [""])[0]
        return TaskFailure(
            index, "PicklingError",
            f"the task cannot be sent to the executor ({cause}); its robot, plant and solver "
            "must pickle",
        )  # fmt: skip
    return None


def _chunk_failed(
    tasks: list[TrackTask], indices: list[int], exc: BaseException
) -> list[TaskFailure]:
    """Failures for tasks the executor could not run, naming those that do not pickle."""
    return [
        _pickling_failure(task, i) or _failure(i, exc)
        for task, i in zip(tasks, indices, strict=True)
    ]


def default_chunks(tasks: int, workers: int) -> list[int]:
    """:func:`track_batch`'s chunk sizes for ``tasks`` tasks on ``workers`` workers.

    Guided: each chunk takes a ``2 * workers``-th of the tasks still left, at most one
    lockstep group (:data:`LOCKSTEP_MAX_RUNS`: a larger chunk gains nothing per iteration
    and holds all its results in the worker at once) and at least :data:`MIN_CHUNK` runs, or
    a quarter of an even share when the tasks are fewer (``tasks / (4 * workers)``); where
    that would leave a sliver, the last two chunks split what is left evenly. The chunks
    shrink towards the end, so the workers run out of work nearly together: with equal
    chunks of 32, one worker sat idle for about half a chunk's time at the end of every
    sweep of the benchmark. One worker has nothing to balance: it gets the fewest chunks of
    at most a lockstep group, of even sizes.

    Args:
        tasks: The tasks, a whole number >= 0.
        workers: The chunks run at once, a whole number >= 1.

    Returns:
        The chunk sizes, in order; they add up to ``tasks``.
    """
    if workers == 1:
        k = -(-tasks // LOCKSTEP_MAX_RUNS)
        return [tasks // k + (i < tasks % k) for i in range(k)]
    floor = max(1, min(MIN_CHUNK, -(-tasks // (4 * workers))))
    sizes, left = [], tasks
    while left > 0:
        size = min(left, LOCKSTEP_MAX_RUNS, max(floor, -(-left // (2 * workers))))
        if 0 < left - size < floor:
            size = -(-left // 2)
        sizes.append(size)
        left -= size
    return sizes


def track_batch(
    tasks: Sequence[TrackTask],
    executor: Executor | None = None,
    *,
    chunk_size: int | None = None,
    workers: int | None = None,
    lockstep: bool = True,
    progress: bool = False,
    errors: str = "raise",
    diagnostics: bool = False,
) -> list[TrackResult] | list[TrackResult | TaskFailure]:
    """Runs many independent tracking tasks, in parallel, with results equal to serial runs.

    Args:
        tasks: The runs (see :class:`TrackTask`); robots, plants and solvers must pickle for
            every executor but a ``ThreadPoolExecutor``, since each chunk goes as one pickle
            (Robot and ModelPlant do). A task that does not fails alone, or with the later
            tasks that read a noise generator it reads (their noise would differ). On threads each
            chunk runs on its own copy too (one that cannot be copied on the tasks' own
            objects, one such chunk at a time): a Robot is not safe on two threads at once.
        executor: Where chunks run. Default: a process pool of ``workers`` processes
            (created and shut down here). Any :class:`concurrent.futures.Executor` works, for example
            ``distributed.Client(...).get_executor()`` for a dask cluster, or a
            ``ThreadPoolExecutor`` (no parallelism for the Python parts).
        chunk_size: Tasks per submission, a whole number >= 1 (default: chunks that shrink
            towards the end, :func:`default_chunks` for ``workers``). Larger chunks amortize
            more per lockstep iteration, up to a group's size. Tasks whose plants read one
            noise generator go in one chunk, as far apart as they are (see
            :func:`shared_state_spans`): give each plant its own (``rng.spawn(n)``) to keep
            a noisy Monte-Carlo parallel.
        workers: How many chunks the executor runs at once, a whole number >= 1 (default:
            this machine's CPUs). Sets the default chunks and the default pool's size; for a
            dask cluster, its workers' threads (``sum(client.nthreads().values())``).
        lockstep: Run compatible FPI tasks of a chunk together (see the module doc).
        progress: A tqdm bar over the chunks (on a terminal only).
        errors: What a failing task does. ``"raise"`` (default): every task still runs, then
            a :class:`~fpik_pin.exceptions.BatchError` names the first failed task's index
            and carries every finished result (``.results``, None where a task failed) and
            the failures (``.failures``). ``"return"``: the list holds a
            :class:`TaskFailure` in place of each failed task's result.
        diagnostics: Also return each run's per-iteration ``diagnostics``
            (:attr:`~fpik_pin.tracking.TrackResult.diagnostics`). Default: left out in the
            worker (an empty dict), since a sweep wants the grid points' q, poses, errors and
            counts, and the diagnostics are most of a result (paper arm, 3500 iterations:
            56-168 KB of its 150-260 KB).

    Returns:
        One :class:`~fpik_pin.tracking.TrackResult` per task, in order (with
        ``errors="return"``, a :class:`TaskFailure` where a task failed). ``wall_time`` of a
        lockstep run is its group's time divided by the group's size. The tasks' own plants
        are left as they were (each chunk reads a copy; on threads, but for a chunk that
        cannot be copied): their generators do not move on as after the serial runs, so
        :func:`run_chunk` is the way to continue a stream in this process.

    Raises:
        ParameterError: Tasks that are not :class:`TrackTask` objects, a bad ``chunk_size``,
            ``workers``, ``lockstep``, ``progress``, ``errors``, ``diagnostics`` or
            ``executor``.
        BatchError: With ``errors="raise"``, when any task failed.
    """
    tasks = _check_tasks(tasks)
    lockstep = checks.flag("lockstep", lockstep)
    progress = checks.flag("progress", progress)
    diagnostics = checks.flag("diagnostics", diagnostics)
    checks.choice("errors", errors, ERRORS)
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise ParameterError(
            f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}"
        )
    if chunk_size is not None:
        chunk_size = checks.whole("chunk_size", chunk_size, 1)
    if workers is None:
        workers = os.cpu_count() or 1
    workers = checks.whole("workers", workers, 1)
    if not tasks:
        return []
    own = executor is None
    if chunk_size is None:
        sizes = default_chunks(len(tasks), workers)
    else:
        k = -(-len(tasks) // chunk_size)
        sizes = [chunk_size] * (k - 1) + [len(tasks) - chunk_size * (k - 1)]
    spans = shared_state_spans(tasks)
    planned, sizes = len(sizes), keep_together(sizes, spans)
    if len(sizes) < planned:
        a, b = max(joined(spans), key=lambda block: block[1] - block[0])
        warnings.warn(
            f"tasks {a} to {b} read noise generators that several of them share, so they go "
            f"in one chunk to read them as serial runs do: {len(sizes)} chunks instead of "
            f"{planned}; give each noisy plant a generator of its own (rng.spawn(n)) to run "
            "them in parallel",
            SharedGeneratorWarning,
            stacklevel=2,
        )
    starts = [0, *np.cumsum(sizes[:-1]).tolist()]
    chunks = [tasks[i : i + size] for i, size in zip(starts, sizes, strict=True)]
    pool = ProcessPoolExecutor(max_workers=min(workers, len(chunks))) if own else executor
    out: list[TrackResult | TaskFailure | None] = [None] * len(tasks)
    try:
        # Threads share this process's objects: nothing to carry, but a copy each.
        packed = not isinstance(pool, ThreadPoolExecutor)
        alone = threading.Lock()
        jobs: list[tuple[list[int], Any]] = []  # (task indices, future or exception)
        for first, chunk in zip(starts, chunks, strict=True):
            indices = list(range(first, first + len(chunk)))
            try:
                if packed:
                    blob = _pack(tasks, indices, out)
                    if blob is None:  # no task of the chunk pickles
                        continue
                    job = pool.submit(_run_packed, blob, lockstep, first, diagnostics)
                else:
                    job = pool.submit(_run_copied, chunk, lockstep, first, diagnostics, alone)
            except Exception as exc:  # the executor refused it (shut down, broken)
                job = exc
            jobs.append((indices, job))
        bar = None
        if progress:
            bar = progress_bar(total=len(jobs), desc="track_batch", unit="chunk", leave=False)
        for indices, job in jobs:
            try:
                if isinstance(job, Exception):
                    raise job
                results = job.result()
                if packed:
                    results = results.unpack()
                    _restore_targets([tasks[i] for i in indices], results)
            except Exception as exc:  # the chunk never ran or its worker died
                results = _chunk_failed([tasks[i] for i in indices], indices, exc)
            for i, result in zip(indices, results, strict=True):
                # A chunk with a task left out numbers its failures from its first task.
                out[i] = replace(result, index=i) if isinstance(result, TaskFailure) else result
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
    finally:
        if own:
            pool.shutdown()
    failures = [r for r in out if isinstance(r, TaskFailure)]
    if failures and errors == "raise":
        more = f" (and {len(failures) - 1} more)" if len(failures) > 1 else ""
        results = [None if isinstance(r, TaskFailure) else r for r in out]
        raise BatchError(f"{len(failures)} of {len(tasks)} tasks failed; {failures[0]}{more}",
                         results, failures)  # fmt: skip
    return out


__all__ = [
    "ERRORS",
    "LOCKSTEP_MAX_RUNS",
    "MIN_CHUNK",
    "SharedGeneratorWarning",
    "TaskFailure",
    "TrackTask",
    "default_chunks",
    "keep_together",
    "run_chunk",
    "shared_state_spans",
    "track_batch",
]
