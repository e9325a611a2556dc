"""Where a batch runs: :func:`track_batch` cuts the tasks into chunks and submits them.

The chunks (:func:`default_chunks`: shrinking towards the end, never splitting the tasks that
share a noise generator) go to any :class:`concurrent.futures.Executor` as
:mod:`fpik_pin.batch.transport` carries them; each runs as :func:`~fpik_pin.batch.run_chunk`
runs it, and the results come back in task order, a failed task named by its index.
"""

from __future__ import annotations

import os
import threading
import warnings
from collections.abc import Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import replace
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.batch import robot_cache, transport
from fpik_pin.batch import tasks as batch_tasks
from fpik_pin.batch.tasks import TaskFailure, TrackTask
from fpik_pin.exceptions import BatchError, ParameterError
from fpik_pin.generators import joined, keep_together, shared_state_spans
from fpik_pin.progress import progress_bar
from fpik_pin.tracking import TrackResult
from fpik_pin.tracking.run import MAX_GRID_POINTS

#: Runs per chunk at least in :func:`default_chunks` (where there are enough): a lockstep
#: group of 8 cost about 7 % more per run than one of 32, one of 16 about 2 %.
MIN_CHUNK = 8


class SharedGeneratorWarning(UserWarning):
    """Tasks of :func:`track_batch` share a noise generator, so fewer chunks run at once."""


#: What a failing task does in :func:`track_batch`.
ERRORS = ("raise", "return")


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
    cap = batch_tasks.LOCKSTEP_MAX_RUNS
    if workers == 1:
        k = -(-tasks // cap)
        return [tasks // k + (i < tasks % k) for i in range(k)]
    floor = max(1, min(MIN_CHUNK, -(-tasks // (4 * workers))))
    sizes, left = [], tasks
    while left > 0:
        size = min(left, cap, max(floor, -(-left // (2 * workers))))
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
        :func:`~fpik_pin.batch.run_chunk` is the way to continue a stream in this process.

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
        digests = robot_cache.Digests()  # each robot pickled and hashed once per call
        jobs: list[tuple[list[int], Any]] = []  # (task indices, future or exception)
        for first, chunk in zip(starts, chunks, strict=True):
            indices = list(range(first, first + len(chunk)))
            try:
                if packed:
                    blob = transport.pack(tasks, indices, out, digests)
                    if blob is None:  # no task of the chunk pickles
                        continue
                    job = pool.submit(transport.run_packed, blob, lockstep, first, diagnostics)
                else:
                    job = pool.submit(
                        transport.run_copied, chunk, lockstep, first, diagnostics, alone
                    )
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
                    transport.restore_targets([tasks[i] for i in indices], results)
            except Exception as exc:  # the chunk never ran or its worker died
                results = transport.chunk_failed([tasks[i] for i in indices], indices, exc)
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


__all__ = ["ERRORS", "MIN_CHUNK", "SharedGeneratorWarning", "default_chunks", "track_batch"]
