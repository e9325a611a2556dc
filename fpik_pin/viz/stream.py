"""Watching a run live: the real arm, the nominal ghost, the target and the measured path.

:class:`LiveView` takes the state of a running loop (``update(q, target, measured)``) and
leaves it in shared memory (:mod:`fpik_pin.viz.handoff`: a clock reading per update, a few
dozen numbers written at most 500 times a second; no pickling, no thread, no waiting). A
drawing process with its own interpreter, robots and meshcat server (on localhost,
:func:`~fpik_pin.viz.live.new_visualizer`) reads the latest state at most ``max_fps`` times a
second and sends meshcat only what changed: the moved nodes, and the paths' new points as short
segments a few times a second (the whole path now and then, to keep the scene small). It runs
at a lower OS priority and spends at most half its time drawing, so on a busy machine the loop
keeps the CPU. The scene is built before :class:`LiveView` returns, as a controller opens its
viewer before its first command.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import signal
import sys
import time

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import ConfigurationError
from fpik_pin.robot import Robot
from fpik_pin.viz.figures import (
    MEASURED_PATH_COLOR,
    TARGET_PATH_COLOR,
    Triad,
    add_path,
    homogeneous,
)
from fpik_pin.viz.handoff import POINT_RATE, Frame, SharedState, StateReader, StateWriter
from fpik_pin.viz.scene import _make_figure, frame_camera

#: Default bound of the frames drawn per second.
MAX_FPS = 20.0
#: At most this many points of each path are kept (older ones are dropped evenly).
MAX_POINTS = 2000
#: The paths' new points are sent at most this many times a second (and with the last frame).
PATH_FPS = 5.0
#: After this many segments a path is sent whole again (the scene keeps few nodes).
PATH_SEGMENTS = 20
#: The drawing process's niceness, the lowest priority: at 10 it still pushed other jobs onto
#: the loop's core on a busy 2-core machine (benchmarks/LIVE_VIEW.md).
NICENESS = 19
#: Seconds allowed for the drawing process to build its scene (or to end).
STARTUP_TIMEOUT = 60.0


class LiveView:
    """A live meshcat scene fed by a running loop (see the module doc).

    Args:
        nominal: The solver's model (drawn as the translucent ghost when ``real`` is given).
        real: The real arm's model, drawn solid; None: the nominal model is drawn solid.
        max_fps: At most this many frames per second, > 0.
        point_rate: At most this many state writes (and path points) per second, > 0.

    Raises:
        ParameterError: A bad robot, max_fps or point_rate.
        ConfigurationError: The drawing process failed to build its scene.
    """

    def __init__(
        self,
        nominal: Robot,
        real: Robot | None = None,
        *,
        max_fps: float = MAX_FPS,
        point_rate: float = POINT_RATE,
    ):
        nominal = checks.robot("nominal", nominal)
        real = None if real is None else checks.robot("real", real)
        max_fps = checks.real("max_fps", max_fps, above=0.0)
        self.period = 1.0 / max_fps
        # fork: a script needs no __main__ guard (spawn would re-run it); the child uses only
        # its copies of the robots and its own server.
        methods = mp.get_all_start_methods()
        ctx = mp.get_context("fork" if "fork" in methods else "spawn")
        self._shared = SharedState(nominal.nq, ctx=ctx)
        self._writer = StateWriter(self._shared, point_rate)
        self._stop = ctx.Event()
        ready = ctx.Queue()
        self._proc = ctx.Process(
            target=_serve,
            args=(nominal, real, self._shared, self._stop, ready, self.period),
            daemon=True,
        )
        self._proc.start()
        self._url = _wait_ready(ready, self._proc)

    @property
    def frames(self) -> int:
        """Frames drawn so far."""
        return self._shared.frames

    @property
    def lost_points(self) -> int:
        """Path points the drawing process never read (it fell a minute behind)."""
        return self._shared.lost_points

    @property
    def all_drawn(self) -> bool:
        """After :meth:`close`: whether the last state and every path point were drawn."""
        return self._shared.all_drawn

    def url(self) -> str:
        """Where to open the viewer."""
        return self._url

    def update(self, q: np.ndarray, target: np.ndarray, measured: np.ndarray | None) -> None:
        """The loop's latest state: q [rad or m], the target and the measured pose (pose12).

        Cheap, never waits (see :class:`~fpik_pin.viz.handoff.StateWriter`); the arrays may
        be read until the next update, so they must not be changed in place meanwhile.
        """
        self._writer.update(q, target, measured)

    def close(self, *, keep_server: bool = False) -> None:
        """Draws the last state and the paths' last points, then ends the drawing process.

        Args:
            keep_server: Leave the process and its server running (they end with Python);
                the last state is drawn within a frame period.
        """
        self._writer.flush()
        if keep_server:
            return
        self._stop.set()
        self._proc.join(timeout=STARTUP_TIMEOUT)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=STARTUP_TIMEOUT)

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _wait_ready(ready, proc) -> str:
    """The drawing process's URL once its scene is built (polled: it may die first)."""
    deadline = time.monotonic() + STARTUP_TIMEOUT
    while time.monotonic() < deadline:
        try:
            message = ready.get(timeout=0.1)
        except queue.Empty:
            if not proc.is_alive():
                message = "the drawing process ended before its scene was built"
            else:
                continue
        if isinstance(message, str) and message.startswith("http"):
            return message
        proc.join(timeout=1.0)
        raise ConfigurationError(f"live view: {message}")
    proc.terminate()
    raise ConfigurationError(f"live view: no scene after {STARTUP_TIMEOUT:g} s")


