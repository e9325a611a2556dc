"""The online loop (Tracker): reset, step, observe, as a control loop uses it."""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.perturb import perturbed_twin
from fpik_pin.sensors import POSITION_ONLY_F
from fpik_pin.solvers.fpi import ReferenceFPISolver
from fpik_pin.solvers.secant import CompiledSecantSolver
from tests.helpers import Q0, Sensor, scenario1_targets

#: The same numbers as track's generic lane (it is built on the Tracker).
SAME_TOL = 0.0
#: A one-step-late sensor's readings paired with their joint values: tracking error [m]
#: left at the end of a slow path (lag of one step, not drift).
LATE_TOL = 1e-2
#: How far [rad] a half-metre glitch taken as a reading throws pinv's next commands at least.
GLITCH_MOVE = 0.05


def _loop(tracker, plant, targets, per_point=3, lose=()):
    """A control loop: command, read (some readings lost), observe."""
    tracker.reset(Q0, plant.measure(Q0))
    i = 0
    for target in targets:
        for _ in range(per_point):
            q_cmd = tracker.step(target)
            reading = None if i in lose else plant.measure(q_cmd)
            tracker.observe(reading)
            i += 1
    return tracker


def test_a_loop_of_steps_is_track(nominal, exact):
    targets = scenario1_targets(nominal, 20)
    schedule = fp.Schedule(first=3, first_points=0, rest=3)
    tracker = _loop(fp.Tracker(nominal, fp.PseudoinverseSolver(), joint_limits="ignore"),
                    fp.ModelPlant(exact), targets)  # fmt: skip
    result = fp.track(nominal, Sensor(exact), targets, Q0, fp.PseudoinverseSolver(), schedule)
    np.testing.assert_allclose(tracker.q, result.q[-1], rtol=0, atol=SAME_TOL)
    assert tracker.steps == 60 and tracker.dropped == 0


def test_lost_readings_keep_the_last_accepted_state(nominal, exact):
    targets = scenario1_targets(nominal, 5)
    plant = fp.ModelPlant(exact)
    tracker = fp.Tracker(nominal, fp.PseudoinverseSolver(), record=True)
    tracker.reset(Q0, plant.measure(Q0))
    q_cmd = tracker.step(targets[1])
    assert not tracker.observe(None)
    np.testing.assert_array_equal(tracker.q, Q0)  # the command was not accepted
    bad = plant.measure(q_cmd)
    bad[:9] *= 2.0  # not a rotation: as good as lost
    tracker.step(targets[1])
    assert not tracker.observe(bad) and tracker.dropped == 2
    q_cmd = tracker.step(targets[1])
    assert tracker.observe(plant.measure(q_cmd))
    np.testing.assert_array_equal(tracker.q, q_cmd)
    qs, fs = tracker.history
    assert qs.shape == (2, 8) and fs.shape == (2, 12)


def test_commands_stay_within_the_limits_by_default():
    arm = fp.Robot.from_example_robot_data("panda").with_locked_joints({"panda_joint7": 0.0})
    q0 = arm.middle_configuration() + np.array([0.03, -0.02, 0.05, 0.01, -0.04, 0.02])
    goal = q0.copy()
    goal[3] = arm.upper[3] + 0.3  # a path that follows joint 4 past its limit
    targets = [arm.pose12(q0 + t * (goal - q0)) for t in np.linspace(0, 1, 30)]
    plant = fp.ModelPlant(arm)
    for mode, inside in (("clamp", True), ("ignore", False)):
        tracker = fp.Tracker(arm, fp.FPISolver(lambda_a=0.1), joint_limits=mode)
        tracker.reset(q0, plant.measure(q0))
        worst = -np.inf
        for k, target in enumerate(targets):
            for _ in range(20 if k < 2 else 5):
                q_cmd = tracker.step(target)
                worst = max(worst, float(np.max(q_cmd - arm.upper)))
                tracker.observe(plant.measure(q_cmd))
        assert (worst <= 0.0) == inside


