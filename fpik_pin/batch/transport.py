"""How a batch's chunks travel to where they run, and their results back.

To a process (a pool's, a cluster's) a chunk goes as one pickle (:class:`Packed`), its
robots as references a worker thread reads once (:mod:`fpik_pin.batch.robot_cache`), and its
results come back as one, without the targets the submitting process has
(:func:`run_packed`, :func:`restore_targets`). A task that does not pickle fails alone, with
the later tasks that read a noise generator it reads (:func:`pack`). On a thread a chunk runs
on its own deep copy (:func:`run_copied`): a Robot is not safe on two threads at once.
"""

from __future__ import annotations

import copy
import pickle
import threading
import uuid
from collections.abc import Sequence
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.batch import robot_cache
from fpik_pin.batch.tasks import TaskFailure, TrackTask, run_chunk, task_failure
from fpik_pin.generators import generator_ids
from fpik_pin.tracking import TrackResult


class Packed:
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
    def of(cls, obj: object, digests: robot_cache.Digests | None = None) -> Packed:
        """``obj`` pickled (raises what ``pickle.dumps`` raises for an object that cannot).

        With ``digests``, its robots go as references a worker thread reads once
        (:func:`fpik_pin.batch.robot_cache.dumps`).
        """
        if digests is not None:
            return cls(robot_cache.dumps(obj, digests))
        return cls(pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))

    def unpack(self) -> Any:
        """The object packed."""
        return pickle.loads(self.data)

    def __reduce_ex__(self, protocol: int) -> tuple:
        if protocol >= 5:
            return (Packed, (pickle.PickleBuffer(self.data),))
        return (Packed, (bytes(self.data),))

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


def restore_targets(tasks: Sequence[TrackTask], results: list) -> None:
    """Undoes :func:`_leave_out_targets` from the submitting process's tasks, in place.

    Each result gets a copy: a result that travelled owns its arrays.
    """
    for task, result in zip(tasks, results, strict=True):
        if isinstance(result, TrackResult) and isinstance(result.targets, _Targets):
            result.targets = _task_targets(task)[: result.targets.rows].copy()


def pack(
    tasks: list[TrackTask],
    indices: list[int],
    out: list,
    digests: robot_cache.Digests | None = None,
) -> Packed | None:
    """The tasks at ``indices``, packed; a task that does not pickle fails alone.

    Such a task's failure goes to ``out`` at its index, and the index leaves ``indices``
    (in place); None when none is left. So do the later tasks that read a noise generator
    it reads: the serial runs read that stream after it. ``digests``: the call's robots'
    digests (one table for all its chunks; default: a table for this chunk).
    """
    digests = robot_cache.Digests() if digests is None else digests
    try:
        return Packed.of([tasks[i] for i in indices], digests)
    except Exception:
        unread: dict[int, int] = {}  # generator id -> the task left out that reads it first
        for i in list(indices):
            failure = pickling_failure(tasks[i], i)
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
        return Packed.of([tasks[i] for i in indices], digests) if indices else None


def run_packed(chunk: Packed, lockstep: bool, first: int, diagnostics: bool) -> Packed:
    """:func:`run_chunk` on a packed chunk, in the worker; its results packed likewise.

    The results leave out the targets the submitting process has (:func:`_leave_out_targets`).
    """
    tasks = chunk.unpack()
    results = run_chunk(tasks, lockstep, first, True, diagnostics)
    _leave_out_targets(tasks, results)
    return Packed.of(results)


def run_copied(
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


def pickling_failure(task: TrackTask, index: int) -> TaskFailure | None:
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


def chunk_failed(
    tasks: list[TrackTask], indices: list[int], exc: BaseException
) -> list[TaskFailure]:
    """Failures for tasks the executor could not run, naming those that do not pickle."""
    return [
        pickling_failure(task, i) or task_failure(i, exc)
        for task, i in zip(tasks, indices, strict=True)
    ]


__all__ = [
    "Packed",
    "chunk_failed",
    "pack",
    "pickling_failure",
    "restore_targets",
    "run_copied",
    "run_packed",
]
