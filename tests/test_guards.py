"""The guards of the online loop and of track: the error watchdog, and the Tracker's guards offline."""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.batch import TrackTask, run_chunk
from fpik_pin.perturb import perturbed_twin
from fpik_pin.sensors import POSITION_ONLY_F
from tests.helpers import Q0, NoisySensor, Sensor, scenario1_targets

#: The error bound, as a multiple of the start's error: pinv on a right-signed model stays
#: within its start error; against reversed joints its error doubles at every step.
START_SLACK = 1.5
#: The sensor noise of the converging runs: position std [m]; the rotation's is ten times it [rad].
NOISE = 1e-3
#: A converged run's last error, as a fraction of its start's (the paper arm turns the
#: rotation noise into centimetres of position: its lever is 15 m).
CONVERGED = 0.1
#: Two lanes of one run differ by rounding only [rad or m].
LANE_TOL = 1e-9
#: Commands and grid points of the Tracker loops.
PER_POINT, POINTS = 3, 30


class Reversed:
    """A wiring fault: every joint turns against its command (about q0)."""

    def __init__(self, robot, q0):
        self.robot, self.q0, self.nq = robot, q0, robot.nq

    def measure(self, q):
        return self.robot.pose12(2 * self.q0 - q)


def _ur5_case():
    ur5 = fp.load_robot("ur5")
    twin, _ = perturbed_twin(ur5, np.random.default_rng(0))
    q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])  # elbow up, away from singularities
    qs = q0 + np.outer(np.linspace(0.0, 0.1, POINTS), np.ones(6))
    return ur5, twin, q0, np.array([ur5.pose12(q) for q in qs])


def _paper_case():
    nominal, exact = fp.paper_arm("nominal"), fp.paper_arm("exact")
    return nominal, exact, Q0, scenario1_targets(nominal, POINTS)


def _loop(tracker, plant, q0, targets):
    """A control loop; returns the readings' position errors [m]."""
    tracker.reset(q0, plant.measure(q0))
    errors = []
    for target in targets:
        for _ in range(PER_POINT):
            f = plant.measure(tracker.step(target))
            tracker.observe(f)
            errors.append(np.linalg.norm(f[9:] - target[9:]))
    return np.array(errors)


@pytest.mark.parametrize("case", [_paper_case, _ur5_case], ids=["paper", "ur5"])
def test_the_error_watchdog_stops_a_diverging_loop_and_lets_a_noisy_one_converge(case):
    nominal, exact, q0, targets = case()
    start = np.linalg.norm(exact.pose12(q0)[9:] - targets[0][9:])
    bound = START_SLACK * start
    with pytest.raises(fp.TrackingError, match="beyond max_position_error") as caught:
        _loop(fp.Tracker(nominal, max_position_error=bound), Reversed(exact, q0), q0, targets)
    assert caught.value.kind == "position" and caught.value.error > bound
    # Unwatched, the same fault runs on, far off (metres on the paper arm, decimetres on ur5).
    assert _loop(fp.Tracker(nominal), Reversed(exact, q0), q0, targets).max() > 3 * bound
    # A converging run under sensor noise is not tripped, and watching does not change it.
    runs = []
    for watched in (dict(max_position_error=bound), {}):
        plant = fp.ModelPlant(exact, NOISE, 10 * NOISE, np.random.default_rng(7))
        tracker = fp.Tracker(nominal, record=True, **watched)
        errors = _loop(tracker, plant, q0, targets)
        runs.append(tracker.history[0])
    assert errors[-1] < CONVERGED * start
    np.testing.assert_array_equal(runs[0], runs[1])