def test_misuse_and_bad_input_raise_fpik_errors(nominal, exact):
    tracker = fp.Tracker(nominal)
    with pytest.raises(fp.FpikError, match="before reset"):
        tracker.step(nominal.pose12(Q0))
    with pytest.raises(fp.MeasurementError, match="first measurement"):
        tracker.reset(Q0, np.full(12, np.nan))
    tracker.reset(Q0, fp.ModelPlant(exact).measure(Q0))
    with pytest.raises(fp.FpikError, match="without a command"):
        tracker.observe(nominal.pose12(Q0))
    with pytest.raises(fp.PoseError):
        tracker.step(np.zeros(12))
    with pytest.raises(fp.MeasurementError, match="shape"):
        tracker.step(nominal.pose12(Q0))
        tracker.observe(np.zeros(5))


def test_a_diverging_proposal_is_rejected_and_the_state_kept(nominal, exact):
    solver = fp.FPISolver(R_a=1e9, lambda_a=1.0, limiter="off")
    tracker = fp.Tracker(nominal, solver, joint_limits="ignore")
    q0 = np.full(8, 9999.0)
    tracker.reset(q0, fp.ModelPlant(exact).measure(q0))
    with pytest.raises(fp.StepRejectedError, match="diverged"):
        for _ in range(5):
            tracker.observe(fp.ModelPlant(exact).measure(tracker.step(nominal.pose12(Q0))))
    assert np.isfinite(tracker.q).all()


def test_tracker_arguments_are_checked(nominal):
    with pytest.raises(fp.ParameterError, match="record"):
        fp.Tracker(nominal, record="yes")
    with pytest.raises(fp.ParameterError, match="robot"):
        fp.Tracker("paper")
    with pytest.raises(fp.ParameterError, match="solver"):
        fp.Tracker(nominal, solver="pinv")


def test_a_refused_position_only_reading_does_not_stick_to_the_tracker(nominal, exact):
    # A full-pose solver refuses a 3-value reading; the tracker then still takes full poses
    # (position-only is what this run's sensor gives, not a state kept from a refused one).
    tracker = fp.Tracker(nominal, fp.PseudoinverseSolver())
    f0 = fp.ModelPlant(exact).measure(Q0)
    with pytest.raises(fp.MeasurementError, match="position-only"):
        tracker.reset(Q0, f0[9:])
    tracker.reset(Q0, f0)
    q = tracker.step(nominal.pose12(Q0))
    with pytest.raises(fp.MeasurementError, match="position-only"):
        tracker.observe(exact.pose12(q)[9:])
    assert not tracker.position_only
    assert tracker.observe(exact.pose12(q))  # the command still waits for its reading
    position = fp.Tracker(nominal, fp.PseudoinverseSolver(F=POSITION_ONLY_F))
    position.reset(Q0, f0[9:])
    assert position.position_only
    position.reset(Q0, f0)  # the next run's sensor gives full poses
    assert not position.position_only


def _late_loop(tracker, plant, targets, pair):
    """A sensor one step late: each reading is the pose at the command before the last."""
    tracker.reset(Q0, plant.measure(Q0))
    before = Q0.copy()
    for target in targets:
        for _ in range(3):
            q_cmd = tracker.step(target)
            tracker.observe(plant.measure(before), **({"at": before} if pair else {}))
            before = q_cmd
    return float(np.linalg.norm(plant.measure(q_cmd)[9:] - targets[-1][9:]))


@pytest.mark.parametrize("name", ["pinv", "secant"])
def test_a_late_reading_paired_with_its_joint_values_keeps_tracking(nominal, exact, name):
    targets = scenario1_targets(nominal, 80)
    plant = fp.ModelPlant(exact)
    paired = _late_loop(fp.Tracker(nominal, fp.make_solver(name)), plant, targets, True)
    taken_as_now = _late_loop(fp.Tracker(nominal, fp.make_solver(name)), plant, targets, False)
    assert paired < LATE_TOL < taken_as_now


