"""track_batch: results bit-identical to serial runs, on a process pool, threads and dask."""

from __future__ import annotations

import functools
import multiprocessing
import os
import warnings
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fpik_pin as fp
from fpik_pin.batch import (
    SharedGeneratorWarning,
    TaskFailure,
    TrackTask,
    keep_together,
    run_chunk,
    shared_state_spans,
    track_batch,
)
from fpik_pin.perturb import perturbed_twin
from fpik_pin.sensors import RegisteredPlant
from fpik_pin.solvers.fpi import AbstractRadiusWarning
from fpik_pin.tracking import fast
from tests.helpers import Q0, Sensor, scenario1_targets

SCHEDULE = fp.Schedule(first=8, first_points=2, rest=3)


def _tasks(nominal, exact):
    """A Monte-Carlo over twins (one lockstep group), a diverging FPI, and other solvers."""
    rng = np.random.default_rng(7)
    targets = scenario1_targets(nominal, 15)
    twins = [perturbed_twin(nominal, rng)[0] for _ in range(3)]
    tasks = [TrackTask(nominal, fp.ModelPlant(t), targets, Q0, None, SCHEDULE) for t in twins]
    wild = fp.FPISolver(R_a=1e9, lambda_a=1.0, limiter="off")
    tasks.append(
        TrackTask(nominal, fp.ModelPlant(exact), targets, np.full(8, 9999.0), wild, SCHEDULE)
    )
    tasks.append(
        TrackTask(
            nominal,
            fp.ModelPlant(exact),
            targets[:7],
            Q0,
            fp.FPISolver(counter_rotation="task", R_a="auto"),
            SCHEDULE,
        )
    )
    tasks.append(
        TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, fp.PseudoinverseSolver(), SCHEDULE)
    )
    noisy = fp.ModelPlant(exact, noise_std_position=1e-4, rng=np.random.default_rng(3))
    tasks.append(TrackTask(nominal, noisy, targets, Q0, fp.FPISolver(), SCHEDULE))
    return tasks


def _assert_identical(a: fp.TrackResult, b: fp.TrackResult, diagnostics: bool = True) -> None:
    """a equals the serial run b bit for bit (``diagnostics=False``: a has none, as asked)."""
    assert a.status == b.status
    assert a.measurements == b.measurements and a.dropped == b.dropped
    for name in (*fp.TrackResult._ARRAYS, *fp.TrackResult._OPTIONAL_ARRAYS):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    if not diagnostics:
        assert a.diagnostics == {} and b.diagnostics
        return
    assert list(a.diagnostics) == list(b.diagnostics)
    for key in a.diagnostics:
        np.testing.assert_array_equal(a.diagnostics[key], b.diagnostics[key], err_msg=key)
    assert a.solver_params == b.solver_params and a.plant == b.plant


@pytest.fixture(scope="module")
def serial(nominal, exact):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        return [task.run() for task in _tasks(nominal, exact)]


def test_the_serial_runs_cover_the_interesting_cases(serial):
    assert [r.ok for r in serial] == [True, True, True, False, True, True, True]
    assert "diverged" in serial[3].status


#: The compiled lane against the generic lane: the same arithmetic, the measured frame pose
#: rounded differently (composed in the kernel vs Pinocchio's frame placement) [rad or m].
LANES_TOL = 1e-12


def test_lockstep_groups_equal_generic_lane_runs(nominal, exact):
    """The compiled lockstep group against the same runs made by solver.step / plant.measure."""
    tasks = _tasks(nominal, exact)[:4]  # three twins and the diverging FPI: one group
    assert len({fast.lockstep_key(t.prepared()) for t in tasks}) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        group = run_chunk(tasks)
        generic = [
            fp.track(t.robot, Sensor(t.plant.robot), t.targets, t.q0, t.solver, t.schedule)
            for t in _tasks(nominal, exact)[:4]
        ]
    for a, b in zip(group, generic, strict=True):
        assert a.status == b.status and a.measurements == b.measurements
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=LANES_TOL)
        keys = ("abstract_angle", "step_norm", "grid_index") if len(b.q) else ("step_norm",)
        for key in keys:
            np.testing.assert_allclose(
                a.diagnostics[key], b.diagnostics[key], rtol=0, atol=LANES_TOL
            )


def test_lockstep_chunk_equals_serial_runs(nominal, exact, serial):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        chunk = run_chunk(_tasks(nominal, exact))
    for a, b in zip(chunk, serial, strict=True):
        _assert_identical(a, b)