def test_an_error_bound_armed_mid_run_catches_a_bumped_sensor(nominal, exact):
    targets = scenario1_targets(nominal, POINTS)

    class Bumped(Sensor):  # knocked 5 cm out of its registration after 40 readings
        def measure(self, q):
            x = super().measure(q)
            x[9] += 0.05 * (self.calls > 40)
            return x

    tracker = fp.Tracker(nominal)
    plant = Bumped(exact)
    tracker.reset(Q0, plant.measure(Q0))
    for k, target in enumerate(targets):
        if k == 5:  # the approach is over: from here the error stays below a centimetre
            tracker.max_position_error = 0.01
        for _ in range(PER_POINT):
            q = tracker.step(target)
            try:
                tracker.observe(plant.measure(q))
            except fp.TrackingError as exc:
                assert plant.calls == 41 and 0.04 < exc.error < 0.06  # the first bumped reading
                np.testing.assert_array_equal(tracker.q, q)  # the reading was accepted
                return
    pytest.fail("the bump was not caught")


def test_an_orientation_bound_needs_readings_with_a_rotation(nominal, exact):
    target = exact.pose12(Q0)
    tracker = fp.Tracker(nominal, max_orientation_error=0.1)
    tracker.reset(Q0, target)
    turned = exact.pose12(Q0 + 0.2)
    turned[9:] = target[9:]  # the same position: only the rotation is off
    tracker.step(target)
    with pytest.raises(fp.TrackingError, match="max_orientation_error") as caught:
        tracker.observe(turned)
    assert caught.value.kind == "orientation"
    positions = fp.Tracker(
        nominal, fp.PseudoinverseSolver(F=POSITION_ONLY_F), max_orientation_error=0.1
    )
    with pytest.raises(fp.MeasurementError, match="max_orientation_error needs readings"):
        positions.reset(Q0, target[9:])
    positions.reset(Q0, target)  # full readings, a position-only task: judged on pose12 targets
    with pytest.raises(fp.ParameterError, match="no rotation for max_orientation_error"):
        positions.step(target[9:])
    positions.max_orientation_error = None
    positions.reset(Q0, target[9:])
    with pytest.raises(fp.ParameterError, match="this run's are positions only"):
        positions.max_orientation_error = 0.1  # set mid-run, it was never judged
    assert positions.guards.max_orientation_error is None

    class Marker(Sensor):  # one marker: positions only
        def measure(self, q):
            return super().measure(q)[9:]

    with pytest.raises(fp.MeasurementError, match="max_orientation_error needs readings"):
        fp.track(nominal, Marker(exact), scenario1_targets(nominal, 2), Q0,
                 fp.PseudoinverseSolver(F=POSITION_ONLY_F), max_orientation_error=0.1)  # fmt: skip


@pytest.mark.parametrize(
    ("name", "value"),
    [("max_position_error", -1.0), ("max_position_error", np.nan),
     ("max_orientation_error", "0.1"), ("max_orientation_error", np.pi),
     ("max_lost", -1), ("repeated", "skip"),
     ("max_model_residual", 0.0), ("max_model_residual", np.inf),
     ("max_step", [0.1, 0.1])],
)  # fmt: skip
def test_guards_are_checked_once_for_the_tracker_track_and_a_set_attribute(nominal, name, value):
    with pytest.raises(fp.ParameterError, match=name):
        fp.Tracker(nominal, **{name: value})
    with pytest.raises(fp.ParameterError, match=name):
        fp.track(nominal, Sensor(nominal), scenario1_targets(nominal, 2), Q0, **{name: value})
    tracker = fp.Tracker(nominal)
    with pytest.raises(fp.ParameterError, match=name):
        setattr(tracker, name, value)
    assert tracker.guards.off  # a refused value leaves the guards as they were