def test_observe_at_is_checked(nominal, exact):
    plant = fp.ModelPlant(exact)
    tracker = fp.Tracker(nominal, fp.PseudoinverseSolver(), record=True)
    tracker.reset(Q0, plant.measure(Q0))
    tracker.step(nominal.pose12(Q0 + 0.01))
    with pytest.raises(fp.ConfigurationError, match="8 joint values"):
        tracker.observe(plant.measure(Q0), at=Q0[:3])
    with pytest.raises(fp.ConfigurationError, match="at must"):
        tracker.observe(plant.measure(Q0), at=["x"] * 8)
    assert not tracker.observe(plant.measure(Q0), at=np.full(8, np.nan))  # lost, not raised
    assert "joint values" in tracker.last_drop
    at = Q0 + 0.002
    tracker.step(nominal.pose12(Q0 + 0.01))
    assert tracker.observe(plant.measure(at), at=at)
    np.testing.assert_array_equal(tracker.q, at)
    np.testing.assert_array_equal(tracker.history[0][-1], at)


class _Glitching:
    """The exact arm, but some readings' positions are off by half a metre (a marker swap)."""

    def __init__(self, robot, at):
        self.plant, self.at, self.i = fp.ModelPlant(robot), set(at), -1
        self.nq = robot.nq

    def measure(self, q):
        self.i += 1
        f = self.plant.measure(q)
        if self.i in self.at:
            f[9:] += [0.5, 0.0, 0.0]
        return f


def test_max_innovation_drops_readings_far_from_their_prediction(nominal, exact):
    targets = scenario1_targets(nominal, 8)
    glitches = (9, 13, 14, 20)  # after the first steps' large moves

    def run(plant, lose=(), **options):
        tracker = fp.Tracker(nominal, fp.PseudoinverseSolver(), record=True, **options)
        tracker.reset(Q0, plant.measure(Q0))
        i = 0
        for target in targets:
            for _ in range(3):
                q_cmd = tracker.step(target)
                tracker.observe(None if i in lose else plant.measure(q_cmd))
                i += 1
        return tracker

    gated = run(_Glitching(exact, [g + 1 for g in glitches]), max_innovation=0.05)
    lost = run(fp.ModelPlant(exact), lose=glitches)
    assert gated.dropped == len(glitches) and "farther than the arm can" in gated.last_drop
    np.testing.assert_array_equal(gated.history[0], lost.history[0])
    clean = run(fp.ModelPlant(exact), max_innovation=0.05)  # no good reading is refused
    assert clean.dropped == 0
    np.testing.assert_array_equal(clean.history[0], run(fp.ModelPlant(exact)).history[0])
    taken = run(_Glitching(exact, [g + 1 for g in glitches]))  # each glitch throws q off
    assert taken.dropped == 0 and np.abs(taken.history[0] - clean.history[0]).max() > GLITCH_MOVE
    for bad in (0, -1.0, np.inf, "0.1", True):
        with pytest.raises(fp.ParameterError, match="max_innovation"):
            fp.Tracker(nominal, max_innovation=bad)


def test_a_bounded_record_keeps_the_last_pairs(nominal, exact):
    targets = scenario1_targets(nominal, 4)
    every = _loop(fp.Tracker(nominal, fp.PseudoinverseSolver(), record=True),
                  fp.ModelPlant(exact), targets, lose=(2, 5))  # fmt: skip
    last = _loop(fp.Tracker(nominal, fp.PseudoinverseSolver(), record=4),
                 fp.ModelPlant(exact), targets, lose=(2, 5))  # fmt: skip
    (qa, fa), (qb, fb) = every.history, last.history
    assert len(qa) == 1 + 12 - 2 and qb.shape == (4, 8) and fb.shape == (4, 12)
    np.testing.assert_array_equal(qb, qa[-4:])
    np.testing.assert_array_equal(fb, fa[-4:])
    for bad in (0, -1, 2.5, "4"):
        with pytest.raises(fp.ParameterError, match="record"):
            fp.Tracker(nominal, fp.PseudoinverseSolver(), record=bad)


