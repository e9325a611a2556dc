"""The robots a worker thread keeps between chunks (fpik_pin.batch.robot_cache)."""

from __future__ import annotations

import copy
import pickle
import threading
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.batch import TrackTask, robot_cache, track_batch
from fpik_pin.batch.transport import Packed
from fpik_pin.perturb import perturbed_twin
from tests.helpers import Q0, scenario1_targets

SCHEDULE = fp.Schedule(first=4, first_points=2, rest=2)


@pytest.fixture(autouse=True)
def _fresh():
    robot_cache.forget()
    yield
    robot_cache.forget()


def _unpack(obj, digests):
    return pickle.loads(pickle.dumps(Packed.of(obj, digests), protocol=5)).unpack()


def test_a_thread_reads_each_robot_once_and_serves_later_chunks_with_it(nominal, exact):
    digests = robot_cache.Digests()
    first = _unpack([nominal, exact, nominal], digests)
    second = _unpack({"again": nominal, "twin": exact}, digests)
    assert first[0] is first[2] is second["again"]
    assert first[1] is second["twin"] and first[0] is not first[1]
    assert first[0] is not nominal  # a copy of the caller's, as any unpickled robot
    np.testing.assert_array_equal(first[1].pose12(Q0), exact.pose12(Q0))
    assert len(robot_cache.kept()) == 2


def test_equal_but_distinct_robots_stay_distinct_in_a_chunk(nominal):
    """An oracle's exact model must be its plant's object: identity is kept as pickled."""
    clone = copy.deepcopy(nominal)
    digests = robot_cache.Digests()
    a, b, c = _unpack([nominal, clone, nominal], digests)
    assert a is c and a is not b
    d, e = _unpack([clone, nominal], digests)  # a later chunk: the thread's robots again
    assert {id(d), id(e)} == {id(a), id(b)} and d is not e


def test_a_robot_changed_between_calls_is_read_again(nominal):
    robot = copy.deepcopy(nominal)
    first = _unpack([robot], robot_cache.Digests())[0]
    robot.name = "renamed"  # a new call makes new digests
    again = _unpack([robot], robot_cache.Digests())[0]
    assert again is not first and again.name == "renamed" and first.name == nominal.name


def test_each_thread_keeps_its_own_robots(nominal):
    digests = robot_cache.Digests()
    blob = pickle.dumps(Packed.of([nominal], digests), protocol=5)
    mine = pickle.loads(blob).unpack()[0]
    theirs = []
    thread = threading.Thread(target=lambda: theirs.append(pickle.loads(blob).unpack()[0]))
    thread.start()
    thread.join()
    assert theirs[0] is not mine and pickle.loads(blob).unpack()[0] is mine


def test_the_table_keeps_at_most_kept_digests(nominal, monkeypatch):
    monkeypatch.setattr(robot_cache, "KEPT", 2)
    rng = np.random.default_rng(1)
    twins = [perturbed_twin(nominal, rng)[0] for _ in range(3)]
    digests = robot_cache.Digests()
    first = _unpack(twins, digests)
    assert len(robot_cache.kept()) == 2  # the oldest one dropped
    again = _unpack(twins[1:], digests)
    assert again == first[1:]  # the same objects
    assert _unpack(twins[:1], digests)[0] is not first[0]


def test_track_batch_with_kept_robots_equals_serial_runs(nominal, exact):
    """Chunks on one worker that share robots (and an equal copy) give the serial results."""
    rng = np.random.default_rng(5)
    twins = [perturbed_twin(nominal, rng)[0] for _ in range(2)]
    clone = copy.deepcopy(nominal)
    targets = scenario1_targets(nominal, 5)
    tasks = [
        TrackTask(robot, fp.ModelPlant(twin), targets, Q0, solver(), SCHEDULE)
        for solver in (fp.FPISolver, fp.PseudoinverseSolver)
        for robot in (nominal, clone)
        for twin in (*twins, exact)
    ]
    tasks.append(TrackTask(nominal, fp.ModelPlant(exact), targets, Q0,
                           fp.make_solver("oracle", plant=fp.ModelPlant(exact)), SCHEDULE))  # fmt: skip
    serial = [task.run() for task in tasks]
    with ProcessPoolExecutor(max_workers=1) as pool:
        results = track_batch(tasks, pool, chunk_size=4, diagnostics=True)
    for a, b in zip(results, serial, strict=True):
        assert a.status == b.status and a.measurements == b.measurements
        for name in (*fp.TrackResult._ARRAYS, *fp.TrackResult._OPTIONAL_ARRAYS):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        for key in b.diagnostics:
            np.testing.assert_array_equal(a.diagnostics[key], b.diagnostics[key], err_msg=key)
