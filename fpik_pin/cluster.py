"""dask set up for sweeps: :func:`local_cluster`, :func:`client` and the workers' settings.

:func:`fpik_pin.batch.track_batch` runs on any executor, a dask cluster's included
(``client.get_executor()``). A dask worker as dask configures it by default samples the
stack of the task it runs every 10 ms for its profiler (``distributed.worker.profile``).
Each sample runs on the worker's event loop thread and needs the GIL, which the task's
Python loop (one pass over the runs per iteration, for their Pinocchio calls) then hands
over: in a sweep of the paper arm the event loop threads used about 0.55 s more CPU per
sweep with it on (the sweep: 3.5 s of work), time the two cores no longer give the tasks
(benchmarks/sweep.py; docs/speed.md). :data:`WORKER_CONFIG` turns it off; dask's dashboard
then shows no profile for these workers, the rest (task stream, memory) as before.

* :func:`local_cluster`: a ``LocalCluster`` of single-threaded worker processes with
  :data:`WORKER_CONFIG`.
* A remote cluster's workers read their settings where they start: start each with
  :data:`WORKER_ENV` in its environment (``dask worker ADDRESS --nthreads 1`` and, e.g.,
  ``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False``), or dask's YAML configuration.
* :func:`client`: a ``Client`` of either (a cluster object or a scheduler's address, the same
  call) that gathers results from the workers directly, not relayed by the scheduler.

distributed is imported here only when a function is called (``import fpik_pin`` does not
need it).
"""

from __future__ import annotations

import copy
from typing import Any

from fpik_pin import checks
from fpik_pin.exceptions import ParameterError

#: dask settings of a sweep's workers (dotted keys, as ``dask.config.set`` takes them).
WORKER_CONFIG: dict[str, Any] = {"distributed.worker.profile.enabled": False}
#: The same settings as environment variables, for workers started as ``dask worker``.
WORKER_ENV: dict[str, str] = {
    "DASK_" + key.upper().replace(".", "__"): str(value) for key, value in WORKER_CONFIG.items()
}


def local_cluster(n_workers: int | None = None, **kwargs: Any) -> Any:
    """A dask ``LocalCluster`` for :func:`~fpik_pin.batch.track_batch`.

    Worker processes of one thread each (the runs hold the GIL between their compiled
    calls, so more threads per worker would not run more of them at once), with
    :data:`WORKER_CONFIG`, no dashboard.

    Args:
        n_workers: Worker processes, a whole number >= 1 (default: one per CPU).
        **kwargs: More ``LocalCluster`` arguments (``threads_per_worker``, ``processes`` and
            the workers' ``config`` are set here).

    Returns:
        A started ``distributed.LocalCluster`` (a context manager: close it when done).

    Raises:
        ParameterError: A bad ``n_workers``, or ``threads_per_worker``, ``processes`` or
            ``config`` among ``kwargs``.
    """
    import dask
    from distributed import LocalCluster

    if n_workers is not None:
        n_workers = checks.whole("n_workers", n_workers, 1)
    fixed = sorted({"threads_per_worker", "processes"} & set(kwargs))
    if fixed:
        raise ParameterError(
            f"local_cluster fixes {', '.join(fixed)} (one thread per worker process); "
            "pass n_workers and other LocalCluster arguments"
        )
    if "config" in kwargs:
        raise ParameterError(
            "local_cluster sets the workers' config; use dask.config.set around it"
        )
    kwargs.setdefault("dashboard_address", None)
    with dask.config.set(WORKER_CONFIG):
        # Each nanny hands its worker this config, at start and at every restart: a copy, as
        # leaving dask.config.set restores the nested settings in place.
        settings = {"distributed": copy.deepcopy(dask.config.get("distributed"))}
        return LocalCluster(
            n_workers=n_workers, threads_per_worker=1, processes=True, config=settings, **kwargs
        )


def client(where: Any, *, direct: bool = True, **kwargs: Any) -> Any:
    """A dask ``Client`` for :func:`~fpik_pin.batch.track_batch`, local or remote alike.

    Args:
        where: A cluster object (e.g. :func:`local_cluster`'s) or a scheduler's address
            (``"tcp://host:8786"``).
        direct: Gather results from the workers directly (the client must reach them). False:
            through the scheduler, dask's default, which sends every result twice.
        **kwargs: More ``Client`` arguments.

    Returns:
        A connected ``distributed.Client`` (a context manager: close it when done).
    """
    from distributed import Client

    direct = checks.flag("direct", direct)
    return Client(where, direct_to_workers=direct, **kwargs)


__all__ = ["WORKER_CONFIG", "WORKER_ENV", "client", "local_cluster"]