def test_a_position_only_task_takes_position_targets(nominal, exact):
    plant = fp.ModelPlant(exact)
    targets = scenario1_targets(nominal, 6)
    a = fp.Tracker(nominal, fp.PseudoinverseSolver(F=POSITION_ONLY_F))
    b = fp.Tracker(nominal, fp.PseudoinverseSolver(F=POSITION_ONLY_F))
    for tracker in (a, b):
        tracker.reset(Q0, plant.measure(Q0)[9:])
    turned = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]).ravel()
    for target in targets:  # the rotation of a pose12 target is not read: any one will do
        qa, qb = a.step(target[9:]), b.step(np.concatenate((turned, target[9:])))
        np.testing.assert_array_equal(qa, qb)
        a.observe(plant.measure(qa)[9:])
        b.observe(plant.measure(qb)[9:])
    full = fp.Tracker(nominal, fp.PseudoinverseSolver())
    full.reset(Q0, plant.measure(Q0))
    with pytest.raises(fp.ParameterError, match=r"position-only target.*F = 0"):
        full.step(targets[1][9:])
    with pytest.raises(fp.ParameterError, match="finite"):
        a.step([0.1, np.nan, 0.2])
    with pytest.raises(fp.ParameterError):
        a.step(["a", "b", "c"])


@pytest.mark.parametrize("bad", ["nan", "position-only", "short-q0"])
def test_a_failed_reset_leaves_no_run_to_step_from(nominal, exact, bad):
    # After a refused reset the arm is wherever the new run was to start: stepping on from
    # the earlier run's q would command a jump from a state that is no longer true.
    plant = fp.ModelPlant(exact)
    tracker = fp.Tracker(nominal, fp.PseudoinverseSolver())
    tracker.reset(Q0, plant.measure(Q0))
    tracker.observe(plant.measure(tracker.step(nominal.pose12(Q0 + 0.05))))
    q1 = Q0 - 0.2
    q0, reading = {
        "nan": (q1, np.full(12, np.nan)),
        "position-only": (q1, plant.measure(q1)[9:]),
        "short-q0": (q1[:3], plant.measure(q1)),
    }[bad]
    with pytest.raises(fp.FpikError):
        tracker.reset(q0, reading)
    assert tracker.q is None and tracker.measured is None
    with pytest.raises(fp.ConfigurationError, match="before reset"):
        tracker.step(nominal.pose12(q1))
    tracker.reset(q1, plant.measure(q1))  # a good reset starts the new run
    assert tracker.steps == 0 and tracker.step(nominal.pose12(q1)).shape == (8,)


@pytest.mark.parametrize("name", ["secant", "fpi"])
def test_a_solver_reset_for_another_run_stops_the_first_runs_steps(nominal, exact, name):
    # Measured before: two Trackers on one secant solver tracked to 1e-4 m (4e-9 m apart);
    # the FPI, reset for a 6-joint arm, commanded made-up values for the paper arm's q7, q8.
    ur5 = fp.load_robot("ur5")
    other, q_other = (ur5, ur5.middle_configuration()) if name == "fpi" else (nominal, Q0 + 0.1)
    solver = fp.make_solver(name)
    first, second = fp.Tracker(nominal, solver), fp.Tracker(other, solver)
    first.reset(Q0, exact.pose12(Q0))
    second.reset(q_other, other.pose12(q_other))
    with pytest.raises(fp.ConfigurationError, match=r"reset for another run.*deepcopy"):
        first.step(nominal.pose12(Q0))
    second.observe(other.pose12(second.step(other.pose12(q_other))))  # the solver's run now
    first.reset(Q0, exact.pose12(Q0))  # taken back by a reset
    assert first.step(nominal.pose12(Q0)).shape == (8,)
    with pytest.raises(fp.ConfigurationError, match="another run"):
        second.step(other.pose12(q_other))


def test_a_view_that_raises_does_not_lose_the_reading(nominal, exact):
    class Broken:
        def update(self, q, target, measured):
            raise RuntimeError("viewer gone")

    tracker = fp.Tracker(nominal, fp.PseudoinverseSolver(), view=Broken(), record=True)
    tracker.reset(Q0, exact.pose12(Q0))
    q_cmd = tracker.step(nominal.pose12(Q0 + 0.05))
    with pytest.raises(RuntimeError, match="viewer gone"):
        tracker.observe(exact.pose12(q_cmd))
    np.testing.assert_array_equal(tracker.q, q_cmd)  # the arm is there: the next step starts there
    assert len(tracker.history[0]) == 2


