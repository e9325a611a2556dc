"""dask set up for sweeps: :func:`local_cluster`, :func:`client` and the workers' settings.

:func:`fpik_pin.batch.track_batch` runs on any executor, a dask cluster's included
(``client.get_executor()``). On a machine whose cores the workers use up, what else a
cluster's processes do takes cores from the runs. Three things here cut it
(benchmarks/sweep.py; docs/speed.md):

* **The worker profiler is off.** A dask worker samples the running task's stack every
  10 ms on its event loop thread, which then needs the GIL that the task's Python loop
  holds (about 0.55 s more CPU per 3.5 s sweep with it on).
* **Slower housekeeping.** dask's event-loop watchdog (every 20 ms), memory monitor
  (100 ms) and system monitor (500 ms) wake every worker and, on a ``LocalCluster``, the
  submitting process's scheduler and nannies. Idle, the 2-worker cluster used 6 % of a core
  in the submitting process and 4 % in each worker; at 1 s / 1 s / 2 s, 1.7 % and 0.6 %.
  The watchdog still warns of a loop blocked for 3 s; a worker over its memory limit is
  caught within a second instead of 0.1 s.
* **Each worker process on its own CPU**, on request (:func:`pin_worker`, ``pin=True``:
  for a machine the sweep has to itself). A worker's event loop
  thread wakes up beside the task's thread and takes the GIL in turn; each time, Linux may
  move the task's thread to the other core, whose caches do not hold its data. A run's
  thread CPU with a thread waking every 10 ms beside it: 1.96 s unpinned, 1.46 s with the
  process on one CPU (1.60 s and 1.51 s without that thread). In the whole sweep, with the
  housekeeping turned down, it gained about 4 %; on a machine shared with other work a
  pinned worker cannot move off a busy CPU, so it is not the default.

:data:`WORKER_CONFIG` holds the first two; :func:`local_cluster` applies them to its
scheduler, nannies and workers, and pins its workers if asked. A remote cluster's workers
read their
settings where they start: start each with :data:`WORKER_ENV` in its environment and,
to pin them, ``--preload fpik_pin.cluster`` (``dask worker ADDRESS --nworkers N --nthreads 1
--name HOST --preload fpik_pin.cluster``: workers ``HOST-0`` .. ``HOST-<N-1>`` go to the
machine's CPUs in turn). :func:`client` connects to either (a cluster object or a
scheduler's address, the same call) and gathers results from the workers directly, not
relayed by the scheduler.

distributed is imported here only when a function is called (``import fpik_pin`` does not
need it).
"""

from __future__ import annotations

import copy
import os
from typing import Any

from fpik_pin import checks
from fpik_pin.exceptions import ParameterError

#: dask settings of a sweep's cluster (dotted keys, as ``dask.config.set`` takes them).
WORKER_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}
#: The same settings as environment variables, for workers started as ``dask worker``
#: (dask reads ``_`` in a name as the key's ``-``; a shell takes no ``-`` in a name).
WORKER_ENV: dict[str, str] = {
    "DASK_" + key.upper().replace(".", "__").replace("-", "_"): str(value)
    for key, value in WORKER_CONFIG.items()
}


def local_cluster(n_workers: int | None = None, *, pin: bool = False, **kwargs: Any) -> Any:
    """A dask ``LocalCluster`` for :func:`~fpik_pin.batch.track_batch`.

    Worker processes of one thread each (the runs hold the GIL between their compiled
    calls, so more threads per worker would not run more of them at once), with
    :data:`WORKER_CONFIG` for the scheduler, the nannies and the workers. The scheduler's
    HTTP routes go to a free port: dask starts them even when told there is no dashboard
    (``dashboard_address=None`` means its default, port 8787: dask/distributed#8136), so a
    second cluster would warn about the port.

    Args:
        n_workers: Worker processes, a whole number >= 1 (default: one per CPU).
        pin: Pin worker ``i`` to this process's CPU ``i`` (in turn, if there are more
            workers than CPUs; see :func:`pin_worker`): for a machine the sweep has to
            itself. Left off (the default) where other work shares the CPUs unevenly, or
            several clusters run: a pinned worker cannot move to an idle CPU.
        **kwargs: More ``LocalCluster`` arguments (``threads_per_worker``, ``processes`` and
            the workers' ``config`` are set here; a ``preload`` list, or dask's configured
            one, is kept).

    Returns:
        A started ``distributed.LocalCluster`` (a context manager: close it when done).

    Raises:
        ParameterError: A bad ``n_workers`` or ``pin``, or ``threads_per_worker``,
            ``processes`` or ``config`` among ``kwargs``.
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
    if checks.flag("pin", pin):
        # Passing preload replaces dask's configured list: start from it.
        preload = kwargs.get("preload", dask.config.get("distributed.worker.preload")) or []
        kwargs["preload"] = [*([preload] if isinstance(preload, str) else preload), __name__]
    kwargs.setdefault("dashboard_address", ":0")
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


def pin_worker(worker: Any) -> int | None:
    """Pins every thread of this dask worker's process to one CPU, chosen by its name.

    A worker named ``i`` or ``NAME-i`` (``LocalCluster`` names its workers 0, 1, ...;
    ``dask worker --nworkers N --name NAME`` names them ``NAME-0`` ...) goes to CPU ``i``
    of those this process may use, in turn. Threads started later inherit it. Linux only
    (``os.sched_setaffinity``). The number is all it goes by: a single ``dask worker
    --name node-12`` goes to CPU 12 (modulo the CPUs), and a cluster that scales up and
    down numbers its new workers on, so two of them may share a CPU while another idles
    (use ``pin=False`` there).

    Args:
        worker: The ``distributed.Worker`` (as dask passes it to a preload).

    Returns:
        The CPU, or None where the name has no number or the system cannot (or may not) pin.
    """
    number = str(worker.name).rsplit("-", 1)[-1]
    if not number.isdigit() or not hasattr(os, "sched_setaffinity"):
        return None
    cpus = sorted(os.sched_getaffinity(0))
    cpu = cpus[int(number) % len(cpus)]
    try:
        threads = [int(tid) for tid in os.listdir("/proc/self/task")]
    except OSError:  # no /proc: this thread alone (those it starts inherit it)
        threads = [0]
    for tid in threads:
        try:
            os.sched_setaffinity(tid, {cpu})
        except ProcessLookupError:  # the thread ended meanwhile
            pass
        except OSError:  # not allowed here (some sandboxes): the worker runs unpinned
            return None
    return cpu


def dask_setup(worker: Any) -> None:
    """The hook dask calls in a worker started with ``--preload fpik_pin.cluster``.

    Args:
        worker: The starting ``distributed.Worker``: pinned by :func:`pin_worker`.
    """
    pin_worker(worker)


__all__ = ["WORKER_CONFIG", "WORKER_ENV", "client", "dask_setup", "local_cluster", "pin_worker"]
