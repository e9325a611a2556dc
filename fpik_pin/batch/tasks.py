"""A batch's tasks and their run in one process: :class:`TrackTask`, :func:`run_chunk`.

:func:`run_chunk` runs a chunk of tasks where it is called (a worker, a thread, the caller):
runs of the compiled lane (:mod:`fpik_pin.tracking.fast`) that share the kernel, grid and
schedule go in lockstep, in groups of at most :data:`LOCKSTEP_MAX_RUNS`; a noisy model plant
joins a group when no other task of the chunk reads its generator; the others run one by one,
in task order. A task that raises becomes a :class:`TaskFailure` on request.
"""

from __future__ import annotations

import copy
import uuid
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fpik_pin.generators import generator_ids
from fpik_pin.plant import Plant
from fpik_pin.robot import Robot
from fpik_pin.solvers import Solver
from fpik_pin.tracking import PAPER_SCHEDULE, Schedule, TrackResult, fast
from fpik_pin.tracking.driver import run_one
from fpik_pin.tracking.guards import Guards
from fpik_pin.tracking.run import Run, prepare

#: Runs per lockstep group at most: larger groups cost more per run (their Pinocchio data and
#: workspaces no longer stay in the CPU caches; measured in benchmarks/run.py). Both
#: :func:`run_chunk` and :func:`~fpik_pin.batch.default_chunks` read it here, at each call.
LOCKSTEP_MAX_RUNS = 32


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
        max_step, max_lost, repeated, max_innovation, max_position_error,
            max_orientation_error, max_model_residual: The guards, as in ``track`` (each off
            by default; a task with any of them set runs alone, in the generic lane).
    """

    robot: Robot
    plant: Plant
    targets: np.ndarray
    q0: np.ndarray
    solver: Solver | None = None
    schedule: Schedule | Callable[[int], int] = field(default=PAPER_SCHEDULE)
    s: np.ndarray | None = None
    joint_limits: str = "clamp"
    max_step: Any = None
    max_lost: int | None = None
    repeated: str = "accept"
    max_innovation: float | None = None
    max_position_error: float | None = None
    max_orientation_error: float | None = None
    max_model_residual: float | None = None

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
            guards={name: getattr(self, name) for name in Guards._fields},
        )  # fmt: skip


@dataclass(frozen=True)
class TaskFailure:
    """A task of :func:`~fpik_pin.batch.track_batch` that raised instead of returning a result.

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


def task_failure(index: int, exc: BaseException) -> TaskFailure:
    """The failure of the task at ``index`` that raised ``exc``."""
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
            results[idx] = task_failure(first + idx, exc)
    for members in groups.values():
        # Within the memory cap, by the largest row: a noisy run's draws make its row larger.
        size = min(LOCKSTEP_MAX_RUNS, *(fast.group_size(run) for _, run in members))
        for at in range(0, len(members), size):
            idxs, runs = zip(*members[at : at + size], strict=True)
            try:
                done = fast.track_compiled(runs, keep_going=keep_going)
                for idx, result in zip(idxs, done, strict=True):
                    ok = not isinstance(result, Exception)
                    results[idx] = result if ok else task_failure(first + idx, result)
            except Exception as exc:  # the group as a whole (its workspace, say)
                if not keep_going:
                    raise
                for idx in idxs:
                    results[idx] = task_failure(first + idx, exc)
    if not diagnostics:
        for result in results:
            if isinstance(result, TrackResult):
                result.diagnostics = {}
    return results  # type: ignore[return-value]


__all__ = ["LOCKSTEP_MAX_RUNS", "TaskFailure", "TrackTask", "run_chunk", "task_failure"]