def test_start_keeps_its_own_copy_of_q0(nominal, exact):
    # A controller may read its joints into one buffer that it refills every cycle.
    solver, buffer = fp.PseudoinverseSolver(), Q0.copy()
    solver.reset(nominal, buffer)
    tracker = fp.Tracker(nominal, solver)
    tracker.start(buffer, exact.pose12(buffer))
    buffer[:] = 1.0
    np.testing.assert_array_equal(tracker.q, Q0)


#: A far target's joint change on ur5 [rad]: one pinv step jumped 12.6 rad (limit to limit).
FAR = np.array([1.2, -0.8, 0.9, 0.7, -1.0, 0.5])
#: The per-command bound of the max_step tests [rad].
MAX_STEP = 0.05
#: sent ± max_step, then minus sent, rounds by an ulp of q [rad].
ROUNDING = 1e-12


def test_max_step_bounds_every_command_change_and_still_reaches_the_target():
    ur5 = fp.load_robot("ur5")
    q0 = ur5.middle_configuration()
    target = ur5.pose12(q0 + FAR)
    jumps = {}
    for bound in (None, MAX_STEP):
        tracker = fp.Tracker(ur5, fp.PseudoinverseSolver(), max_step=bound)
        tracker.reset(q0, ur5.pose12(q0))
        sent, jumps[bound] = q0, 0.0
        for i in range(200):
            q_cmd = tracker.step(target)
            jumps[bound] = max(jumps[bound], float(np.abs(q_cmd - sent).max()))
            assert np.all(q_cmd >= ur5.lower) and np.all(q_cmd <= ur5.upper)
            tracker.observe(None if i % 5 == 3 else ur5.pose12(q_cmd))  # some lost: still bound
            sent = q_cmd
    assert jumps[None] > 1.0 and jumps[MAX_STEP] <= MAX_STEP + ROUNDING
    assert np.linalg.norm(ur5.pose12(tracker.q)[9:] - target[9:]) < 1e-9


def test_max_step_per_joint_and_from_outside_the_limits(nominal, exact):
    bound = np.linspace(0.01, 0.08, 8)
    q0 = Q0.copy()
    q0[0] = nominal.upper[0] + 0.5  # a warm start beyond the limit
    tracker = fp.Tracker(nominal, fp.PseudoinverseSolver(), max_step=bound)
    with pytest.warns(UserWarning, match="q0 of .* is outside the joint limits: joint1"):
        tracker.reset(q0, exact.pose12(q0))
    sent = q0
    for _ in range(60):
        q_cmd = tracker.step(nominal.pose12(Q0))
        assert np.all(np.abs(q_cmd - sent) <= bound + ROUNDING)
        tracker.observe(exact.pose12(q_cmd))
        sent = q_cmd
    assert sent[0] <= nominal.upper[0]  # walked back in, 0.01 rad at a time


@pytest.mark.parametrize(
    "bad", [0.0, -0.1, np.nan, np.inf, True, "0.1", [0.1] * 7, [0.1] * 7 + [0]]
)
def test_max_step_must_be_positive_numbers_one_per_joint(nominal, bad):
    with pytest.raises(fp.ParameterError, match="max_step"):
        fp.Tracker(nominal, max_step=bad)


def test_max_lost_raises_once_the_sensor_stops_delivering(nominal, exact):
    tracker = fp.Tracker(nominal, fp.PseudoinverseSolver(), max_lost=2)
    tracker.reset(Q0, exact.pose12(Q0))
    target = nominal.pose12(Q0 + 0.02)
    lost = [None, np.full(12, np.nan), None, None, None]
    for i, reading in enumerate(lost):  # two lost, one good (i = 2), two lost
        q_cmd = tracker.step(target)
        tracker.observe(exact.pose12(q_cmd) if i == 2 else reading)
    assert tracker.lost_in_a_row == 2 and tracker.dropped == 4
    held = tracker.q.copy()
    tracker.step(target)
    with pytest.raises(fp.MeasurementError, match=r"3 readings lost in a row.*max_lost = 2"):
        tracker.observe(None)
    np.testing.assert_array_equal(tracker.q, held)  # the last accepted state, still
    assert tracker.dropped == 5
    with pytest.raises(fp.ParameterError, match="max_lost"):
        fp.Tracker(nominal, max_lost=-1)


