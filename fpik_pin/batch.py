"""Many independent runs: :func:`track_batch` on any executor, lockstep groups per chunk.

:func:`track_batch` runs independent :func:`~fpik_pin.tracking.track` calls (several
trajectories, or one trajectory against many model-error samples: a Monte-Carlo over
:func:`fpik_pin.perturb.perturbed_twin` plants) on a :class:`concurrent.futures.Executor`:
a process pool by default, or e.g. a dask.distributed client's ``client.get_executor()``.
The tasks are cut into chunks, one per submission. Inside a chunk, runs of the compiled lane
(:mod:`fpik_pin.tracking.fast`: a solver with a compiled kernel on a noise-free model plant)
that share the kernel, grid and schedule go in lockstep, in groups of at most
:data:`LOCKSTEP_MAX_RUNS`: each iteration is one compiled call for all of them, then one
Python pass over the runs per Pinocchio routine. Every result is bit-identical to the serial
``track`` call of the same task (only ``wall_time`` differs).
"""

from __future__ import annotations

import copy
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from fpik_pin.exceptions import ParameterError
from fpik_pin.plant import Plant
from fpik_pin.robot import Robot
from fpik_pin.solvers import Solver
from fpik_pin.tracking import PAPER_SCHEDULE, Schedule, TrackResult, fast
from fpik_pin.tracking.driver import Run, prepare, run_one

#: Runs per lockstep group at most: larger groups cost more per run (their Pinocchio data and
#: workspaces no longer stay in the CPU caches; measured in benchmarks/run.py).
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
        joint_limits: ``"ignore"`` or ``"clamp"`` (as in ``track``).
    """

    robot: Robot
    plant: Plant
    targets: np.ndarray
    q0: np.ndarray
    solver: Solver | None = None
    schedule: Schedule | Callable[[int], int] = field(default=PAPER_SCHEDULE)
    s: np.ndarray | None = None
    joint_limits: str = "ignore"

    def run(self) -> TrackResult:
        """The serial run: ``track`` on a fresh copy of the solver."""
        return run_one(self.prepared())

    def prepared(self, checked: dict[int, np.ndarray] | None = None) -> Run:
        """The run's checked inputs, on a fresh copy of the solver (reset at q0).

        ``checked``: targets arrays already validated, by ``id`` (see
        :func:`fpik_pin.tracking.driver.prepare`).
        """
        solver = copy.deepcopy(self.solver) if self.solver is not None else None
        return prepare(
            self.robot, self.plant, self.targets, self.q0, solver, self.schedule, self.s,
            self.joint_limits, checked=checked,
        )  # fmt: skip


def run_chunk(tasks: Sequence[TrackTask], lockstep: bool = True) -> list[TrackResult]:
    """Runs tasks in this process: lockstep groups where possible, the rest one by one.

    Args:
        tasks: The runs.
        lockstep: Allow lockstep groups (False: every task alone, as ``track`` runs it).

    Returns:
        The results, in the order of ``tasks``.
    """
    results: list[TrackResult | None] = [None] * len(tasks)
    groups: dict[tuple, list[tuple[int, Run]]] = {}
    # The tasks keep their targets alive, so their ids stay unique here.
    checked: dict[int, np.ndarray] = {}
    for idx, task in enumerate(tasks):
        run = task.prepared(checked)
        key = fast.lockstep_key(run) if lockstep else None
        if key is None:  # alone: in the compiled lane when it can, else the generic one
            results[idx] = run_one(run)
        else:
            groups.setdefault(key, []).append((idx, run))
    for members in groups.values():
        for at in range(0, len(members), LOCKSTEP_MAX_RUNS):
            idxs, runs = zip(*members[at : at + LOCKSTEP_MAX_RUNS], strict=True)
            for idx, result in zip(idxs, fast.track_compiled(runs), strict=True):
                results[idx] = result
    return results  # type: ignore[return-value]


def track_batch(
    tasks: Sequence[TrackTask],
    executor: Executor | None = None,
    *,
    chunk_size: int | None = None,
    lockstep: bool = True,
    progress: bool = False,
) -> list[TrackResult]:
    """Runs many independent tracking tasks, in parallel, with results equal to serial runs.

    Args:
        tasks: The runs (see :class:`TrackTask`); robots, plants and solvers must pickle for
            executors that run elsewhere (Robot and ModelPlant do).
        executor: Where chunks run. Default: a process pool with one worker per CPU (created
            and shut down here). Any :class:`concurrent.futures.Executor` works, for example
            ``distributed.Client(...).get_executor()`` for a dask cluster, or a
            ``ThreadPoolExecutor`` (no parallelism for the Python parts).
        chunk_size: Tasks per submission (default: the tasks spread evenly, four chunks per
            worker). Larger chunks amortize more per lockstep iteration.
        lockstep: Run compatible FPI tasks of a chunk together (see the module doc).
        progress: A tqdm bar over the chunks.

    Returns:
        One :class:`~fpik_pin.tracking.TrackResult` per task, in order. ``wall_time`` of a
        lockstep run is its group's time divided by the group's size.

    Raises:
        ParameterError: ``chunk_size`` < 1.
    """
    tasks = list(tasks)
    if not tasks:
        return []
    own = executor is None
    workers = os.cpu_count() or 1
    if chunk_size is None:
        chunk_size = max(1, -(-len(tasks) // (4 * workers)))
    if chunk_size < 1:
        raise ParameterError(f"chunk_size must be >= 1, got {chunk_size}")
    chunks = [tasks[i : i + chunk_size] for i in range(0, len(tasks), chunk_size)]
    pool = ProcessPoolExecutor(max_workers=min(workers, len(chunks))) if own else executor
    try:
        futures = [pool.submit(run_chunk, chunk, lockstep) for chunk in chunks]
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(futures), desc="track_batch", unit="chunk", leave=False)
        out: list[TrackResult] = []
        for future in futures:
            out.extend(future.result())
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        return out
    finally:
        if own:
            pool.shutdown()


__all__ = ["LOCKSTEP_MAX_RUNS", "TrackTask", "run_chunk", "track_batch"]
