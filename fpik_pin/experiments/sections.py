"""Where ``fpik paper``'s time goes: its jobs timed where they run, summed per section.

The sections overlap on the process pool (the noise runs share the cores with the comparison
runs, the figures and the pages), so a section's time is the sum over its jobs of the time
each took in its worker: wall time, which grows when other jobs share the cores, and CPU time
(user + sys of that process), which hardly does. The command's own totals are measured once,
over the whole command (the CPU total counts every process: the main one and the pool's).
"""

from __future__ import annotations

import functools
import os
import resource
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from typing import Any

#: The sections of ``fpik paper``, in the order the report lists them.
SECTIONS = ("runs", "loading", "diagnostics", "figures", "pages", "noise study", "report")


def cpu_seconds() -> float:
    """User + sys CPU time of this process [s]."""
    t = os.times()
    return t.user + t.system


def children_cpu_seconds() -> float:
    """User + sys CPU time of this process's finished (waited-for) children [s]."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(fn: Callable[..., Any], *args: Any) -> tuple[Any, float, float]:
    """``(fn(*args), wall [s], CPU [s])``, measured in the process that runs it."""
    t, c = time.perf_counter(), cpu_seconds()
    value = fn(*args)
    return value, time.perf_counter() - t, cpu_seconds() - c


class InlineExecutor(Executor):
    """Runs each submitted call at once in this process (``fpik paper --workers 1``)."""

    def submit(self, fn, /, *args, **kwargs) -> Future:  # noqa: D102 (Executor's)
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller by future.result(), as a pool does
            future.set_exception(exc)
        return future


@dataclass
class Timings:
    """Per section, the summed wall and CPU time of its jobs; the command's totals.

    Attributes:
        wall: Section -> summed job wall time [s].
        cpu: Section -> summed job CPU time [s].
        jobs: Section -> number of jobs.
        total_wall: The whole command [s] (set by :meth:`finish`).
        total_cpu: User + sys of every process of the command [s] (set by :meth:`finish`).
    """

    wall: dict[str, float] = field(default_factory=dict)
    cpu: dict[str, float] = field(default_factory=dict)
    jobs: dict[str, int] = field(default_factory=dict)
    total_wall: float = 0.0
    total_cpu: float = 0.0
    _t0: float = field(default_factory=time.perf_counter, repr=False)
    _c0: float = field(default_factory=lambda: cpu_seconds() + children_cpu_seconds(), repr=False)

    def add(self, section: str, wall: float, cpu: float) -> None:
        """Adds one job's times to ``section``."""
        self.wall[section] = self.wall.get(section, 0.0) + wall
        self.cpu[section] = self.cpu.get(section, 0.0) + cpu
        self.jobs[section] = self.jobs.get(section, 0) + 1

    def collect(self, section: str, future: Future) -> Any:
        """The value of a :func:`timed` job's future; its times go to ``section``."""
        value, wall, cpu = future.result()
        self.add(section, wall, cpu)
        return value

    def run(self, section: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """Runs ``fn(*args, **kwargs)`` here, timed into ``section``."""
        value, wall, cpu = timed(functools.partial(fn, **kwargs), *args)
        self.add(section, wall, cpu)
        return value

    def finish(self) -> None:
        """Stops the totals (after the pool is shut down, so its workers' CPU is counted)."""
        self.total_wall = time.perf_counter() - self._t0
        self.total_cpu = cpu_seconds() + children_cpu_seconds() - self._c0

    def line(self) -> str:
        """One line: the totals, then each section's CPU and wall time."""
        names = [s for s in SECTIONS if s in self.cpu] + [s for s in self.cpu if s not in SECTIONS]
        parts = [
            f"{name} {self.cpu[name]:.1f} s CPU / {self.wall[name]:.1f} s wall "
            f"({self.jobs[name]} job{'s' if self.jobs[name] != 1 else ''})"
            for name in names
        ]
        return (
            f"{self.total_wall:.1f} s wall, {self.total_cpu:.1f} s CPU (user + sys of every "
            f"process); per section, summed over its jobs: {'; '.join(parts)}"
        )


__all__ = [
    "SECTIONS",
    "InlineExecutor",
    "Timings",
    "children_cpu_seconds",
    "cpu_seconds",
    "timed",
]
