"""The live view's hand-off: a running loop's latest state in shared memory, never waited for.

The loop (:class:`StateWriter`) and the drawing process (:class:`StateReader`) share one block
of memory, made before the process starts (:class:`SharedState`): the latest (q, target)
behind a sequence counter, and two rings of path points (the target's and the measured tool
positions) with their write counts. The writer never waits, pickles or wakes anyone: an update
costs a clock reading, and at most ``point_rate`` times a second a write of the state and its
path points (a few dozen numbers). The reader takes the latest state and the points it has
not seen yet whenever it draws, at its own rate. Nothing here draws or imports meshcat.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from fpik_pin import checks

#: Default bound of the path points kept per second (a drawn path needs no more).
POINT_RATE = 500.0
#: Path points each ring holds: the reader may fall this far behind before it loses any
#: (at :data:`POINT_RATE`, 65 s without a frame).
RING_POINTS = 1 << 15

# The header's int64 slots.
_SEQ = 0  # odd while the writer writes the state
_COUNT = (1, 2)  # points written into the target ring, the measured ring
_FRAMES = 3  # frames drawn (written by the drawing side)
_LOST = 4  # points the reader lost (overwritten before it read them)
_DRAWN = (5, 6, 7)  # what the drawing side last finished drawing: the state's _SEQ, _COUNT
_HEADER = 8
#: Ring index of the target path, the measured path.
TARGET, MEASURED = 0, 1


class Frame(NamedTuple):
    """What the reader takes: the latest state and the path points new since its last read.

    Attributes:
        q: The loop's joint command [rad or m]. target: The target pose, pose12.
        targets, measured: New target and measured tool positions [m], shapes (n, 3), (m, 3).
    """

    q: np.ndarray
    target: np.ndarray
    targets: np.ndarray
    measured: np.ndarray


class SharedState:
    """The shared block: header, state and path rings (made before the drawing process starts).

    Args:
        nq: Joints of the state's q.
        capacity: Points each path ring holds, >= 1.
        ctx: A multiprocessing context (its ``RawArray``); default: the default context.
    """

    def __init__(self, nq: int, capacity: int = RING_POINTS, ctx=None):
        import multiprocessing as mp

        nq = checks.whole("nq", nq, 1)
        capacity = checks.whole("capacity", capacity, 1)
        ctx = ctx if ctx is not None else mp.get_context()
        self._raw = (
            ctx.RawArray("q", _HEADER),  # int64
            ctx.RawArray("d", nq + 12 + 2 * 3 * capacity),
        )
        self.nq, self.capacity = nq, capacity
        self._bind()

    def _bind(self) -> None:
        nq, cap = self.nq, self.capacity
        self.header = np.frombuffer(self._raw[0], dtype=np.int64)
        data = np.frombuffer(self._raw[1], dtype=np.float64)
        self.q, self.target = data[:nq], data[nq : nq + 12]
        self.rings = data[nq + 12 :].reshape(2, cap, 3)

    def __getstate__(self) -> dict:  # for a spawned drawing process: the raw blocks only
        return {"_raw": self._raw, "nq": self.nq, "capacity": self.capacity}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    @property
    def frames(self) -> int:
        """Frames the drawing side has drawn."""
        return int(self.header[_FRAMES])

    def count_frame(self) -> None:
        """The drawing side drew one more frame."""
        self.header[_FRAMES] += 1

    def mark_drawn(self, reader: StateReader) -> None:
        """The drawing side has drawn everything ``reader`` read (state and path points)."""
        self.header[list(_DRAWN)] = reader.position

    @property
    def all_drawn(self) -> bool:
        """Whether the last state and every path point written were drawn (and marked)."""
        return bool(np.array_equal(self.header[list(_DRAWN)], self.header[[_SEQ, *_COUNT]]))

    @property
    def lost_points(self) -> int:
        """Path points the reader lost (overwritten before it read them)."""
        return int(self.header[_LOST])


class StateWriter:
    """The loop's side: cheap updates, the state and path points written at a bounded rate.

    Args:
        shared: The shared block.
        point_rate: At most this many writes (state and path points) per second, > 0.
        clock: The time [s] (a monotonic clock).
    """

    def __init__(
        self,
        shared: SharedState,
        point_rate: float = POINT_RATE,
        clock: Callable[[], float] = time.perf_counter,
    ):
        point_rate = checks.real("point_rate", point_rate, above=0.0)
        self._shared, self._clock = shared, clock
        self._period = 1.0 / point_rate
        self._last = -np.inf
        self._latest: tuple | None = None

    def update(self, q: np.ndarray, target: np.ndarray, measured: np.ndarray | None) -> None:
        """The loop's latest state: q [rad or m], the target and the measured pose (pose12).

        The arrays are written now, or kept (not copied) until the next write or
        :meth:`flush`: the caller must not change them in place meanwhile.
        """
        now = self._clock()
        if now - self._last >= self._period:
            self._last = now
            self._latest = None
            self._write(q, target, measured)
        else:
            self._latest = (q, target, measured)

    def flush(self) -> None:
        """Writes the latest state if it was only kept (the run's end: the last state shows)."""
        if self._latest is not None:
            latest, self._latest = self._latest, None
            self._write(*latest)

    def _write(self, q: np.ndarray, target: np.ndarray, measured: np.ndarray | None) -> None:
        s = self._shared
        header = s.header
        header[_SEQ] += 1
        s.q[:] = q
        s.target[:] = target
        header[_SEQ] += 1
        self._push(TARGET, target)
        if measured is not None:
            self._push(MEASURED, measured)

    def _push(self, ring: int, pose: np.ndarray) -> None:
        s = self._shared
        n = int(s.header[_COUNT[ring]])
        s.rings[ring, n % s.capacity] = pose[9:12]
        s.header[_COUNT[ring]] = n + 1  # published after the point is in place


class StateReader:
    """The drawing side: the latest state and the path points it has not read yet.

    Args:
        shared: The shared block.
        retries: Reads of the state tried while the writer is writing it.
    """

    def __init__(self, shared: SharedState, retries: int = 100):
        self._shared = shared
        self._retries = retries
        self._seq = 0
        self._seen = [0, 0]
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def position(self) -> tuple[int, int, int]:
        """How far it has read: the state's sequence number, the points of each ring."""
        return (self._seq, *self._seen)

    def read(self) -> Frame | None:
        """What is new since the last read (a new state or new path points), or None."""
        state = self._state()
        points = self._points(TARGET), self._points(MEASURED)
        if state is not None:
            self._last = state
        elif self._last is None or not (len(points[0]) or len(points[1])):
            return None
        return Frame(*self._last, *points)

    def _state(self) -> tuple[np.ndarray, np.ndarray] | None:
        s = self._shared
        for _ in range(self._retries):
            seq = int(s.header[_SEQ])
            if seq == self._seq:
                return None
            if seq % 2:  # being written: the writer is a few assignments from done
                time.sleep(0)
                continue
            q, target = s.q.copy(), s.target.copy()
            if int(s.header[_SEQ]) == seq:
                self._seq = seq
                return q, target
        return None

    def _points(self, ring: int) -> np.ndarray:
        s, cap = self._shared, self._shared.capacity
        count = int(s.header[_COUNT[ring]])
        start = self._seen[ring]
        if count - start > cap:  # lapped: the oldest are gone
            s.header[_LOST] += count - start - cap
            start = count - cap
        points = s.rings[ring, np.arange(start, count) % cap].copy()
        # Points the writer overwrote while they were copied are not trusted.
        overwritten = int(s.header[_COUNT[ring]]) - cap - start
        if overwritten > 0:
            s.header[_LOST] += overwritten
            points = points[overwritten:]
        self._seen[ring] = count
        return points


__all__ = ["MEASURED", "POINT_RATE", "TARGET", "Frame", "SharedState", "StateReader", "StateWriter"]