def test_groups_split_at_the_size_cap_and_share_a_plant(nominal, exact, serial, monkeypatch):
    import fpik_pin.batch.tasks

    sizes = []

    compiled = fast.track_compiled

    def counted(runs, **kwargs):
        sizes.append(len(runs))
        return compiled(runs, **kwargs)

    monkeypatch.setattr(fpik_pin.batch.tasks, "LOCKSTEP_MAX_RUNS", 2)
    monkeypatch.setattr(fast, "track_compiled", counted)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        chunk = run_chunk(_tasks(nominal, exact))
        # One plant object for several runs of a group: each run still gets its own data.
        task = _tasks(nominal, exact)[0]
        shared = run_chunk([task] * 3)
    # The twins, the diverging FPI and the noisy run (a generator of its own; 5 runs, one
    # grid) in twos, the 7-point run alone, the pinv run (its own kernel) alone; then the
    # three copies of one task.
    assert sizes == [2, 2, 1, 1, 1, 2, 1]
    for a, b in zip(chunk, serial, strict=True):
        _assert_identical(a, b)
    for result in shared:
        _assert_identical(result, serial[0])


def test_runs_sharing_a_noise_generator_read_the_serial_stream(nominal, exact):
    """Noisy runs go alone, in task order: a shared generator gives what serial runs read."""
    targets = scenario1_targets(nominal, 6)

    def tasks():
        rng = np.random.default_rng(8)
        shared = fp.ModelPlant(exact, 1e-4, 1e-4, rng=rng)
        also = fp.ModelPlant(exact, 1e-5, 0.0, rng=rng)  # another plant, the same generator
        return [
            TrackTask(nominal, shared, targets, Q0, fp.FPISolver(), SCHEDULE),
            TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, fp.FPISolver(), SCHEDULE),
            TrackTask(nominal, also, targets, Q0, fp.PseudoinverseSolver(), SCHEDULE),
            TrackTask(nominal, shared, targets, Q0 + 0.01, fp.FPISolver(), SCHEDULE),
        ]

    serial = [task.run() for task in tasks()]
    for a, b in zip(run_chunk(tasks()), serial, strict=True):
        _assert_identical(a, b)
    assert len({tuple(r.measured[-1]) for r in serial}) == 4  # the noise differs run to run


@pytest.mark.parametrize("pool", ["process", "thread"])
def test_tasks_sharing_a_noise_generator_read_the_serial_stream_across_chunks(nominal, exact, pool):
    """Each chunk carries its own copy of a generator (on threads too), so the tasks that
    share one go in one chunk, however far apart."""
    targets = scenario1_targets(nominal, 5)

    def tasks():
        rng = np.random.default_rng(11)
        shared = fp.ModelPlant(exact, 1e-4, 1e-4, rng=rng)
        twin = fp.ModelPlant(exact, 1e-5, 0.0, rng=np.random.Generator(rng.bit_generator))
        own = fp.ModelPlant(exact, 1e-4, 1e-4, rng=np.random.default_rng(12))
        free = fp.ModelPlant(exact, rng=rng)  # noise-free: it never reads the generator
        seen = RegisteredPlant(own)  # a wrapper reads the generator of what it wraps
        plants = [shared, free, own, shared, free, twin, seen, free, fp.ModelPlant(exact)]
        return [TrackTask(nominal, plant, targets, Q0 + 0.002 * i, None, SCHEDULE)
                for i, plant in enumerate(plants)]  # fmt: skip

    serial = [task.run() for task in tasks()]
    # The generator's own span, its bit generator's (the twin reads it too), the other one's.
    assert shared_state_spans(tasks()) == [(0, 3), (0, 5), (2, 6)]
    assert keep_together([1] * 9, shared_state_spans(tasks())) == [7, 1, 1]
    cls = ProcessPoolExecutor if pool == "process" else ThreadPoolExecutor
    with cls(max_workers=2) as executor:
        for chunks in ({"chunk_size": 1}, {"workers": 3}):
            with pytest.warns(SharedGeneratorWarning, match="tasks 0 to 6 .* own"):
                results = track_batch(tasks(), executor, **chunks)
            for a, b in zip(results, serial, strict=True):
                _assert_identical(a, b, diagnostics=False)
    assert len({tuple(r.measured[-1]) for r in serial}) == len(serial)


