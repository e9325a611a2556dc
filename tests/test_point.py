"""Point IK (tracking/point.py): the compiled inner loop against the generic one, restarts
within the limits, early exits on stalls, the time budget, and reuse across targets."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.exceptions import ParameterError
from fpik_pin.sensors import POSITION_ONLY_F
from fpik_pin.tracking import PointIK, point_loop, solve, solve_with_restarts
from tests.helpers import NoisySensor, Sensor, chain_urdf, effort_only_limits

#: Point IK's tolerances in these tests [m, rad].
TOL = 1e-6
#: Lanes differ in rounding only, but a redundant arm's null-space motion amplifies it (DLS
#: with μ = 1e-8: by up to σ²/μ ~ 1e8): q agrees to this, the reached poses to TOL.
LANE_TOL = 1e-6
#: What one compiled solve of a few iterations may allocate [bytes], whatever its max_iter.
SOLVE_MEMORY = 2**20


@pytest.fixture(scope="module")
def panda():
    return fp.Robot.from_example_robot_data("panda")


def _targets(robot, count, seed=4):
    rng = np.random.default_rng(seed)
    return [robot.pose12(robot.random_configuration(rng)) for _ in range(count)]


@pytest.mark.parametrize(
    "make",
    [
        lambda: fp.PseudoinverseSolver(),
        lambda: fp.DampedLeastSquaresSolver(mu=1e-8),
        lambda: fp.KrylovFPISolver(),
        lambda: fp.TruncatedSVDSolver(threshold=1e-4),
    ],
)
@pytest.mark.parametrize("joint_limits", ["ignore", "clamp"])
def test_compiled_and_generic_point_ik_agree(panda, make, joint_limits):
    # Targets a few tenths of a radian from the seed: far ones send the unclamped Newton
    # steps on paths that amplify rounding, where only the statuses could be compared.
    seed = panda.middle_configuration()
    rng = np.random.default_rng(4)
    near = [panda.pose12(seed + 0.3 * rng.standard_normal(panda.nq)) for _ in range(6)]
    for target in near:
        kw = dict(tol_position=TOL, tol_orientation=TOL, max_iter=60, joint_limits=joint_limits)
        a = solve(panda, fp.ModelPlant(panda), target, seed, make(), **kw)
        b = solve(panda, Sensor(panda), target, seed, make(), **kw)
        assert a.status == b.status
        assert a.iterations == b.iterations and a.measurements == b.measurements
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=LANE_TOL)
        np.testing.assert_allclose(panda.pose12(a.q), panda.pose12(b.q), rtol=0, atol=2 * TOL)
        if a.converged:
            assert a.position_error <= TOL and a.orientation_error <= TOL


def test_point_ik_reads_a_noisy_model_plant_through_measure(panda):
    """Point IK's compiled loop has no noise: a noisy plant takes the generic loop, its noise."""
    target = panda.pose12(panda.middle_configuration() + 0.2)
    kw = dict(tol_position=1e-3, tol_orientation=1e-3, max_iter=30)
    a = solve(panda, fp.ModelPlant(panda, 1e-4, 1e-4, np.random.default_rng(6)), target,
              panda.middle_configuration(), **kw)  # fmt: skip
    b = solve(panda, NoisySensor(panda, 1e-4, 1e-4, np.random.default_rng(6)), target,
              panda.middle_configuration(), **kw)  # fmt: skip
    assert a.status == b.status and a.measurements == b.measurements
    np.testing.assert_array_equal(a.q, b.q)  # the same loop and readings, bit for bit


def test_noise_switched_on_after_a_solve_is_read(panda):
    # The compiled workspace built noise-free went on ignoring the plant's noise.
    seed = panda.middle_configuration()
    target = panda.pose12(seed + 0.2)
    kw = dict(tol_position=1e-3, tol_orientation=1e-3, max_iter=30, restarts=2)
    rng = np.random.default_rng(6)
    plant = fp.ModelPlant(panda, rng=rng)
    point = PointIK(panda, plant, **kw)
    quiet = point.solve(target, seed)[0]  # builds the compiled workspace
    plant.noise_std_position = plant.noise_std_rotation = 1e-4
    noisy = point.solve(target, seed)[0]
    sensor = NoisySensor(panda, 1e-4, 1e-4, np.random.default_rng(6))
    _same_solve(noisy, PointIK(panda, sensor, **kw).solve(target, seed)[0])
    assert rng.bit_generator.state == sensor.rng.bit_generator.state  # read on alike
    plant.noise_std_position = plant.noise_std_rotation = 0.0
    _same_solve(point.solve(target, seed)[0], quiet)  # the compiled workspace again