class GrowingPath:
    """A tool path drawn as it grows: new points as short segments, the whole path now and then.

    Args:
        node: The path's meshcat node. color: 0xRRGGBB. size: The dots' size [m].
        segments: Segments sent before the path is sent whole again (>= 1).
    """

    def __init__(self, node: str, color: int, size: float, segments: int = PATH_SEGMENTS):
        self.node, self.color, self.size, self.segments = node, color, size, segments
        self.points: list[np.ndarray] = []  # every point drawn (thinned to MAX_POINTS)
        self._new: list[np.ndarray] = []
        self._drawn = 0  # segments drawn since the path was last sent whole

    def extend(self, points: np.ndarray) -> None:
        """New points [m], shape (n, 3); the non-finite ones (lost readings) are skipped."""
        self._new.extend(p for p in points if np.all(np.isfinite(p)))

    def draw(self, vis) -> int:
        """Sends the new points; returns the meshcat objects sent (0: nothing new)."""
        if not self._new:
            return 0
        joint = self.points[-1:]  # the segment starts where the path ended
        self.points += self._new
        if len(self.points) > MAX_POINTS:
            del self.points[::2]
        if self._drawn >= self.segments:
            vis[self.node].delete()
            add_path(vis, f"{self.node}/whole", np.array(self.points), self.color, self.size)
            self._drawn = 0
        else:
            segment = np.array(joint + self._new)
            add_path(vis, f"{self.node}/{self._drawn}", segment, self.color, self.size)
            self._drawn += 1
        self._new = []
        return 2