def test_noisy_runs_with_generators_of_their_own_go_in_lockstep(nominal, exact, monkeypatch):
    """A generator no other task reads is drawn ahead when its group starts: the same stream
    as the serial run's; tasks that share one still run alone, in task order."""
    targets = scenario1_targets(nominal, 5)
    wild = {"R_a": 1e9, "lambda_a": 1.0, "limiter": "off"}  # diverges: stops mid-group

    def tasks():
        rng = np.random.default_rng(5)
        shared = fp.ModelPlant(exact, 1e-4, 1e-4, rng=rng)
        own = [fp.ModelPlant(exact, 1e-4, 1e-4, rng=g) for g in rng.spawn(3)]
        return [
            TrackTask(nominal, own[0], targets, Q0, None, SCHEDULE),
            TrackTask(nominal, shared, targets, Q0, None, SCHEDULE),
            TrackTask(nominal, own[1], targets, np.full(8, 9999.0), fp.FPISolver(**wild),
                      SCHEDULE),
            TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, None, SCHEDULE),
            TrackTask(nominal, shared, targets, Q0 + 0.01, None, SCHEDULE),
            TrackTask(nominal, own[2], targets, Q0 - 0.01, None, SCHEDULE),
        ]  # fmt: skip

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        serial = [task.run() for task in tasks()]
        sizes, track_compiled = [], fast.track_compiled

        def counted(runs, *args, **kwargs):
            sizes.append(len(runs))
            return track_compiled(runs, *args, **kwargs)

        monkeypatch.setattr(fast, "track_compiled", counted)
        chunk = run_chunk(tasks())
    # The shared generator's two runs alone; the three own generators and the noise-free run.
    assert sizes == [1, 1, 4]
    assert serial[2].status != "ok" and serial[0].status == "ok"
    for a, b in zip(chunk, serial, strict=True):
        _assert_identical(a, b)


def test_a_run_that_stops_mid_group_leaves_the_others_alone(nominal, exact):
    targets = scenario1_targets(nominal, 15)
    # Started near the divergence bound with a large gain, |q| crosses it part way through.
    fragile = TrackTask(nominal, fp.ModelPlant(exact), targets, Q0 + 9900.0,
                        fp.FPISolver(R_a=1e9, lambda_a=0.3, limiter="off"), SCHEDULE,
                        joint_limits="ignore")  # fmt: skip
    tasks = [
        TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, None, SCHEDULE),
        fragile,
        TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, None, SCHEDULE),
    ]
    keys = {fast.lockstep_key(task.prepared()) for task in tasks}
    assert len(keys) == 1 and None not in keys  # one lockstep group
    alone = [task.run() for task in tasks]
    assert alone[1].status.startswith("diverged at grid point ")
    assert 0 < len(alone[1].q) < len(targets) and alone[0].ok and alone[2].ok
    group = run_chunk(tasks)
    for a, b in zip(group, alone, strict=True):
        _assert_identical(a, b)
    assert [t.plant.calls for t in tasks] == [2 * r.measurements for r in alone]


def test_a_lockstep_group_refuses_runs_it_cannot_share_a_layout_with(nominal, exact):
    # The group's layout, kernel and schedule are its first run's: another schedule was run
    # on the first's counts (labelled with its own), another kernel read out of its fields.
    targets = scenario1_targets(nominal, 6)

    def task(solver, schedule=SCHEDULE):
        return TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, solver, schedule)

    first = task(fp.FPISolver()).prepared()
    others = (task(fp.FPISolver(), fp.Schedule(first=9, first_points=2, rest=5)),
              task(fp.JacobianTransposeSolver()), task(fp.DampedLeastSquaresSolver()))  # fmt: skip
    for other in others:
        with pytest.raises(fp.ParameterError, match="cannot go in lockstep"):
            fast.track_compiled([first, other.prepared()])
    same = task(fp.FPISolver())
    _assert_identical(fast.track_compiled([first, same.prepared()])[1], same.run())


def test_a_lockstep_group_asks_each_solver_for_its_compiled_step_once(nominal, exact):
    # Its key check and its list of steps share one call: each packs the constants anew.
    targets = scenario1_targets(nominal, 4)
    runs = [TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, fp.DampedLeastSquaresSolver(),
                      SCHEDULE).prepared() for _ in range(3)]  # fmt: skip
    calls = []
    for b, run in enumerate(runs):
        made = run.solver.compiled_step
        run.solver.compiled_step = lambda b=b, made=made: calls.append(b) or made()
    fast.CompiledLane(runs)
    assert calls == [0, 1, 2]


@pytest.mark.parametrize("pool", ["process", "forkserver", "thread"])
def test_track_batch_on_an_executor_equals_serial_runs(nominal, exact, serial, pool):
    """forkserver: workers that inherit nothing from this process (Python 3.14's default on
    Linux, spawn's on macOS and Windows) get everything they need from the tasks."""
    if pool == "forkserver":
        if pool not in multiprocessing.get_all_start_methods():
            pytest.skip("no forkserver on this platform")
        context = multiprocessing.get_context(pool)
        executor = ProcessPoolExecutor(max_workers=2, mp_context=context)
    else:
        executor = (ProcessPoolExecutor if pool == "process" else ThreadPoolExecutor)(2)
    with executor, warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        results = track_batch(_tasks(nominal, exact), executor, chunk_size=4, diagnostics=True)
    for a, b in zip(results, serial, strict=True):
        _assert_identical(a, b)