def test_a_solver_whose_parameters_lose_their_twin_runs_in_python(panda):
    # DLS with mu = 0 has no compiled twin: the compiled loop read the missing step.
    seed = panda.middle_configuration()
    target = panda.pose12(seed + 0.2)
    kw = dict(tol_position=TOL, tol_orientation=TOL, max_iter=40)
    point = PointIK(panda, fp.ModelPlant(panda), fp.DampedLeastSquaresSolver(mu=1e-8), **kw)
    compiled = point.solve(target, seed)[0]
    for mu, fresh_plant in ((0.0, Sensor(panda)), (1e-8, fp.ModelPlant(panda))):
        point.solver.mu = mu
        fresh = PointIK(panda, fresh_plant, fp.DampedLeastSquaresSolver(mu=mu), **kw)
        _same_solve(point.solve(target, seed)[0], fresh.solve(target, seed)[0])
    _same_solve(point.solve(target, seed)[0], compiled)


def test_restarts_are_drawn_within_the_limits_and_repeat(panda):
    seed = panda.middle_configuration()
    # A gain this small leaves every start where it was drawn: the best result is a start.
    solver = fp.JacobianTransposeSolver(gain=1e-12)
    far = _targets(panda, 1)[0]
    res, starts = solve_with_restarts(
        panda, fp.ModelPlant(panda), far, seed, solver, restarts=5,
        rng=np.random.default_rng(9), max_iter=1,
    )  # fmt: skip
    assert starts == 6 and not res.converged
    rng = np.random.default_rng(9)
    draws = [seed] + [panda.random_configuration(rng) for _ in range(5)]
    assert min(np.abs(res.q - d).max() for d in draws) < 1e-9
    for d in draws:
        assert np.all(d >= panda.lower) and np.all(d <= panda.upper)


def test_a_stalled_start_stops_early_in_both_lanes(panda):
    seed = panda.middle_configuration()
    unreachable = panda.pose12(seed).copy()
    unreachable[9:] += [2.0, 0.0, 0.0]  # 2 m beyond the arm's reach
    kw = dict(tol_position=TOL, tol_orientation=TOL, max_iter=400, patience=10)
    a = solve(panda, fp.ModelPlant(panda), unreachable, seed, fp.DampedLeastSquaresSolver(), **kw)
    b = solve(panda, Sensor(panda), unreachable, seed, fp.DampedLeastSquaresSolver(), **kw)
    assert a.status == b.status == "stalled"
    assert a.iterations == b.iterations < 400


def test_a_spent_time_budget_ends_the_restarts(panda):
    seed = panda.middle_configuration()
    unreachable = panda.pose12(seed).copy()
    unreachable[9:] += [2.0, 0.0, 0.0]
    for plant in (fp.ModelPlant(panda), Sensor(panda)):
        res, starts = solve_with_restarts(
            panda, plant, unreachable, seed, fp.DampedLeastSquaresSolver(), restarts=50,
            max_iter=400, time_budget=1e-9,
        )  # fmt: skip
        assert starts == 1 and res.status == "time budget spent"
        assert res.iterations < 400


def test_one_point_ik_object_equals_fresh_calls(panda):
    seed = panda.middle_configuration()
    targets = _targets(panda, 5, seed=8)
    kw = dict(tol_position=TOL, tol_orientation=TOL, max_iter=60, joint_limits="clamp")
    point = PointIK(
        panda, fp.ModelPlant(panda), fp.DampedLeastSquaresSolver(mu=1e-8), restarts=10,
        rng=np.random.default_rng(1), **kw,
    )  # fmt: skip
    rng = np.random.default_rng(1)
    for target in targets:
        a, na = point.solve(target, seed)
        b, nb = solve_with_restarts(
            panda, fp.ModelPlant(panda), target, seed, fp.DampedLeastSquaresSolver(mu=1e-8),
            restarts=10, rng=rng, **kw,
        )  # fmt: skip
        assert na == nb and a.status == b.status and a.iterations == b.iterations
        np.testing.assert_array_equal(a.q, b.q)


