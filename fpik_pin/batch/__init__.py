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

One job a module: :mod:`~fpik_pin.batch.tasks` (:class:`TrackTask`, :func:`run_chunk`: a
chunk run in one process), :mod:`~fpik_pin.batch.transport` (a chunk carried to a worker
process or thread and its results back), :mod:`~fpik_pin.batch.robot_cache` (the robots a
worker thread reads once and keeps between chunks), :mod:`~fpik_pin.batch.dispatch` (:func:`track_batch`:
the chunks cut and submitted to an executor).
"""

from fpik_pin.batch.dispatch import (
    ERRORS,
    MIN_CHUNK,
    SharedGeneratorWarning,
    default_chunks,
    track_batch,
)
from fpik_pin.batch.tasks import LOCKSTEP_MAX_RUNS, TaskFailure, TrackTask, run_chunk
from fpik_pin.generators import keep_together, shared_state_spans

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