def test_track_takes_the_guards_in_the_generic_lane(nominal, exact):
    targets = scenario1_targets(nominal, 20)
    schedule = fp.Schedule(first=5, first_points=1, rest=3)
    solver = fp.PseudoinverseSolver()
    plant = fp.ModelPlant(exact, NOISE, 10 * NOISE, np.random.default_rng(3))
    compiled = fp.track(nominal, plant, targets, Q0, solver, schedule)
    # Guards that never act: the generic lane's run, the same as the compiled one to rounding.
    watched = dict(max_step=10.0, max_lost=0, repeated="drop", max_position_error=100.0,
                   max_orientation_error=3.0, max_innovation=100.0,
                   max_model_residual=100.0)  # fmt: skip
    plant = fp.ModelPlant(exact, NOISE, 10 * NOISE, np.random.default_rng(3))
    guarded = fp.track(nominal, plant, targets, Q0, solver, schedule, **watched)
    generic = fp.track(
        nominal, NoisySensor(exact, NOISE, 10 * NOISE, np.random.default_rng(3)), targets, Q0,
        solver, schedule,
    )  # fmt: skip
    np.testing.assert_array_equal(guarded.q, generic.q)
    np.testing.assert_allclose(guarded.q, compiled.q, rtol=0, atol=LANE_TOL)
    assert guarded.status == "ok" and guarded.dropped == 0
    # A wiring fault: the run stops at its first grid point and says why.
    start = np.linalg.norm(exact.pose12(Q0)[9:] - targets[0][9:])
    stopped = fp.track(nominal, Reversed(exact, Q0), targets, Q0, solver, schedule,
                       max_position_error=START_SLACK * start)  # fmt: skip
    assert stopped.status.startswith("watchdog at grid point 0: tracking error")
    assert len(stopped.q) == 0 and not np.isnan(stopped.q).any()


def test_a_guarded_result_records_its_guards_and_reads_them_back(nominal, exact, tmp_path):
    targets = scenario1_targets(nominal, 3)
    schedule = fp.Schedule(first=2, first_points=0, rest=2)
    step = np.linspace(0.01, 0.08, nominal.nq)
    guarded = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.PseudoinverseSolver(),
                       schedule, max_step=step, repeated="drop", max_position_error=100.0)  # fmt: skip
    guarded.save(tmp_path / "r.npz")
    meta = fp.TrackResult.load(tmp_path / "r.npz").meta
    assert meta["guards"] == {"max_step": step.tolist(), "repeated": "drop",
                              "max_position_error": 100.0}  # fmt: skip
    plain = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.PseudoinverseSolver(), schedule)
    assert "guards" not in plain.meta  # the default: results as before


class _Stalling(Sensor):
    """Stops delivering after 10 readings; before that, hands out each frame twice."""

    def measure(self, q):
        if self.calls >= 10:
            self.calls += 1
            return None
        if self.calls % 2:
            self.calls += 1
            return self.last
        self.last = super().measure(q)
        return self.last


def test_track_drops_repeated_frames_and_stops_a_stalled_sensor(nominal, exact):
    targets = scenario1_targets(nominal, 10)
    schedule = fp.Schedule(first=3, first_points=0, rest=3)
    kept = fp.track(nominal, _Stalling(exact), targets, Q0, fp.PseudoinverseSolver(), schedule)
    assert kept.status == "ok" and kept.dropped == 30 - 10 + 1  # the plant's lost readings
    result = fp.track(nominal, _Stalling(exact), targets, Q0, fp.PseudoinverseSolver(), schedule,
                      repeated="drop", max_lost=4)  # fmt: skip
    # Readings 1, 3, ... 9 repeat their frame (5 dropped); from 10 on none come: the 5th lost
    # in a row after the last accepted one (reading 8) is reading 13, at grid point 4.
    assert result.status.startswith("watchdog at grid point 4: 5 readings lost in a row")
    assert result.dropped == 5 + 4 and len(result.q) == 4


def test_track_batch_runs_guarded_tasks_as_serial_runs(nominal, exact):
    targets = scenario1_targets(nominal, 8)
    schedule = fp.Schedule(first=3, first_points=0, rest=2)
    tasks = [
        TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, fp.make_solver(name), schedule,
                  **guards)
        for name in ("pinv", "dls")
        for guards in ({}, {"max_step": 0.01}, {"max_position_error": 1e-3})
    ]  # fmt: skip
    batch = run_chunk(tasks)  # the unguarded tasks in lockstep, the others alone
    for task, result in zip(tasks, batch, strict=True):
        serial = fp.track(task.robot, task.plant, targets, Q0, task.solver, schedule,
                          max_step=task.max_step, max_position_error=task.max_position_error)  # fmt: skip
        np.testing.assert_array_equal(result.q, serial.q)
        assert result.status == serial.status
    assert batch[2].status.startswith("watchdog at grid point 0")