def test_settings_changed_after_construction_take_effect(panda):
    seed = panda.middle_configuration()
    target = panda.pose12(seed + 0.3)
    for compiled in (fp.ModelPlant(panda), Sensor(panda)):  # both lanes
        point = PointIK(panda, compiled, fp.DampedLeastSquaresSolver(mu=1e-8), restarts=0,
                        tol_position=TOL, tol_orientation=TOL)  # fmt: skip
        point.max_iter = 2
        res, _ = point.solve(target, seed)
        assert res.iterations <= 2 and not res.converged
        point.max_iter, point.tol_p, point.tol_o = 200, 1e-3, 1e-3
        loose, _ = point.solve(target, seed)
        point.tol_p = point.tol_o = TOL
        tight, _ = point.solve(target, seed)
        assert loose.converged and tight.converged and loose.iterations < tight.iterations


def _same_solve(a, b):
    assert (a.status, a.iterations, a.measurements) == (b.status, b.iterations, b.measurements)
    np.testing.assert_array_equal(a.q, b.q)


def test_a_full_pose_solver_swapped_in_is_judged_on_the_rotation(panda):
    seed = panda.middle_configuration()
    target = panda.pose12(seed + 0.3)
    # A loose position and a tight orientation: a run judged on the position alone stops early.
    kw = dict(restarts=0, tol_position=1e-3, tol_orientation=TOL, max_iter=80)
    point = PointIK(panda, fp.ModelPlant(panda), fp.PseudoinverseSolver(F=POSITION_ONLY_F), **kw)
    loose, _ = point.solve(target, seed)
    assert loose.converged and loose.orientation_error > TOL  # only the position was asked
    for swap in ("solver", "F"):
        if swap == "solver":
            point.solver = fp.PseudoinverseSolver()
        else:
            point.solver = fp.PseudoinverseSolver(F=POSITION_ONLY_F)
            point.solve(target, seed)
            point.solver.F = np.ones(12)
        res, _ = point.solve(target, seed)
        fresh, _ = PointIK(panda, fp.ModelPlant(panda), fp.PseudoinverseSolver(), **kw).solve(
            target, seed
        )
        assert res.converged and res.orientation_error <= TOL
        _same_solve(res, fresh)


def test_a_plant_or_solver_swapped_after_a_solve_is_the_one_used(panda):
    seed = panda.middle_configuration()
    target = panda.pose12(seed + 0.3)
    kw = dict(restarts=0, tol_position=TOL, tol_orientation=TOL, max_iter=50)
    point = PointIK(panda, fp.ModelPlant(panda), fp.DampedLeastSquaresSolver(mu=1e-8), **kw)
    point.solve(target, seed)  # builds the compiled workspace
    for plant, solver in ((Sensor(panda), fp.DampedLeastSquaresSolver(mu=1e-8)),
                          (fp.ModelPlant(panda), fp.JacobianTransposeSolver()),
                          (fp.ModelPlant(panda), fp.FPISolver())):  # fmt: skip
        point.plant, point.solver = plant, solver
        fresh = PointIK(panda, plant, type(solver)(**solver.params()), **kw)
        _same_solve(point.solve(target, seed)[0], fresh.solve(target, seed)[0])


def test_a_robot_of_another_size_set_after_a_solve_gets_its_own_limits(panda, nominal):
    # The limits and the restarts' bounds were the first robot's: the compiled lane refused
    # them, and the generic lane's commit read clamp limits past their end.
    kw = dict(restarts=2, tol_position=TOL, tol_orientation=TOL, max_iter=60)
    for first, second in ((panda, nominal), (nominal, panda)):
        for lane in (fp.ModelPlant, Sensor):
            point = PointIK(first, lane(first), fp.DampedLeastSquaresSolver(mu=1e-8), **kw)
            seed = first.middle_configuration()
            point.solve(first.pose12(seed + 0.2), seed)
            point.robot, point.plant = second, lane(second)
            point.rng = np.random.default_rng(0)
            fresh = PointIK(second, lane(second), fp.DampedLeastSquaresSolver(mu=1e-8), **kw)
            target = second.pose12(second.random_configuration(np.random.default_rng(5)))
            seed = second.middle_configuration()
            _same_solve(point.solve(target, seed)[0], fresh.solve(target, seed)[0])