#: Solvers that carry state from step to step, and the twins the registry does not list: the
#: FPI's numpy reference and the secant's compiled twin in the generic lane.
TWINS = {"fpi-reference": ReferenceFPISolver, "secant-compiled": CompiledSecantSolver}
#: Counters of what the steps did: a rolled-back step is not counted.
COUNTERS = ("overflows", "probes", "resets")
#: Seeded pattern of lost readings: how many readings each step loses before one arrives.
LOSS_SEED, LOSSES = 7, (0, 0, 0, 0, 1, 1, 2)


def _ur5_twin():
    ur5 = fp.load_robot("ur5")
    twin, _ = perturbed_twin(ur5, np.random.default_rng(0))
    q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])  # elbow up, away from singularities
    qs = q0 + np.outer(np.linspace(0.0, 0.05, 20), np.ones(6))
    return ur5, twin, q0, np.array([ur5.pose12(q) for q in qs])


@pytest.mark.parametrize("arm", ["paper", "ur5"])
@pytest.mark.parametrize("name", [*fp.SOLVERS, *TWINS])
def test_a_lost_reading_costs_one_step_and_nothing_else(nominal, exact, arm, name):
    # A lost step is rolled back (Solver.rollback): the accepted pairs and the solver's
    # counters are bit for bit those of a run that never took it. Before, the FPI's next step
    # paired a reading with itself (no counter-rotation: 0.018 rad apart on the paper arm)
    # and the secant's filters and probe schedule aged a step (3.8e-4 rad).
    if arm == "paper":
        robot, real, q0, points = nominal, exact, Q0, scenario1_targets(nominal, 20)
    else:
        robot, real, q0, points = _ur5_twin()
    plant = fp.ModelPlant(real)
    targets = np.repeat(points, 3, axis=0)
    losses = np.random.default_rng(LOSS_SEED).choice(LOSSES, size=len(targets))
    assert np.count_nonzero(losses == 2) >= 3  # lost in a row, too
    runs, counts = [], []
    # Lost as a None reading, or never read at all: the next step supersedes the command.
    for lose, told in ((np.zeros_like(losses), True), (losses, True), (losses, False)):
        solver = TWINS[name]() if name in TWINS else fp.make_solver(name, plant=plant)
        tracker = fp.Tracker(robot, solver, record=True)
        tracker.reset(q0, plant.measure(q0))
        for target, lost in zip(targets, lose, strict=True):
            for _ in range(lost):
                tracker.step(target)
                if told:
                    assert not tracker.observe(None)
            assert tracker.observe(plant.measure(tracker.step(target)))
        assert tracker.dropped == (lose.sum() if told else 0)
        runs.append(tracker.history[0])
        counts.append({key: getattr(solver, key) for key in COUNTERS if hasattr(solver, key)})
    for run, count in zip(runs[1:], counts[1:], strict=True):
        np.testing.assert_array_equal(runs[0], run)
        assert counts[0] == count


def test_a_lost_reading_after_the_solver_left_the_run_rolls_nothing_back(nominal, exact):
    plant = fp.ModelPlant(exact)
    solver = fp.FPISolver()
    tracker = fp.Tracker(nominal, solver)
    tracker.reset(Q0, plant.measure(Q0))
    tracker.observe(plant.measure(tracker.step(nominal.pose12(Q0 + 0.01))))
    tracker.step(nominal.pose12(Q0 + 0.02))
    other = fp.Tracker(nominal, solver)
    other.reset(Q0 + 0.1, plant.measure(Q0 + 0.1))  # the solver is this run's now
    other.observe(plant.measure(other.step(nominal.pose12(Q0))))
    state = solver.state
    assert not tracker.observe(None)  # lost: the other run's state is left alone
    np.testing.assert_array_equal(solver.state.q_prev, state.q_prev)
    with pytest.raises(fp.ConfigurationError, match="reset for another run"):
        tracker.step(nominal.pose12(Q0))