@pytest.mark.parametrize(
    "guard",
    [
        {"max_lost": 3},
        {"repeated": "drop"},
        {"max_innovation": 0.1},
        {"max_position_error": 0.01},
        {"max_orientation_error": 0.1},
    ],
)
def test_open_loop_refuses_reading_guards(guard):
    # Its IK reads only the nominal model: a watchdog there would never see the real arm.
    ur5, twin, q0, targets = _ur5_case()
    with pytest.raises(fp.ParameterError, match=f"{next(iter(guard))}.*max_step"):
        fp.track_open_loop(ur5, fp.ModelPlant(twin), targets[:3], q0, **guard)


def test_open_loop_takes_max_step():
    ur5, twin, q0, targets = _ur5_case()
    one = fp.Schedule(first=1, rest=1)  # one command per grid point
    r = fp.track_open_loop(ur5, fp.ModelPlant(twin), targets[:3], q0, schedule=one, max_step=1e-3)
    assert np.all(np.abs(np.diff(np.vstack([q0, r.q]), axis=0)) <= 1e-3 + 1e-15)


class Drifting:
    """A sensor that drifts: its readings slide along x by ``rate`` [m] per reading."""

    def __init__(self, robot, rate, noise, rng):
        self.robot, self.rate, self.noise, self.rng = robot, rate, noise, rng
        self.nq, self.calls = robot.nq, 0

    def measure(self, q):
        self.calls += 1
        f = self.robot.pose12(q)
        f[9:] += self.rng.normal(0.0, self.noise, 3)
        f[9] += self.rate * self.calls
        return f


def test_a_drifting_sensor_is_caught_by_the_model_residual_not_the_tracking_error():
    # The model is the arm's (a calibrated one): the loop follows the sensor, so its error
    # stays at the noise's level while the arm itself walks away with the drift.
    ur5, _, q0, targets = _ur5_case()
    rate, bound = 2e-4, 5e-3  # [m per reading], [m]
    plant = Drifting(ur5, rate, 1e-5, np.random.default_rng(5))
    tracker = fp.Tracker(ur5, max_position_error=bound, max_model_residual=bound)
    tracker.reset(q0, plant.measure(q0))
    with pytest.raises(fp.TrackingError, match="max_model_residual") as caught:
        for target in targets:
            for _ in range(PER_POINT):
                tracker.observe(plant.measure(tracker.step(target)))
    assert caught.value.kind == "model" and caught.value.error > bound
    assert plant.calls == pytest.approx(bound / rate, abs=2)  # caught as the drift passed it
    truth = np.linalg.norm(ur5.pose12(tracker.q)[9:] - tracker._target[9:])
    assert truth > 0.8 * bound  # the arm had gone, unseen by the tracking error
    plant = Drifting(ur5, 0.0, 1e-5, np.random.default_rng(5))  # no drift: the run goes on
    errors = _loop(fp.Tracker(ur5, max_model_residual=bound), plant, q0, targets)
    assert errors.size == POINTS * PER_POINT


def test_track_stops_a_drifting_run_at_its_grid_point():
    ur5, _, q0, targets = _ur5_case()
    schedule = fp.Schedule(first=3, first_points=0, rest=3)
    plant = Drifting(ur5, 1e-3, 0.0, np.random.default_rng(0))
    # Reading 1 is q0's; the 11th, grid point 3's first, is 1.1e-2 m off.
    r = fp.track(ur5, plant, targets, q0, fp.PseudoinverseSolver(), schedule,
                 max_model_residual=1.05e-2)  # fmt: skip
    assert r.status.startswith("watchdog at grid point 3: reading") and plant.calls == 11
    assert len(r.q) == 3 and r.meta["guards"] == {"max_model_residual": 1.05e-2}