def test_a_large_max_iter_costs_no_memory_until_used(panda):
    # A record per iteration was allocated ahead: 10^7 iterations took 150 MB before the
    # first, 10^8 exceeded the compiled lane's bound (the solve then ran in Python).
    seed = panda.middle_configuration()
    target = panda.pose12(seed + 0.3)
    kw = dict(restarts=0, tol_position=TOL, tol_orientation=TOL)
    point = PointIK(panda, fp.ModelPlant(panda), fp.DampedLeastSquaresSolver(mu=1e-8), **kw)
    small = point.solve(target, seed)[0]
    tracemalloc.start()
    try:
        point.max_iter = 10**8
        big = point.solve(target, seed)[0]
        fresh = PointIK(panda, fp.ModelPlant(panda), fp.DampedLeastSquaresSolver(mu=1e-8),
                        max_iter=10**8, **kw).solve(target, seed)[0]  # fmt: skip
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < SOLVE_MEMORY
    assert small.converged
    _same_solve(big, small)  # the compiled loop, bit for bit
    _same_solve(fresh, small)


class _WatchedFPI(fp.FPISolver):
    """The FPI with the diagnostics its compiled finish is handed kept in ``seen``."""

    def compiled_step(self):
        step = super().compiled_step()
        self.seen = []
        return dataclasses.replace(step, finish=lambda d: (self.seen.append(d), step.finish(d)))


@pytest.mark.parametrize("rows", [8, 24])
def test_a_start_longer_than_the_records_reuses_them(panda, monkeypatch, rows):
    # The records' rows are reused round by round: the stall rule, the clock and the
    # solver's finish see one run of iterations, as with rows for every iteration.
    seed = panda.middle_configuration()
    unreachable = panda.pose12(seed).copy()
    unreachable[9:] += [2.0, 0.0, 0.0]
    cases = [
        (_WatchedFPI, panda.pose12(seed + 0.3), dict(max_iter=100)),
        (_WatchedFPI, panda.pose12(seed + 0.3), dict(max_iter=2 * rows)),
        (fp.JacobianTransposeSolver, panda.pose12(seed + 0.3), dict(max_iter=400, patience=8)),
        (lambda: fp.DampedLeastSquaresSolver(mu=0.1), panda.pose12(seed + 0.3), {}),
        (fp.DampedLeastSquaresSolver, unreachable, dict(max_iter=400, time_budget=10.0)),
    ]
    statuses = set()
    for make, target, kw in cases:
        kw = dict(tol_position=TOL, tol_orientation=TOL, **kw)
        whole = PointIK(panda, fp.ModelPlant(panda), make(), **kw)
        expected = whole.solve(target, seed)[0]
        statuses.add(expected.status)
        assert 2 * rows <= expected.iterations
        with monkeypatch.context() as patch:
            patch.setattr(point_loop, "RECORD_ROWS", rows)
            reused = PointIK(panda, fp.ModelPlant(panda), make(), **kw)
            _same_solve(reused.solve(target, seed)[0], expected)
        if make is _WatchedFPI:
            (a,), (b,) = whole.solver.seen, reused.solver.seen
            assert a.keys() == b.keys()
            for key in a:
                assert len(a[key]) == expected.iterations
                np.testing.assert_array_equal(a[key], b[key])
    assert statuses == {"converged", "max_iter", "stalled"}


_RAISED_MAX_ITER = """
import numpy as np, fpik_pin as fp
panda = fp.load_robot("panda")
seed = panda.middle_configuration()
target = panda.pose12(panda.random_configuration(np.random.default_rng(3)))
point = fp.PointIK(panda, fp.ModelPlant(panda), fp.DampedLeastSquaresSolver(mu=1e-8),
                   restarts=0, max_iter=2)
point.solve(target, seed)
point.max_iter = 200
print(point.solve(target, seed)[0].iterations)
from fpik_pin.tracking import point_loop
point_loop.RECORD_ROWS = 16  # a long start in rounds of few rows, each solver's records
for solver in (fp.FPISolver(), fp.DampedLeastSquaresSolver(mu=1.0)):
    point = fp.PointIK(panda, fp.ModelPlant(panda), solver, restarts=0, max_iter=100)
    print(point.solve(target, seed)[0].iterations)
"""


