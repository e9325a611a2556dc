"""Watching a run live: the real arm, the nominal ghost, the target and the measured path.

:class:`LiveView` takes the state of a running loop (``update(q, target, measured)``, cheap: it
keeps the positions and hands a frame to a drawing process at most ``max_fps`` times a
second, never waiting: :class:`FrameSender` drops a frame the process has no room for). The
process has its own interpreter, robots and meshcat server (on localhost,
:func:`~fpik_pin.viz.live.new_visualizer`), so drawing never competes with the loop for
Python's lock, and a slow browser only makes frames late, never the loop.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import time
from collections.abc import Callable

import numpy as np

from fpik_pin.robot import Robot
from fpik_pin.viz.figures import (
    MEASURED_PATH_COLOR,
    TARGET_PATH_COLOR,
    Triad,
    add_path,
    homogeneous,
)
from fpik_pin.viz.scene import _make_figure

#: Default bound of the frames sent per second.
MAX_FPS = 20.0
#: At most this many points of each path are kept (older ones are dropped evenly).
MAX_POINTS = 2000
#: Default bound of the path points kept per second (a drawn path needs no more).
POINT_RATE = 500.0
#: Seconds allowed for the drawing process to start its server (or to end).
STARTUP_TIMEOUT = 60.0
#: Frames the hand-off holds; beyond, a frame is dropped rather than waited for.
QUEUE_FRAMES = 2
#: Seconds :meth:`LiveView.close` waits to hand off the last state and the stop message.
CLOSE_TIMEOUT = 5.0


class FrameSender:
    """The producer side of a live view: cheap updates, a frame at most every ``1 / max_fps``.

    An update costs a clock reading, and a copy of the target and measured positions at most
    ``point_rate`` times a second (the paths' points; the latest state always goes with a
    frame). It never waits: when the hand-off is full (the drawing process is behind), the
    frame is dropped and its path points go with the next one.

    Args:
        put: Hands a frame off; raises :class:`queue.Full` when it cannot take one now.
        max_fps: At most this many frames per second, > 0.
        clock: The time [s] (a monotonic clock).
        point_rate: At most this many path points kept per second, > 0.

    Attributes:
        frames: Frames handed off. dropped: Frames dropped because the hand-off was full.
    """

    def __init__(
        self,
        put: Callable[[tuple], None],
        max_fps: float = MAX_FPS,
        clock: Callable[[], float] = time.perf_counter,
        point_rate: float = POINT_RATE,
    ):
        from fpik_pin.exceptions import ParameterError

        for name, value in (("max_fps", max_fps), ("point_rate", point_rate)):
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ParameterError(f"{name} must be a number > 0, got {value!r}")
        self.period = 1.0 / float(max_fps)
        self._point_period = 1.0 / float(point_rate)
        self._put, self._clock = put, clock
        self._last = self._last_point = -np.inf
        self._latest: tuple | None = None
        self._latest_kept = False
        self._targets: list[np.ndarray] = []
        self._measured: list[np.ndarray] = []
        self.frames = 0
        self.dropped = 0

    def update(self, q: np.ndarray, target: np.ndarray, measured: np.ndarray | None) -> None:
        """The loop's latest state: q [rad or m], the target and the measured pose (pose12).

        The arrays are read now or by the next frame (:meth:`send`), not kept.
        """
        self._latest = (q, target, measured)
        now = self._clock()
        self._latest_kept = now - self._last_point >= self._point_period
        if self._latest_kept:
            self._last_point = now
            self._keep(target, measured)
        if now - self._last >= self.period:
            self._last = now
            self.send()

    def _keep(self, target: np.ndarray, measured: np.ndarray | None) -> None:
        self._targets.append(np.array(target[9:12], dtype=float))
        if measured is not None:
            self._measured.append(np.array(measured[9:12], dtype=float))

    def send(self, put: Callable[[tuple], None] | None = None) -> bool:
        """Hands the latest state and the new path points off (with ``put``, else the default).

        Returns:
            Whether the frame was taken (False: nothing to send, or dropped).
        """
        if self._latest is None:
            return False
        q, target, measured = self._latest
        if not self._latest_kept:  # the paths end where the frame is
            self._latest_kept = True
            self._keep(target, measured)
        frame = (np.array(q, dtype=float), np.array(target, dtype=float), self._targets,
                 self._measured)  # fmt: skip
        try:
            (put or self._put)(frame)
        except queue.Full:
            self.dropped += 1
            return False
        self._targets, self._measured = [], []
        self.frames += 1
        return True


class LiveView:
    """A live meshcat scene fed by a running loop (see the module doc).

    Args:
        nominal: The solver's model (drawn as the translucent ghost when ``real`` is given).
        real: The real arm's model, drawn solid; None: the nominal model is drawn solid.
        max_fps: At most this many frames per second, > 0.
    """

    def __init__(self, nominal: Robot, real: Robot | None = None, *, max_fps: float = MAX_FPS):
        # fork: a script needs no __main__ guard (spawn would re-run it); the child uses only
        # its copies of the robots and its own server.
        methods = mp.get_all_start_methods()
        ctx = mp.get_context("fork" if "fork" in methods else "spawn")
        self._queue = ctx.Queue(maxsize=QUEUE_FRAMES)
        self._sender = FrameSender(self._queue.put_nowait, max_fps)  # checks max_fps first
        self.period = self._sender.period
        self._urls = ctx.Queue()
        self._proc = ctx.Process(
            target=_serve, args=(nominal, real, self._queue, self._urls), daemon=True
        )
        self._proc.start()
        self._url = self._urls.get(timeout=STARTUP_TIMEOUT)

    @property
    def frames(self) -> int:
        """Frames handed to the drawing process so far."""
        return self._sender.frames

    @property
    def dropped_frames(self) -> int:
        """Frames dropped because the drawing process was behind (the loop never waits)."""
        return self._sender.dropped

    def url(self) -> str:
        """Where to open the viewer."""
        return self._url

    def update(self, q: np.ndarray, target: np.ndarray, measured: np.ndarray | None) -> None:
        """The loop's latest state: q [rad or m], the target and the measured pose (pose12).

        Cheap: the positions are kept, and a frame is handed to the drawing process only
        when the last one is older than 1 / max_fps and the process has room for it.
        """
        self._sender.update(q, target, measured)

    def close(self, *, keep_server: bool = False) -> None:
        """Sends the last state, then ends the drawing process (and its server).

        Args:
            keep_server: Leave the process and its server running (they end with Python).
        """
        alive = self._proc.is_alive()
        if alive:  # the last state is worth a short wait
            self._sender.send(lambda frame: self._queue.put(frame, timeout=CLOSE_TIMEOUT))
        if keep_server:
            return
        if alive:
            try:
                self._queue.put(None, timeout=CLOSE_TIMEOUT)
            except queue.Full:
                pass
        self._proc.join(timeout=STARTUP_TIMEOUT)
        if self._proc.is_alive():
            self._proc.terminate()
        # A dead or stuck reader must not block this process's exit on the queue's pipe.
        self._queue.cancel_join_thread()
        self._queue.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _serve(nominal: Robot, real: Robot | None, queue, urls) -> None:
    """The drawing process: a meshcat server, the figures, then one frame per message."""
    from fpik_pin.viz.live import close, new_visualizer

    vis = new_visualizer()
    try:
        urls.put(vis.url())
        arm = real if real is not None else nominal
        size = float(np.linalg.norm(np.diff(arm.joint_positions(arm.neutral()), axis=0)).sum())
        radius = max(0.01 * size, 1e-3)
        figures = [_make_figure(arm, "live/arm", radius, ghost=False)]
        if real is not None:
            figures.append(_make_figure(nominal, "live/ghost", radius, ghost=True))
        triad = Triad("live/target", 0.08 * size, 0.1 * radius)
        for figure in [*figures, triad]:
            figure.add(vis)
        targets: list[np.ndarray] = []
        measured: list[np.ndarray] = []
        while True:
            item = queue.get()
            while item is not None and not queue.empty():  # late: draw only the newest
                targets += item[2]
                measured += item[3]
                item = queue.get()
            if item is None:
                break
            q, target, new_targets, new_measured = item
            targets += new_targets
            measured += new_measured
            for points in (targets, measured):
                if len(points) > MAX_POINTS:
                    del points[::2]
            for figure in figures:
                for node, T in figure.transforms(q).items():
                    vis[node].set_transform(T)
            vis[triad.node].set_transform(homogeneous(target[:9].reshape(3, 3), target[9:12]))
            add_path(vis, "live/target_path", np.array(targets), TARGET_PATH_COLOR, 0.4 * radius)
            if measured:
                add_path(
                    vis, "live/measured_path", np.array(measured), MEASURED_PATH_COLOR, 0.4 * radius
                )
    finally:
        close(vis)


__all__ = ["MAX_FPS", "MAX_POINTS", "FrameSender", "LiveView"]