def test_track_batch_default_pool_and_no_lockstep(nominal, exact, serial):
    """By default the per-iteration diagnostics stay in the worker; the rest is the serial run."""
    tasks = _tasks(nominal, exact)[:3]
    for results in (track_batch(tasks), track_batch(tasks, lockstep=False, chunk_size=1)):
        for a, b in zip(results, serial[:3], strict=True):
            _assert_identical(a, b, diagnostics=False)
            assert a.solver_params == b.solver_params and a.plant == b.plant
    assert track_batch([]) == []
    with pytest.raises(fp.ParameterError, match="chunk_size"):
        track_batch(tasks, chunk_size=0)
    with pytest.raises(fp.ParameterError, match="workers must be a whole number >= 1"):
        track_batch(tasks, workers=0)


def test_a_task_that_does_not_pickle_fails_alone(nominal, exact, serial):
    """The chunk's other tasks still run, each result (and failure) in its place."""
    import threading

    tasks = _tasks(nominal, exact)
    bad = TrackTask(tasks[1].robot, fp.ModelPlant(exact), tasks[1].targets, tasks[1].q0)
    bad.plant.lock = threading.Lock()  # no pickle for this plant
    mixed = [tasks[0], bad, *tasks[2:]]
    with ProcessPoolExecutor(2) as pool, warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        out = track_batch(mixed, pool, chunk_size=len(mixed), errors="return")
    failure = out[1]
    assert isinstance(failure, TaskFailure) and failure.index == 1
    assert failure.error == "PicklingError" and "must pickle" in failure.message
    for i in (0, *range(2, len(tasks))):
        _assert_identical(out[i], serial[i], diagnostics=False)


def test_plant_calls_are_counted_in_lockstep(nominal, exact):
    tasks = _tasks(nominal, exact)[:3]
    run_chunk(tasks)
    assert [t.plant.calls for t in tasks] == [1 + 8 * 2 + 3 * 13] * 3


def test_lockstep_is_used_for_compatible_tasks(nominal, exact):
    tasks = _tasks(nominal, exact)
    keys = [fast.lockstep_key(t.prepared()) for t in tasks]
    assert keys[0] == keys[1] == keys[2] == keys[3] is not None
    # pinv has its own compiled kernel; the noisy run goes alone unless let into a group.
    assert keys[5] is not None and keys[5] != keys[0]
    assert keys[6] is None and fast.lockstep_key(tasks[6].prepared(), noise=True) == keys[0]


def _cpus() -> list[int]:
    """The CPUs this thread may run on (empty where the system does not say)."""
    return sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []


def test_dask_local_cluster_equals_serial_runs(nominal, exact, serial):
    """fpik_pin.cluster's LocalCluster and direct client: serial results, compact or whole."""
    pytest.importorskip("distributed")
    import dask

    from fpik_pin import cluster as fc

    def settings():
        return {key: dask.config.get(key) for key in fc.WORKER_CONFIG}

    with (
        fc.local_cluster(2, pin=True) as cluster,
        fc.client(cluster) as client,
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        executor = client.get_executor()
        compact = track_batch(_tasks(nominal, exact), executor, chunk_size=4)
        whole = track_batch(_tasks(nominal, exact), executor, chunk_size=4, diagnostics=True)
        workers = client.run(settings)
        cpus = client.run(_cpus)
        threads = {w["nthreads"] for w in client.scheduler_info()["workers"].values()}
        client.restart()  # a nanny's new worker keeps the settings and its CPU
        restarted = client.run(settings)
        cpus_after = client.run(_cpus)
        link = cluster.dashboard_link
    assert threads == {1}
    assert ":8787/" not in link  # dask's HTTP routes on a free port: a second cluster fits
    assert list(workers.values()) == list(restarted.values()) == [fc.WORKER_CONFIG] * 2
    # Each worker on one CPU, the two on different ones where there are two.
    ours = _cpus()
    for pinned in (cpus, cpus_after) if ours else ():
        assert [len(c) for c in pinned.values()] == [1, 1]
        assert sorted(c[0] for c in pinned.values()) == ours[:2] * (1 if len(ours) > 1 else 2)
    assert client.direct_to_workers is True
    for a, b, c in zip(compact, whole, serial, strict=True):
        _assert_identical(a, c, diagnostics=False)
        _assert_identical(b, c)


def test_lockstep_with_and_without_clamping_equals_serial_runs():
    arm = fp.Robot.from_example_robot_data("panda").with_locked_joints({"panda_joint7": 0.0})
    q0 = arm.middle_configuration() + np.array([0.03, -0.02, 0.05, 0.01, -0.04, 0.02])
    goal = q0.copy()
    goal[3] = arm.upper[3] + 0.3  # joint 4 past its limit: the clamp acts
    targets = np.array([arm.pose12(q0 + t * (goal - q0)) for t in np.linspace(0, 1, 30)])
    schedule = fp.Schedule(first=20, first_points=2, rest=5)
    tasks = [
        TrackTask(arm, fp.ModelPlant(arm), targets, q0, fp.FPISolver(lambda_a=0.1),
                  schedule, joint_limits=mode)
        for mode in ("clamp", "ignore", "clamp")
    ]  # fmt: skip
    group = run_chunk(tasks)
    assert group[0].q[:, 3].max() <= arm.upper[3] < group[1].q[:, 3].max()
    for a, task in zip(group, tasks, strict=True):
        _assert_identical(a, task.run())


def test_a_chunk_checks_shared_targets_once_and_bad_ones_still_fail(nominal, exact):
    targets = scenario1_targets(nominal, 5)
    tasks = [TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, None, SCHEDULE)] * 2
    checked: dict = {}
    runs = [task.prepared(checked) for task in tasks]
    assert len(checked) == 1 and runs[0].targets is runs[1].targets
    bad = targets.copy()
    bad[2, :9] *= 2.0  # row 2 is no rotation
    with pytest.raises(fp.PoseError, match="targets row 2"):
        run_chunk([tasks[0], TrackTask(nominal, fp.ModelPlant(exact), bad, Q0, None, SCHEDULE)])