def test_raising_max_iter_after_a_solve_stays_within_the_workspace():
    # The compiled loop writes a record per iteration unchecked: a workspace sized for the
    # first max_iter corrupted the heap (glibc's checks abort the process); a start longer
    # than the records reuses their rows.
    env = {**os.environ, "MALLOC_CHECK_": "3"}
    child = subprocess.run([sys.executable, "-c", _RAISED_MAX_ITER], capture_output=True,
                           text=True, env=env, timeout=120)  # fmt: skip
    assert child.returncode == 0, child.stderr[-2000:]
    raised, *long = map(int, child.stdout.split())
    assert 2 < raised <= 200 and long == [100, 100]


def test_bad_point_ik_options(panda):
    plant = fp.ModelPlant(panda)
    for kwargs, word in (
        ({"patience": 0}, "patience"),
        ({"patience": 2.5}, "patience"),
        ({"time_budget": -1.0}, "time_budget"),
        ({"time_budget": float("nan")}, "time_budget"),
        ({"restarts": -1}, "restarts"),
    ):
        with pytest.raises(ParameterError, match=word):
            PointIK(panda, plant, **kwargs)


def test_wrap_turns_converged_joints_into_the_limits_or_restarts():
    ur5 = fp.Robot.from_example_robot_data("ur5")
    plant = fp.ModelPlant(ur5)
    targets = _targets(ur5, 8, seed=12)
    rng = np.random.default_rng(3)
    for target in targets:
        point = PointIK(ur5, plant, fp.DampedLeastSquaresSolver(mu=1e-8), tol_position=TOL,
                        tol_orientation=TOL, max_iter=60, joint_limits="wrap")  # fmt: skip
        res, _ = point.solve(target, ur5.random_configuration(rng) * 3.0)
        if res.converged:
            assert np.all(res.q >= ur5.lower) and np.all(res.q <= ur5.upper)
            assert res.position_error <= TOL and res.orientation_error <= TOL
            np.testing.assert_allclose(ur5.pose12(res.q), target, rtol=0, atol=10 * TOL)
    many = PointIK(ur5, plant, fp.DampedLeastSquaresSolver(mu=1e-8), tol_position=TOL,
                   tol_orientation=TOL, max_iter=60, joint_limits="wrap", restarts=20)  # fmt: skip
    for target in targets:
        res, _ = many.solve(target, ur5.middle_configuration())
        assert res.converged and np.all(res.q >= ur5.lower) and np.all(res.q <= ur5.upper)


def test_wrap_leaves_joints_without_a_urdf_range_unturned():
    chain = [("revolute", [0, 0, 0.3], [0, 0, 1]), ("revolute", [0, 0, 0.3], [0, 1, 0]),
             ("revolute", [0, 0, 0.3], [0, 1, 0])]  # fmt: skip
    arm = fp.Robot.from_urdf_string(effort_only_limits(chain_urdf(chain, tool=[0.1, 0, 0])))
    q_goal = np.array([7.0, 0.4, -0.6])  # beyond a turn: nothing to wrap it into
    solver = fp.PseudoinverseSolver(F=POSITION_ONLY_F)
    point = PointIK(arm, fp.ModelPlant(arm), solver, tol_position=TOL, joint_limits="wrap")
    res, _ = point.solve(arm.pose12(q_goal), np.array([6.5, 0.3, -0.5]))
    assert res.converged and np.all(np.isfinite(res.q))
    assert res.position_error <= TOL


@pytest.mark.parametrize("name", ["pinv", "dls", "jt", "fpi-krylov"])
def test_wrap_returns_a_q_within_the_limits_when_no_start_converged(name):
    ur5 = fp.Robot.from_example_robot_data("ur5")
    plant = fp.ModelPlant(ur5)
    rng = np.random.default_rng(21)
    unreachable = ur5.pose12(ur5.middle_configuration())
    unreachable[9:] += 5.0  # [m], far beyond the reach: no start can converge
    for target in [unreachable, *_targets(ur5, 4, seed=22)]:
        point = PointIK(ur5, plant, fp.make_solver(name), tol_position=TOL,
                        tol_orientation=TOL, max_iter=3, joint_limits="wrap", restarts=2)  # fmt: skip
        res, _ = point.solve(target, ur5.random_configuration(rng) * 4.0)  # starts far outside
        assert np.all(res.q >= ur5.lower) and np.all(res.q <= ur5.upper), (name, res.status)
        reached = ur5.pose12(res.q)  # the errors are those of the returned q
        assert res.position_error == pytest.approx(np.linalg.norm(reached[9:] - target[9:]))


