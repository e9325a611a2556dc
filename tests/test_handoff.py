"""The live view's hand-off (viz/handoff.py): a loop's state in shared memory, never waited for."""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.viz.handoff import SharedState, StateReader, StateWriter

NQ = 3
#: The loop's rate in these tests [Hz] and the reader's frame period [s].
LOOP_HZ, FRAME_PERIOD = 10_000, 0.05


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _pose(k: float, y: float = 0.0) -> np.ndarray:
    return np.array([*np.eye(3).reshape(-1), k, y, 0.0])


def _run(writer, reader, clock, steps, lost_every=0):
    """A loop at LOOP_HZ, read every FRAME_PERIOD: the frames read, the last update."""
    frames, last = [], None
    for k in range(steps):
        clock.t = k / LOOP_HZ
        measured = None if lost_every and k % lost_every == 0 else _pose(k, 1.0)
        last = (np.full(NQ, float(k)), _pose(k), measured)
        writer.update(*last)
        if k % int(FRAME_PERIOD * LOOP_HZ) == 0:
            frames.append(reader.read())
    return frames, last


def test_the_writer_writes_at_a_bounded_rate_and_nothing_is_lost_at_close():
    """1 s at 10 kHz: at most point_rate (+1) writes; every point written is read once, in
    order; after flush the reader gets the last state and the paths end there."""
    shared, clock = SharedState(NQ), _Clock()
    writer, reader = StateWriter(shared, point_rate=500.0, clock=clock), StateReader(shared)
    frames, last = _run(writer, reader, clock, LOOP_HZ, lost_every=7)
    writer.flush()
    frames.append(reader.read())
    targets = np.concatenate([f.targets for f in frames if f is not None])
    measured = np.concatenate([f.measured for f in frames if f is not None])
    assert 400 <= len(targets) <= 502  # 500 a second, and the flushed last state
    assert np.all(np.diff(targets[:, 0]) > 0) and targets[-1, 0] == LOOP_HZ - 1
    assert np.all(measured[:, 0] % 7 != 0) and np.all(measured[:, 1] == 1.0)
    np.testing.assert_array_equal(frames[-1].q, last[0])
    np.testing.assert_array_equal(frames[-1].target, last[1])
    assert reader.read() is None  # nothing new
    shared.mark_drawn(reader)
    assert shared.all_drawn and shared.lost_points == 0
    writer.update(*last)  # a new state, not drawn yet
    writer.flush()
    assert not shared.all_drawn


def test_the_writer_keeps_only_references_between_writes():
    """Between two writes an update costs a clock reading: nothing is copied or written."""
    shared, clock = SharedState(NQ), _Clock()
    writer, reader = StateWriter(shared, point_rate=10.0, clock=clock), StateReader(shared)
    writer.update(np.zeros(NQ), _pose(0), _pose(0))
    assert reader.read().targets.tolist() == [[0, 0, 0]]
    clock.t = 0.05  # before the next write is due
    writer.update(np.ones(NQ), _pose(1), _pose(1))
    assert reader.read() is None
    writer.flush()
    frame = reader.read()
    assert frame.q.tolist() == [1.0] * NQ and frame.targets.tolist() == [[1, 0, 0]]


def test_a_reader_far_behind_loses_the_oldest_points_and_counts_them():
    shared, clock = SharedState(NQ, capacity=8), _Clock()
    writer, reader = StateWriter(shared, point_rate=1e9, clock=clock), StateReader(shared)
    for k in range(20):
        clock.t = float(k)
        writer.update(np.zeros(NQ), _pose(k), None)
    frame = reader.read()
    assert frame.targets[:, 0].tolist() == list(range(12, 20)) and len(frame.measured) == 0
    assert shared.lost_points == 12


def test_a_reader_never_takes_a_state_being_written():
    """While the sequence counter is odd (the writer mid-write) the reader takes no state."""
    shared = SharedState(NQ)
    reader = StateReader(shared, retries=3)
    shared.header[0] = 1
    assert reader.read() is None
    shared.header[0] = 2
    assert reader.read() is not None


def _double_in_child(shared: SharedState) -> None:
    shared.q[:] *= 2.0


def test_the_shared_state_travels_to_a_spawned_process():
    """Where there is no fork (the drawing process is spawned) the child sees the same memory."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    shared = SharedState(NQ, capacity=4, ctx=ctx)
    shared.q[:] = [1.0, 2.0, 3.0]
    child = ctx.Process(target=_double_in_child, args=(shared,))
    child.start()
    child.join(timeout=120)
    assert child.exitcode == 0
    assert shared.q.tolist() == [2.0, 4.0, 6.0]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"nq": 0}, "nq"), ({"nq": NQ, "capacity": 0}, "capacity")],
)
def test_bad_shared_state_sizes_are_refused(kwargs, match):
    with pytest.raises(fp.ParameterError, match=match):
        SharedState(**kwargs)


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), "fast"])
def test_a_bad_point_rate_is_refused(rate):
    with pytest.raises(fp.ParameterError, match="point_rate"):
        StateWriter(SharedState(NQ), point_rate=rate)