class SlowSensor:
    """A sensor with a new frame every ``period`` loop steps, its last frame in between."""

    def __init__(self, robot, q0, period=2.5):
        self.robot, self.period, self.calls = robot, period, 0
        self.frame, self.frame_number = robot.pose12(q0), 0

    def read(self, q):
        number = int(self.calls / self.period) + 1
        self.calls += 1
        if number != self.frame_number:
            self.frame, self.frame_number = self.robot.pose12(q), number
        return self.frame.copy()


#: Measured with a frame every 2.5 steps, 2 steps a grid point: dropped repeats, 7.4e-3 m.
SLOW_SENSOR_TOL = 1e-2


def test_repeated_drop_loses_a_slow_sensors_repeated_frames(nominal, exact):
    targets = scenario1_targets(nominal, 60)
    worst = {}
    for mode in ("accept", "drop"):
        tracker = fp.Tracker(nominal, fp.PseudoinverseSolver(), repeated=mode)
        tracker.reset(Q0, exact.pose12(Q0))
        sensor, worst[mode] = SlowSensor(exact, Q0), 0.0
        for k, target in enumerate(targets):
            for _ in range(2):
                tracker.observe(sensor.read(tracker.step(target)))
            if k >= 20:
                error = np.linalg.norm(exact.pose12(tracker.q)[9:] - target[9:])
                worst[mode] = max(worst[mode], error)
    assert worst["accept"] > 1.0 and worst["drop"] <= SLOW_SENSOR_TOL
    assert "repeated" in tracker.last_drop and tracker.dropped > 0


def test_repeated_drop_keeps_a_still_arms_readings_and_watches_a_frozen_sensor(nominal, exact):
    tracker = fp.Tracker(nominal, fp.PseudoinverseSolver(), repeated="drop", max_lost=3)
    tracker.reset(Q0, exact.pose12(Q0))
    for _ in range(40):  # converged on a reachable target: the same reading is the true one
        tracker.observe(exact.pose12(tracker.step(exact.pose12(Q0))))
    assert tracker.dropped == 0
    frozen = tracker.measured.copy()
    q_cmd = tracker.step(exact.pose12(Q0 + 1e-12))  # a move below a reading's resolution
    assert 0 < np.abs(q_cmd - tracker.q).max() <= fp.tracking.guards.REPEATED_MOVE
    assert tracker.observe(frozen)
    with pytest.raises(fp.MeasurementError, match=r"4 readings lost in a row.*repeated"):
        for _ in range(4):
            tracker.step(exact.pose12(Q0 + 0.05))
            tracker.observe(frozen)
    with pytest.raises(fp.ParameterError, match="repeated"):
        fp.Tracker(nominal, repeated="skip")