class LosesTheLast(Sensor):
    """Loses (``mode``) the reading with call number ``last``."""

    def __init__(self, robot, last, mode):
        super().__init__(robot)
        self.last, self.mode = last, mode

    def measure(self, q):
        x = super().measure(q)
        if self.calls != self.last:
            return x
        if self.mode == "nan":
            return np.full(12, np.nan)
        if self.mode == "lost":
            raise fp.MeasurementError("marker occluded")
        raise TimeoutError("no frame within 50 ms")


@pytest.mark.parametrize("mode", ["nan", "lost", "fault"])
def test_wrap_measures_the_moved_q_through_the_sensor_rules(mode):
    # The errors of a q moved into the limits come from one more reading: lost, it gave NaN
    # errors (or a raw MeasurementError), a plant fault a raw TimeoutError.
    ur5 = fp.Robot.from_example_robot_data("ur5")
    unreachable = ur5.pose12(ur5.middle_configuration())
    unreachable[9:] += 5.0
    start = ur5.middle_configuration()
    start[2] = 4.0  # beyond the elbow's ±π [rad]: the unconverged result is moved into it
    counting = Sensor(ur5)
    kwargs = dict(tol_position=TOL, tol_orientation=TOL, max_iter=3, joint_limits="wrap")
    PointIK(ur5, counting, fp.PseudoinverseSolver(), **kwargs).solve(unreachable, start)
    plant = LosesTheLast(ur5, counting.calls, mode)  # the reading at the moved q
    point = PointIK(ur5, plant, fp.PseudoinverseSolver(), **kwargs)
    if mode == "fault":
        with pytest.raises(fp.MeasurementError, match="TimeoutError"):
            point.solve(unreachable, start)
        return
    res, _ = point.solve(unreachable, start)
    assert np.all(res.q >= ur5.lower) and np.all(res.q <= ur5.upper)
    reached = ur5.pose12(res.q)  # read again: the errors are those of the returned q
    assert res.position_error == pytest.approx(np.linalg.norm(reached[9:] - unreachable[9:]))
    assert res.measurements == plant.calls


class LosesSome(Sensor):
    """Returns None for the readings with the call numbers ``lost``."""

    def __init__(self, robot, lost):
        super().__init__(robot)
        self.lost = lost

    def measure(self, q):
        x = super().measure(q)
        return None if self.calls in self.lost else x


@pytest.mark.parametrize("name", ["fpi", "secant", "broyden"])
def test_a_lost_reading_costs_point_ik_one_iteration_and_nothing_else(panda, name):
    # Its step is rolled back (Solver.rollback): the FPI's counter-rotation and the secant's
    # filters and probes go on as if it had never been taken.
    start = panda.middle_configuration()
    target = panda.pose12(start + 0.3)
    lost = (3, 7, 8)  # call 1 is the start's reading
    kw = dict(tol_position=1e-15, tol_orientation=1e-15)
    a = solve(panda, Sensor(panda), target, start, fp.make_solver(name), max_iter=12, **kw)
    b = solve(panda, LosesSome(panda, lost), target, start, fp.make_solver(name),
              max_iter=12 + len(lost), **kw)  # fmt: skip
    assert a.status == b.status == "max_iter"
    np.testing.assert_array_equal(a.q, b.q)


def test_an_unknown_point_ik_limit_mode_lists_the_valid_ones(panda):
    with pytest.raises(ParameterError, match="ignore, clamp, wrap"):
        PointIK(panda, fp.ModelPlant(panda), joint_limits="soft")


def test_the_fast_target_check_agrees_with_check_pose12(panda):
    from fpik_pin.exceptions import PoseError
    from fpik_pin.kernels.common import pose12_ok
    from fpik_pin.pose import ORTHONORMAL_TOL, check_pose12

    good = _targets(panda, 3)
    flipped = good[0].copy()
    flipped[6:9] *= -1.0  # det -1
    skewed = good[1].copy()
    skewed[0] += 10 * ORTHONORMAL_TOL
    nan = good[2].copy()
    nan[10] = np.nan
    point = PointIK(panda, fp.ModelPlant(panda), max_iter=1)
    for x in [*good, flipped, skewed, nan]:
        try:
            check_pose12(x)
            valid = True
        except PoseError:
            valid = False
        assert pose12_ok(x, ORTHONORMAL_TOL) == valid
        if not valid:
            with pytest.raises(PoseError, match="target"):
                point.solve(x, panda.middle_configuration())