def test_lockstep_groups_stay_within_the_workspace_bound(nominal, exact, monkeypatch):
    """Groups are cut to what fits the compiled lane's memory cap; one run too big is refused."""
    tasks = _tasks(nominal, exact)[:3]
    row = fast.row_bytes(tasks[0].prepared())
    monkeypatch.setattr(fast, "MAX_WORKSPACE_BYTES", 2 * row)  # room for two runs' rows
    sizes = []
    compiled = fast.track_compiled

    def counted(runs, **kwargs):
        sizes.append(len(runs))
        return compiled(runs, **kwargs)

    monkeypatch.setattr(fast, "track_compiled", counted)
    run_chunk(tasks)
    assert sizes == [2, 1]
    monkeypatch.setattr(fast, "MAX_WORKSPACE_BYTES", row // 2)
    with pytest.raises(fp.ParameterError, match="GiB of workspace"):
        tasks[0].run()


def test_the_workspace_bound_counts_a_noisy_runs_noise_drawn_ahead(nominal, exact, monkeypatch):
    """A noisy run that fits only without its noise draws is refused, not allocated past the cap."""
    noisy = _tasks(nominal, exact)[-1]
    run = noisy.prepared()
    assert fast.noisy(run)
    extra = fast.noise_bytes(run)
    assert extra == 8 * 6 * (1 + sum(run.counts))
    monkeypatch.setattr(fast, "MAX_WORKSPACE_BYTES", fast.row_bytes(run) - extra // 2)
    with pytest.raises(fp.ParameterError, match="GiB of workspace"):
        noisy.run()
    monkeypatch.setattr(fast, "MAX_WORKSPACE_BYTES", fast.row_bytes(run))
    assert noisy.run().ok


class _Recorder(ThreadPoolExecutor):
    """A one-thread executor that records how many tasks each submission carries."""

    def __init__(self):
        super().__init__(max_workers=1)
        self.sizes: list[int] = []

    def submit(self, fn, *args, **kwargs):
        self.sizes.append(len(args[0]))
        return super().submit(fn, *args, **kwargs)


def test_default_chunks_hold_at_most_one_lockstep_group(nominal, exact):
    """Many tasks on few CPUs: the default chunks stop at LOCKSTEP_MAX_RUNS tasks."""
    from fpik_pin.batch import LOCKSTEP_MAX_RUNS

    task = _tasks(nominal, exact)[0]
    short = TrackTask(task.robot, task.plant, task.targets[:2], task.q0, None, SCHEDULE)
    count = 4 * (os.cpu_count() or 1) * LOCKSTEP_MAX_RUNS + 5
    with _Recorder() as executor:
        results = track_batch([short] * count, executor)
    assert len(results) == count and all(r.ok for r in results)
    assert max(executor.sizes) == LOCKSTEP_MAX_RUNS and sum(executor.sizes) == count


def test_track_batch_cuts_its_default_chunks_for_the_workers_named(nominal, exact):
    from fpik_pin.batch import default_chunks

    task = _tasks(nominal, exact)[0]
    short = TrackTask(task.robot, task.plant, task.targets[:2], task.q0, None, SCHEDULE)
    for workers in (1, 5):
        with _Recorder() as executor:
            track_batch([short] * 70, executor, workers=workers)
        assert executor.sizes == default_chunks(70, workers)


@pytest.mark.parametrize(
    ("tasks", "workers"),
    [(1, 1), (70, 1), (10, 2), (33, 2), (64, 2), (384, 2), (1000, 8), (7, 16)],
)
def test_default_chunks_shrink_towards_the_end(tasks, workers):
    """Every task once, no chunk over one lockstep group, small chunks last, no slivers."""
    from fpik_pin.batch import LOCKSTEP_MAX_RUNS, MIN_CHUNK, default_chunks

    sizes = default_chunks(tasks, workers)
    assert sum(sizes) == tasks and sizes == sorted(sizes, reverse=True)
    assert max(sizes) <= LOCKSTEP_MAX_RUNS
    assert len(sizes) >= min(tasks, 2 * workers)  # every worker gets work
    floor = min(MIN_CHUNK, -(-tasks // (4 * workers)))
    assert min(sizes) >= max(1, floor // 2)
    if workers == 1:  # nothing to balance: the fewest chunks, of even sizes
        assert len(sizes) == -(-tasks // LOCKSTEP_MAX_RUNS) and max(sizes) - min(sizes) <= 1
    else:  # what the workers run last is small
        assert max(sizes[-2 * workers :]) <= max(MIN_CHUNK, -(-tasks // (4 * workers)))


@settings(max_examples=300, deadline=None)
@given(tasks=st.integers(0, 5000), workers=st.integers(1, 64))
def test_default_chunks_cover_every_task_in_lockstep_sized_chunks(tasks, workers):
    from fpik_pin.batch import LOCKSTEP_MAX_RUNS, default_chunks

    sizes = default_chunks(tasks, workers)
    assert sum(sizes) == tasks and all(1 <= size <= LOCKSTEP_MAX_RUNS for size in sizes)
    assert sizes == sorted(sizes, reverse=True)
    assert len(sizes) >= min(tasks, 2 * workers if workers > 1 else 1)


def test_dask_names_each_packed_chunk_by_its_own_token():
    """The same bytes submitted twice run twice (dask would hand back the first result)."""
    from fpik_pin.batch.transport import Packed

    tokenize = pytest.importorskip("dask.base").tokenize
    chunk = Packed(b"the same bytes")
    assert tokenize(chunk) != tokenize(chunk) != tokenize(Packed(b"the same bytes"))


def test_a_packed_chunk_travels_out_of_band_under_protocol_5():
    """dask pickles with protocol 5 and a buffer callback: the bytes become a frame of their
    own, not a copy inside the message; older protocols carry them in band."""
    import pickle

    from fpik_pin.batch.transport import Packed

    chunk = Packed.of({"q": np.arange(1000.0)})
    buffers = []
    message = pickle.dumps(chunk, protocol=5, buffer_callback=buffers.append)
    assert [buf.raw().nbytes for buf in buffers] == [len(chunk.data)]
    assert len(message) < 200
    for back in (pickle.loads(message, buffers=buffers), pickle.loads(pickle.dumps(chunk, 4))):
        np.testing.assert_array_equal(back.unpack()["q"], np.arange(1000.0))


def test_results_from_workers_own_targets_equal_to_the_serial_runs(nominal, exact):
    """A worker leaves a result's targets out (the submitting process has them) and they come
    back as the serial run's, float from float32 input too, each result its own copy."""
    targets = scenario1_targets(nominal, 6)
    tasks = [
        TrackTask(nominal, fp.ModelPlant(exact), rows, Q0, solver, SCHEDULE)
        for rows in (targets, targets.astype(np.float32).astype(np.float64), targets.tolist())
        for solver in (None, fp.PseudoinverseSolver())
    ]
    tasks[2] = TrackTask(nominal, fp.ModelPlant(exact), targets.astype(np.float32), Q0, None,
                         SCHEDULE)  # fmt: skip
    serial = [task.run() for task in tasks]
    with ProcessPoolExecutor(max_workers=2) as executor:
        results = track_batch(tasks, executor, chunk_size=3)
    for task, a, b in zip(tasks, results, serial, strict=True):
        _assert_identical(a, b, diagnostics=False)
        assert a.targets.dtype == np.float64 and a.targets.flags.owndata
        assert not np.shares_memory(a.targets, np.asarray(task.targets))
    assert not np.shares_memory(results[0].targets, results[1].targets)


def test_dask_names_each_task_by_its_own_token(nominal, exact):
    tokenize = pytest.importorskip("dask.base").tokenize
    a, b = _tasks(nominal, exact)[:2]
    twin = TrackTask(a.robot, a.plant, a.targets, a.q0, a.solver, a.schedule)
    # Never merged with another task, nor with an earlier submission of the same one.
    assert len({tokenize(a), tokenize(a), tokenize(b), tokenize(twin)}) == 4


def test_local_cluster_names_bad_arguments():
    pytest.importorskip("distributed")
    from fpik_pin import cluster as fc

    with pytest.raises(fp.ParameterError, match="n_workers must be a whole number >= 1"):
        fc.local_cluster(0)
    with pytest.raises(fp.ParameterError, match="fixes threads_per_worker"):
        fc.local_cluster(1, threads_per_worker=2)
    with pytest.raises(fp.ParameterError, match="sets the workers' config"):
        fc.local_cluster(1, config={})
    with pytest.raises(fp.ParameterError, match="pin must be True or False"):
        fc.local_cluster(1, pin=1)
    with pytest.raises(fp.ParameterError, match="direct must be True or False"):
        fc.client("tcp://127.0.0.1:1", direct="yes")


def test_worker_env_is_what_a_shell_can_set_and_dask_reads_as_the_config():
    dask = pytest.importorskip("dask")
    from fpik_pin import cluster as fc

    assert all(name.isidentifier() for name in fc.WORKER_ENV)
    read = dask.config.collect_env(fc.WORKER_ENV)
    assert {key: dask.config.get(key, config=read) for key in fc.WORKER_CONFIG} == (
        fc.WORKER_CONFIG
    )


def test_pin_worker_leaves_a_worker_unpinned_where_pinning_is_not_allowed(monkeypatch):
    from types import SimpleNamespace

    from fpik_pin import cluster as fc

    def refuse(pid, cpus):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setaffinity", refuse, raising=False)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert fc.pin_worker(SimpleNamespace(name=1)) is None


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="Linux's CPU affinity")
@pytest.mark.parametrize("name", ["tcp://127.0.0.1:8786", "worker", "w-x", None])
def test_pin_worker_leaves_workers_without_a_number_alone(name):
    """Only a worker named by a number (or NAME-number) is pinned; others keep every CPU."""
    from types import SimpleNamespace

    from fpik_pin import cluster as fc

    before = os.sched_getaffinity(0)
    assert fc.pin_worker(SimpleNamespace(name=name)) is None
    assert os.sched_getaffinity(0) == before


def test_run_chunk_can_leave_the_diagnostics_out(nominal, exact, serial):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        compact = run_chunk(_tasks(nominal, exact), diagnostics=False)
    for a, b in zip(compact, serial, strict=True):
        _assert_identical(a, b, diagnostics=False)


def test_a_group_led_by_a_noise_free_run_counts_its_noisy_members_noise(
    nominal, exact, monkeypatch
):
    """Groups are cut by their largest row: a noise-free first run does not hide the others'
    noise drawn ahead (the whole group failed on the cap that each serial run met)."""
    targets = scenario1_targets(nominal, 5)

    def tasks():
        noisy = fp.ModelPlant(exact, 1e-4, 1e-4, rng=np.random.default_rng(1))
        return [
            TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, None, SCHEDULE),
            TrackTask(nominal, noisy, targets, Q0, None, SCHEDULE),
        ]

    free, noisy = (task.prepared() for task in tasks())
    cap = 2 * fast.row_bytes(free) + fast.noise_bytes(noisy) // 2  # two free rows, not both
    monkeypatch.setattr(fast, "MAX_WORKSPACE_BYTES", cap)
    serial = [task.run() for task in tasks()]
    for a, b in zip(run_chunk(tasks(), keep_going=True), serial, strict=True):
        _assert_identical(a, b)


def test_chunks_on_threads_do_not_share_a_robots_pinocchio_data(nominal, exact):
    """A Robot computes in its one Pinocchio data: chunks on threads that read one robot at once
    (the nominal model; here also the plant's) read each other's kinematics. The thread switch
    is made frequent so that they would meet in every run."""
    import sys
    import threading

    targets = scenario1_targets(nominal, 60)

    def tasks():
        plant = Sensor(exact)  # the generic lane: the robots' own data on every call
        return [TrackTask(nominal, plant, targets, Q0 + 0.001 * i, None, SCHEDULE)
                for i in range(4)]  # fmt: skip

    def locked():  # chunks that cannot be copied run on the tasks' objects, in turn
        out = tasks()
        for task in out:
            task.plant = Sensor(exact)
            task.plant.lock = threading.Lock()
        return out

    serial = [task.run() for task in tasks()]
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        with ThreadPoolExecutor(2) as executor:
            results = [track_batch(make(), executor, chunk_size=2) for make in (tasks, locked)]
    finally:
        sys.setswitchinterval(interval)
    for batch in results:
        for a, b in zip(batch, serial, strict=True):
            _assert_identical(a, b, diagnostics=False)


def test_a_task_that_does_not_pickle_fails_the_later_readers_of_its_generator(nominal, exact):
    """Serial runs read a shared generator in task order: left out of its chunk, a task that
    does not pickle would shift the noise of every later task reading the same stream."""
    import threading

    targets = scenario1_targets(nominal, 5)

    def tasks():
        rng = np.random.default_rng(4)
        locked = fp.ModelPlant(exact, 1e-4, 0.0, rng=rng)
        locked.lock = threading.Lock()  # no pickle for this plant
        shared = fp.ModelPlant(exact, 1e-4, 1e-4, rng=rng)
        later = RegisteredPlant(
            fp.ModelPlant(exact, 1e-4, 0.0, rng=np.random.Generator(rng.bit_generator))
        )
        own = fp.ModelPlant(exact, 1e-4, 1e-4, rng=np.random.default_rng(5))
        plants = [shared, locked, own, shared, later]
        return [TrackTask(nominal, plant, targets, Q0 + 0.002 * i, None, SCHEDULE)
                for i, plant in enumerate(plants)]  # fmt: skip

    serial = [task.run() for task in tasks()]
    with ProcessPoolExecutor(1) as executor, pytest.warns(SharedGeneratorWarning):
        out = track_batch(tasks(), executor, chunk_size=1, errors="return")
    assert isinstance(out[1], TaskFailure) and out[1].error == "PicklingError"
    for i in (3, 4):
        assert isinstance(out[i], TaskFailure) and out[i].index == i
        assert "task 1" in out[i].message and "noise generator" in out[i].message
    for i in (0, 2):
        _assert_identical(out[i], serial[i], diagnostics=False)


class _Noise:
    """A plant's helper that holds its generator."""

    def __init__(self, rng):
        self.rng = rng


class _SlotSensor:
    """A generic-lane plant whose generator is held the ways a plant's own code may hold it:
    in a helper, a list, a slot, a bound method, a closure or a partial, or as a RandomState on
    a shared bit generator."""

    __slots__ = ("held", "how", "nq", "robot")

    def __init__(self, robot, rng, how):
        self.robot, self.nq, self.how = robot, robot.nq, how
        if how == "helper":
            self.held = _Noise(rng)
        elif how == "list":
            self.held = [rng]
        elif how == "method":
            self.held = rng.normal
        elif how == "closure":
            self.held = lambda size: rng.normal(0.0, 1e-4, size)
        elif how == "partial":
            self.held = functools.partial(rng.normal, 0.0, 1e-4)
        else:
            self.held = np.random.RandomState(rng.bit_generator)

    def measure(self, q):
        x = self.robot.pose12(q)
        if self.how == "helper":
            return fp.plant.with_noise(x, self.held.rng, 1e-4, 1e-4)
        if self.how == "list":
            return fp.plant.with_noise(x, self.held[0], 1e-4, 1e-4)
        if self.how == "method":
            return x + self.held(0.0, 1e-4, 12)
        if self.how in ("closure", "partial"):
            return x + np.pad(self.held(3), (9, 0))
        x[9:] += self.held.normal(0.0, 1e-4, 3)
        return x


@pytest.mark.parametrize("how", ["helper", "list", "method", "closure", "partial", "random-state"])
def test_a_generator_a_plant_holds_deeper_down_counts_as_shared(nominal, exact, how):
    """A noisy model plant whose generator another task's plant holds (however) runs in task
    order, not ahead of that task in a lockstep group, and shares its chunk."""
    targets = scenario1_targets(nominal, 5)

    def tasks():
        rng = np.random.default_rng(13)
        own = fp.ModelPlant(exact, 1e-4, 1e-4, rng=np.random.default_rng(14))
        plants = [fp.ModelPlant(exact, 1e-4, 1e-4, rng=rng), _SlotSensor(exact, rng, how), own]
        return [TrackTask(nominal, plant, targets, Q0, None, SCHEDULE) for plant in plants]

    serial = [task.run() for task in tasks()]
    assert shared_state_spans(tasks()) == [(0, 1)]
    for a, b in zip(run_chunk(tasks()), serial, strict=True):
        _assert_identical(a, b)


def test_a_run_that_raises_as_its_group_ends_fails_alone(nominal, exact):
    """A warning turned into an error (an FPI's abstract radius too small) raises in that
    run's outcome: the group's other runs keep their results, as their serial runs do."""

    def tasks():
        out = _tasks(nominal, exact)[:3]  # three twins
        small = TrackTask(nominal, fp.ModelPlant(exact), out[0].targets, Q0,
                          fp.FPISolver(R_a=1.0), SCHEDULE)  # fmt: skip
        return [out[0], small, *out[1:]]

    assert len({fast.lockstep_key(t.prepared()) for t in tasks()}) == 1  # one group
    with warnings.catch_warnings():
        warnings.simplefilter("error", AbstractRadiusWarning)
        serial = []
        for task in tasks():
            try:
                serial.append(task.run())
            except AbstractRadiusWarning as exc:
                serial.append(exc)
        chunk = run_chunk(tasks(), keep_going=True)
    assert isinstance(serial[1], AbstractRadiusWarning)
    assert isinstance(chunk[1], TaskFailure) and chunk[1].error == "AbstractRadiusWarning"
    for i in (0, 2, 3):
        _assert_identical(chunk[i], serial[i])