class LiveScene:
    """The drawing side's scene: the arms, the target triad and the two paths.

    Only what changed is sent: a node whose transform is the one last sent is skipped, and
    the paths are sent at most ``path_fps`` times a second (and by :meth:`draw` with
    ``final``).

    Args:
        vis: The meshcat visualizer. nominal, real: As :class:`LiveView`'s.
        path_fps: At most this many path updates per second, > 0.
        clock: The time [s] (a monotonic clock).

    Attributes:
        sent: meshcat commands sent so far (transforms and objects).
    """

    def __init__(self, vis, nominal: Robot, real: Robot | None, *, path_fps: float = PATH_FPS,
                 clock=time.perf_counter):  # fmt: skip
        self.vis, self._clock = vis, clock
        self._path_period = 1.0 / checks.real("path_fps", path_fps, above=0.0)
        arm = real if real is not None else nominal
        joints = arm.joint_positions(arm.neutral())
        size = float(np.linalg.norm(np.diff(joints, axis=0), axis=1).sum())
        radius = max(0.01 * size, 1e-3)
        # Every pose the arm can reach is within `size` of its first joint: keep that in view.
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        frame_camera(vis, "live", joints[0] + max(size, 0.05) * corners)
        self.figures = [_make_figure(arm, "live/arm", radius, ghost=False)]
        if real is not None:
            self.figures.append(_make_figure(nominal, "live/ghost", radius, ghost=True))
        self.triad = Triad("live/target", 0.08 * size, 0.1 * radius)
        for figure in [*self.figures, self.triad]:
            figure.add(vis)
        self.paths = (
            GrowingPath("live/target_path", TARGET_PATH_COLOR, 0.4 * radius),
            GrowingPath("live/measured_path", MEASURED_PATH_COLOR, 0.4 * radius),
        )
        self._last: dict[str, np.ndarray] = {}
        self._last_paths = -np.inf
        self.sent = 0

    def draw(self, frame: Frame | None, *, final: bool = False) -> None:
        """Draws a frame (None: only the paths' pending points, when due or ``final``)."""
        if frame is not None:
            for figure in self.figures:
                for node, T in figure.transforms(frame.q).items():
                    self._set(node, T)
            target = frame.target
            self._set(self.triad.node, homogeneous(target[:9].reshape(3, 3), target[9:12]))
            self.paths[0].extend(frame.targets)
            self.paths[1].extend(frame.measured)
        now = self._clock()
        if final or now - self._last_paths >= self._path_period:
            sent = sum(path.draw(self.vis) for path in self.paths)
            if sent:
                self._last_paths = now
                self.sent += sent

    def _set(self, node: str, T: np.ndarray) -> None:
        last = self._last.get(node)
        if last is not None and np.array_equal(last, T):
            return
        self.vis[node].set_transform(T)
        self._last[node] = T
        self.sent += 1


def next_frame(period: float, start: float, end: float) -> float:
    """When the next frame may start [s] (the drawing process draws at most half the time).

    ``period`` after the last frame started, and no sooner than its drawing took again after
    it ended.

    Args:
        period: 1 / max_fps [s].
        start: When the last frame's drawing started [s].
        end: When it ended [s].
    """
    return max(start + period, end + (end - start))


def _serve(nominal: Robot, real: Robot | None, shared: SharedState, stop, ready, period: float):
    """The drawing process: a meshcat server and the scene, then a frame per period."""
    from fpik_pin.viz.live import close, new_visualizer

    if hasattr(os, "nice"):  # before the server starts: it inherits the priority
        os.nice(NICENESS)
    # A parent that ends without close() terminates this daemon process (SIGTERM): exit
    # through the finally below, which stops the server, rather than orphan it.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    # meshcat's clients share one zmq context, made at import; a forked copy of a context the
    # parent has used (a page written earlier, a viewer) has no I/O threads: its sockets hang.
    import zmq
    from meshcat import visualizer

    visualizer.ViewerWindow.context = zmq.Context()
    try:
        vis = new_visualizer()
    except Exception as exc:  # the parent reports it
        ready.put(f"meshcat failed to start: {exc}")
        return
    try:
        try:
            scene = LiveScene(vis, nominal, real)
        except Exception as exc:
            ready.put(f"the scene failed to build: {exc}")
            return
        ready.put(vis.url())
        reader = StateReader(shared)
        due = time.perf_counter()
        while True:
            stopped = stop.wait(max(0.0, due - time.perf_counter()))
            start = time.perf_counter()
            frame = reader.read()
            scene.draw(frame, final=stopped)
            if frame is not None:
                shared.count_frame()
            if stopped:  # the writer flushed before the stop: all was read and drawn
                shared.mark_drawn(reader)
                return
            due = next_frame(period, start, time.perf_counter())
    finally:
        close(vis)


__all__ = ["MAX_FPS", "MAX_POINTS", "GrowingPath", "LiveScene", "LiveView"]