def test_solve_with_restarts_converges_from_a_bad_start():
    panda = fp.Robot.from_example_robot_data("panda")
    rng = np.random.default_rng(11)
    target = panda.pose12(panda.random_configuration(rng))
    plant = fp.ModelPlant(panda)

    def solve():
        return solve_with_restarts(
            panda, plant, target, panda.middle_configuration(), fp.PseudoinverseSolver(),
            restarts=20, tol_position=1e-5, tol_orientation=1e-5, max_iter=100,
        )  # fmt: skip

    result, starts = solve()
    assert result.converged and 1 <= starts <= 21
    again, starts_again = solve()
    np.testing.assert_array_equal(result.q, again.q)
    assert starts == starts_again
    with pytest.raises(fp.ParameterError, match="restarts"):
        solve_with_restarts(panda, plant, target, panda.middle_configuration(), restarts=-1)


def test_solve_with_restarts_clamps_into_the_limits():
    arm = fp.Robot.from_example_robot_data("panda").with_locked_joints({"panda_joint7": 0.0})
    beyond = arm.middle_configuration()
    beyond[3] = arm.upper[3] + 0.3  # a pose whose nearby solution lies past joint 4's limit
    target = arm.pose12(beyond)
    q0 = beyond.copy()
    q0[3] -= 0.1  # near it (clamping also clamps the start)
    plant = fp.ModelPlant(arm)
    free, _ = solve_with_restarts(
        arm, plant, target, q0, fp.PseudoinverseSolver(), joint_limits="ignore"
    )
    clamped, _ = solve_with_restarts(
        arm,
        plant,
        target,
        q0,
        fp.PseudoinverseSolver(),
        max_iter=50,
        restarts=3,
        rng=np.random.default_rng(2),
    )  # fmt: skip (clamping is the default)
    assert free.converged and free.q[3] > arm.upper[3]
    assert np.all(clamped.q >= arm.lower) and np.all(clamped.q <= arm.upper)


@pytest.mark.parametrize("plant", [fp.ModelPlant, Sensor], ids=["compiled", "generic"])
def test_a_position_only_task_converges_on_the_position(plant):
    # F = 0 on the rotation asks for a position only: the orientation reached is not judged
    # (before, the run reached 1e-17 m and still reported max_iter after every iteration).
    so100 = fp.load_robot("so100")
    rng = np.random.default_rng(1)
    target = so100.pose12(so100.random_configuration(rng))
    target[:9] = np.eye(3).ravel()  # an orientation this 5-joint arm cannot also hold
    solver = fp.PseudoinverseSolver(F=POSITION_ONLY_F)
    res = solve(so100, plant(so100), target, so100.middle_configuration(), solver)
    assert res.converged and res.position_error <= TOL and res.iterations < 500
    assert res.orientation_error > 100 * TOL  # the orientation really was left free


class _PositionSensor(Sensor):
    """A marker's position only: 3 values [m]."""

    def measure(self, q):
        return super().measure(q)[9:]


def test_position_only_readings_need_a_position_only_task(panda):
    # As in track: a task weighting the rotation cannot be fed readings without one (before,
    # it iterated on the identity rotation put in their place and ended at max_iter).
    target = _targets(panda, 1)[0]
    q0 = panda.middle_configuration()
    with pytest.raises(fp.MeasurementError, match=r"position-only.*F = 0"):
        solve(panda, _PositionSensor(panda), target, q0, fp.PseudoinverseSolver())
    res = solve(
        panda, _PositionSensor(panda), target, q0, fp.PseudoinverseSolver(F=POSITION_ONLY_F)
    )
    assert res.converged and res.position_error <= TOL


def test_position_only_readings_tell_no_orientation_error(panda):
    # Before: the angle to the readings' stand-in identity rotation (2.9 rad; the tool was
    # 0.23 rad off on ur5), reported as the result's orientation error.
    target = _targets(panda, 1)[0]
    solver = fp.PseudoinverseSolver(F=POSITION_ONLY_F)
    res = solve(panda, _PositionSensor(panda), target, panda.middle_configuration(), solver)
    assert res.converged and res.position_error <= TOL and np.isnan(res.orientation_error)
    full = solve(panda, Sensor(panda), target, panda.middle_configuration(), solver)
    assert full.converged and np.isfinite(full.orientation_error)
