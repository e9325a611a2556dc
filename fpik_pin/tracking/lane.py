"""A lane: what makes a tracking run's iterations for the one loop, and the generic lane.

:func:`fpik_pin.tracking.driver.drive` owns the grid, the schedule, the stop statuses and the
results; a lane makes the iterations (:class:`Lane`), a grid point's worth per call, and hands
back each run's arrays (:class:`Outcome`). :class:`GenericLane` runs any solver on any plant
(an online :class:`~fpik_pin.tracking.online.Tracker` fed by ``plant.measure``); the compiled
lane is :mod:`fpik_pin.tracking.fast`.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

import numpy as np

from fpik_pin.exceptions import MeasurementError, StepRejectedError, TrackingError
from fpik_pin.tracking.commit import stop_status
from fpik_pin.tracking.run import Run
from fpik_pin.tracking.sensor import Reader, first_reading


class Outcome(NamedTuple):
    """What a lane hands back for one run."""

    Q: np.ndarray
    M: np.ndarray
    diagnostics: dict[str, np.ndarray]
    measurements: int
    dropped: int
    iteration_q: np.ndarray
    iteration_measured: np.ndarray
    position_only: bool = False


class Lane(Protocol):
    """One way of making iterations: see :class:`GenericLane` and the compiled lane."""

    def live(self) -> bool:
        """Whether any run is still going."""
        ...

    def iterate(self, i: int, k: int) -> list[tuple[int, str]]:
        """Iteration i (at grid point k) of every live run: the runs that stopped, and why."""
        ...

    def point(self, i: int, k: int, count: int) -> tuple[int, list[tuple[int, str]]]:
        """Up to ``count`` iterations at grid point k from iteration i, as :func:`iterate_point`.

        Returns the next iteration's number and the runs that stopped, and why.
        """
        ...

    def record(self, k: int) -> None:
        """Grid point k is done: keep every live run's q and measured pose."""
        ...

    def outcome(self, b: int) -> Outcome:
        """Run b's recorded arrays, diagnostics and counts."""
        ...


def iterate_point(lane: Lane, i: int, k: int, count: int) -> tuple[int, list[tuple[int, str]]]:
    """``count`` iterations of ``lane`` at grid point k, or fewer when no run is left.

    Iteration numbers count on while any run is live; the iteration in which the last run
    stopped is not counted.
    """
    stopped: list[tuple[int, str]] = []
    for _ in range(count):
        stopped += lane.iterate(i, k)
        if not lane.live():
            break
        i += 1
    return i, stopped


class GenericLane:
    """Any solver, any plant, one run: an online Tracker fed by ``plant.measure``."""

    def __init__(self, run: Run, view: Any = None):
        from fpik_pin.tracking.online import Tracker

        self.run = run
        self.reader = Reader(run.plant)
        f0 = first_reading(self.reader, run.q0)
        self.tracker = Tracker(
            run.robot,
            run.solver,
            joint_limits=run.joint_limits,
            record=run.record == "iterations",
            view=view,
            **run.guards.options(),
        )
        self.tracker.position_only = self.reader.position_only
        self.tracker.start(run.q0.copy(), f0)  # the solver was reset at q0 by prepare()
        self.going = True
        self.Q: list[np.ndarray] = []
        self.M: list[np.ndarray] = []
        self.infos: list[dict[str, float]] = []

    def live(self) -> bool:
        """See :meth:`Lane.live`."""
        return self.going

    def iterate(self, i: int, k: int) -> list[tuple[int, str]]:
        """See :meth:`Lane.iterate`."""
        tracker = self.tracker
        try:
            command = tracker.step(self.run.targets[k], checked=True)
        except StepRejectedError as exc:
            self.going = False
            return [(0, stop_status(exc.code, k))]
        self.infos.append({**tracker.last_info, "grid_index": k})
        try:
            f_new = self.reader.read(command)
            if self.reader.position_only and not tracker.position_only:
                # The reading reaches the tracker as a pose12 with a made-up rotation.
                tracker.switch_to_positions()
        except MeasurementError as exc:  # a plant fault: keep what was tracked, say why
            self.going = False
            return [(0, f"plant fault at grid point {k}: {exc}")]
        try:
            tracker.observe(f_new)  # a lost reading keeps the last measured state
        except (MeasurementError, TrackingError) as exc:  # max_lost or an error bound
            self.going = False
            return [(0, f"watchdog at grid point {k}: {exc}")]
        return []

    def point(self, i: int, k: int, count: int) -> tuple[int, list[tuple[int, str]]]:
        """See :meth:`Lane.point`."""
        return iterate_point(self, i, k, count)

    def record(self, k: int) -> None:
        """See :meth:`Lane.record`."""
        self.Q.append(self.tracker.q.copy())
        self.M.append(self.tracker.measured.copy())

    def outcome(self, b: int) -> Outcome:
        """See :meth:`Lane.outcome`."""
        n, done = self.run.robot.nq, len(self.Q)
        # step_norm and grid_index exist even when no step was taken, as in the compiled lane.
        keys = dict.fromkeys(("step_norm", "grid_index", *(k for i in self.infos for k in i)))
        diagnostics = {
            key: np.array([info.get(key, np.nan) for info in self.infos], dtype=float)
            for key in keys
        }
        iq, im = self.tracker.history
        return Outcome(
            np.array(self.Q).reshape(done, n),
            np.array(self.M).reshape(done, 12),
            diagnostics,
            self.reader.measurements,
            self.tracker.dropped,  # the plant's lost readings and the guards' drops
            iq,
            im,
            self.tracker.position_only,  # a refused position-only reading did not count
        )


__all__ = [
    "GenericLane",
    "Lane",
    "Outcome",
    "iterate_point",
]