def test_a_reset_warns_of_joints_the_clamp_leaves_free():
    import io
    import warnings

    import yourdfpy

    from tests.helpers import chain_urdf

    xml = chain_urdf([("revolute", [0, 0, 0.3], [0, 0, 1]), ("revolute", [0.3, 0, 0], [0, 1, 0])],
                     tool=[0.2, 0, 0])  # fmt: skip
    urdf = yourdfpy.URDF.load(io.StringIO(xml), build_scene_graph=False, load_meshes=False)
    urdf.robot.joints[0].limit.lower = urdf.robot.joints[0].limit.upper = None  # "[0, 0]"
    arm = fp.Robot.from_urdf_string(urdf.write_xml_string().decode())
    q0 = np.array([0.3, 0.2])
    with pytest.warns(UserWarning, match=r"j1 .*no range in the URDF.*not clamped"):
        fp.Tracker(arm).reset(q0, arm.pose12(q0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fp.Tracker(arm, joint_limits="ignore").reset(q0, arm.pose12(q0))
        fp.track(
            arm,
            fp.ModelPlant(arm),
            arm.pose12(q0)[None],
            q0,
            fp.PseudoinverseSolver(),
            fp.Schedule(first=2, first_points=1, rest=2),
        )  # fmt: skip (its result says so)


def test_a_continuous_joint_may_wind_on_past_the_divergence_bound():
    # A tool roll that follows a turning target winds up: 1e4 rad at 12.5 rad/s is 13 min.
    from fpik_pin.kernels.commit import DIVERGED_Q
    from fpik_pin.solvers.base import StepResult
    from tests.helpers import chain_urdf

    z, y = [0, 0, 1], [0, 1, 0]
    joints = [("revolute", [0, 0, 0.1], z), ("revolute", [0, 0, 0.3], y),
              ("revolute", [0, 0, 0.3], y), ("continuous", [0, 0, 0.1], z)]  # fmt: skip
    arm = fp.Robot.from_urdf_string(chain_urdf(joints, tool=np.array([0.05, 0, 0.05])))
    q0 = np.array([0.1, 0.3, 0.5, DIVERGED_Q - 0.2])  # after a long run
    roll = np.array([0.0, 0.0, 0.0, 1.0])  # the continuous joint
    tracker = fp.Tracker(arm, fp.PseudoinverseSolver())
    tracker.reset(q0, arm.pose12(q0))
    for k in range(1, 9):
        for _ in range(3):
            tracker.observe(arm.pose12(tracker.step(arm.pose12(q0 + roll * 0.05 * k))))
    assert tracker.q[3] > DIVERGED_Q
    np.testing.assert_allclose(arm.pose12(tracker.q), arm.pose12(q0 + roll * 0.4), atol=1e-9)

    class Spin(fp.Solver):
        name = "spin"

        def step(self, robot, q, measured, target):
            return StepResult(q + roll * 2 * DIVERGED_Q)  # a step that blew up

    tracker = fp.Tracker(arm, Spin())
    tracker.reset(q0, arm.pose12(q0))
    with pytest.raises(fp.StepRejectedError, match="diverged"):
        tracker.step(arm.pose12(q0))


def test_a_robot_or_limit_mode_set_after_construction_is_the_one_used(nominal, exact):
    # The tracker kept the first robot's clamp limits and mode: another robot's joints were
    # clamped into the first's limits (a larger robot's read past their end, unchecked).
    panda = fp.Robot.from_example_robot_data("panda")
    q = panda.middle_configuration()
    targets = [panda.pose12(q + d) for d in (0.5, 1.0, 1.5)]

    def run(tracker):
        tracker.reset(q, panda.pose12(q))
        for target in targets:
            tracker.observe(panda.pose12(tracker.step(target)))
        return tracker.q

    for first, mode in ((nominal, "clamp"), (panda, "ignore")):
        tracker = fp.Tracker(first, fp.PseudoinverseSolver(), joint_limits=mode)
        tracker.robot, tracker.joint_limits = panda, "clamp"
        fresh = fp.Tracker(panda, fp.PseudoinverseSolver(), joint_limits="clamp")
        np.testing.assert_array_equal(run(tracker), run(fresh))
    bounded = fp.Tracker(nominal, fp.PseudoinverseSolver(), max_step=np.full(nominal.nq, 0.1))
    bounded.robot = panda
    with pytest.raises(fp.ParameterError, match="max_step"):
        bounded.reset(q, panda.pose12(q))


def test_a_reset_outside_the_limits_warns_naming_the_joint():
    import warnings

    arm = fp.Robot.from_example_robot_data("panda")
    q0 = arm.middle_configuration()
    q0[0] = 90.0  # degrees given as radians
    with pytest.warns(
        UserWarning, match=r"q0 of .* is outside the joint limits: panda_joint1 = 90 rad.*degrees\?"
    ):
        fp.Tracker(arm).reset(q0, arm.pose12(q0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fp.Tracker(arm, joint_limits="ignore").reset(q0, arm.pose12(q0))
        inside = arm.middle_configuration()
        fp.Tracker(arm).reset(inside, arm.pose12(inside))
