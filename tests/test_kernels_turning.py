"""Continuous joints in the compiled lane (kernels/turning.py) against the generic lane.

On a 7-joint arm with two continuous joints started several turns out: Pinocchio's
configuration as the kernel writes it against ``Robot.pinocchio_configuration``, the commit of
turning joints against the Tracker's on adversarial proposals, whole runs of every compiled
solver against the generic lane (``tests.helpers.Sensor``), lockstep groups against serial
runs, a joint winding on past the divergence bound, a noisy plant; point IK on it and on
kinova (a catalog arm with three continuous joints).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.batch import TrackTask, run_chunk
from fpik_pin.kernels import common as kc
from fpik_pin.kernels import turning
from fpik_pin.kernels.commit import DIVERGED_Q, OK
from fpik_pin.perturb import perturbed_twin
from fpik_pin.solvers.base import StepResult
from fpik_pin.tracking import fast, solve
from fpik_pin.trajectories.generated import home_configuration
from tests.helpers import NoisySensor, Sensor, chain_urdf, rounding_sensitivity

#: Agreement of the lanes where the reference is well conditioned (test_kernels_solvers').
REFERENCE_TOL = 1e-12
#: How many times the reference's own rounding sensitivity the compiled lane may differ by.
SENSITIVITY_FACTOR = 50.0
#: Point IK's tolerance [m, rad] and the lanes' agreement on q (test_point's).
POINT_TOL = 1e-6
SCHEDULE = fp.Schedule(first=10, first_points=3, rest=4)
#: The continuous joints of the test arm, and how many turns out its runs start.
CONTINUOUS = (0, 5)
F = np.r_[np.full(9, 0.3), 1.0, 0.8, 1.0]

SOLVERS = {
    "fpi": lambda exact: fp.FPISolver(F=F),
    "jt": lambda exact: fp.JacobianTransposeSolver(F=F),
    "pinv": lambda exact: fp.PseudoinverseSolver(gain=0.7, F=F),
    "dls": lambda exact: fp.DampedLeastSquaresSolver(F=F),
    "dls-adaptive": lambda exact: fp.DampedLeastSquaresSolver(adaptive=True, sigma_threshold=2.0),
    "svd": lambda exact: fp.TruncatedSVDSolver(threshold=0.3, F=F),
    "fpi-krylov": lambda exact: fp.KrylovFPISolver(F=F),
    "broyden": lambda exact: fp.BroydenSolver(mu=1e-3, F=F),
    "oracle": lambda exact: fp.OracleSolver(exact, F=F),
}


@pytest.fixture(scope="module")
def arm():
    z, y = [0, 0, 1], [0, 1, 0]
    axes = [z, y, z, y, z, y, z]
    lengths = [0.1, 0.2, 0.15, 0.2, 0.15, 0.1, 0.08]
    joints = [("continuous" if j in CONTINUOUS else "revolute", [0.0, 0.0, length], axis)
              for j, (axis, length) in enumerate(zip(axes, lengths, strict=True))]  # fmt: skip
    nominal = fp.Robot.from_urdf_string(chain_urdf(joints, tool=np.array([0.05, 0.0, 0.06])))
    exact, _ = perturbed_twin(nominal, np.random.default_rng(3))
    return nominal, exact


def _q0(nominal):
    q = np.array([0.3, 0.4, -0.2, 0.9, 0.1, -0.6, 0.2])
    q[CONTINUOUS[0]] += 3 * turning.TURN  # wound up: the commit's turns are not zero
    q[CONTINUOUS[1]] -= 5 * turning.TURN
    return q


def _targets(nominal, K=24):
    """A path on which every joint moves, the continuous ones by more than a turn's share."""
    q0 = _q0(nominal)
    s = np.linspace(0.0, 1.0, K)[:, None]
    return np.array([nominal.pose12(q) for q in q0 + s * np.linspace(0.6, -0.4, nominal.nq)])


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def test_the_kernel_writes_pinocchios_configuration_bit_for_bit(arm):
    nominal, _ = arm
    buffers = nominal.kinematics_buffers()
    assert buffers.continuous and buffers.q.size == nominal.nq + len(CONTINUOUS)
    n = nominal.nq
    W = np.zeros((1, 2 + n))
    W[0, 0] = 1.0
    tab = np.zeros((1, kc.TAB_WIDTH), dtype=np.int64)
    tab[0, kc.T_N], tab[0, kc.T_Q] = n, 2
    tab[0, kc.T_PIN_Q : kc.T_PIN_Q + 3] = (
        buffers.q.ctypes.data, buffers.q.size, buffers.q_map.ctypes.data,
    )  # fmt: skip
    rng = np.random.default_rng(8)
    adversarial = [0.0, -0.0, math.pi, -math.pi, 0.5 * math.pi, 2.5 * turning.TURN, 1e4,
                   -1e4 - 0.3, 1e15, 5e-324, np.nextafter(math.pi, 4.0)]  # fmt: skip
    for angle in adversarial + list(rng.uniform(-1e3, 1e3, 40)):
        q = rng.uniform(-2.0, 2.0, n)
        q[CONTINUOUS[0]], q[CONTINUOUS[1]] = angle, -angle
        W[0, 2:] = q
        turning.load_configurations(tab, W)
        np.testing.assert_array_equal(
            _bits(buffers.q), _bits(nominal.pinocchio_configuration(q)), err_msg=str(angle)
        )


class Propose(fp.Solver):
    """Proposes a fixed q (the generic lane only): the commit rule's input, chosen."""

    name = "propose"

    def __init__(self, proposal):
        super().__init__()
        self.proposal = proposal

    def step(self, robot, q, measured, target):
        return StepResult(self.proposal.copy())


@pytest.mark.parametrize("mode", ["clamp", "ignore"])
def test_the_turning_commit_is_the_trackers_bit_for_bit(arm, mode):
    nominal, _ = arm
    n, j, k = nominal.nq, CONTINUOUS[0], CONTINUOUS[1]
    limits = np.concatenate((nominal.lower, nominal.upper))
    where = nominal.kinematics_buffers().q_map
    rng = np.random.default_rng(9)
    tie = 2.5 * turning.TURN  # q / 2π = 2.5 (rounded to even: 2 turns)
    cases = []
    for a in (0.0, -0.0, tie, -tie, np.nextafter(tie, 0.0), 0.5 * turning.TURN, 1e4 - 0.2, -9e3):
        q = rng.uniform(-1.5, 1.5, n)
        q[j], q[k] = a, -a
        for step in (0.3, -0.7, 2e4, np.nan, np.inf):
            proposal = q + rng.uniform(-0.5, 0.5, n)
            proposal[j] += step
            cases.append((q, proposal))
        proposal = q.copy()
        proposal[1] = 3.0  # beyond a revolute joint's upper limit (2)
        cases.append((q, proposal))
    for q, proposal in cases:
        out = np.empty(n)
        code, norm = turning.commit_turning_proposal(
            proposal, q, limits, mode == "clamp", where, out
        )
        tracker = fp.Tracker(nominal, Propose(proposal), joint_limits=mode)
        tracker.reset(q, nominal.pose12(q))
        try:
            command = tracker.step(nominal.pose12(q))
        except fp.StepRejectedError as exc:
            assert exc.code == code != OK
            continue
        assert code == OK
        np.testing.assert_array_equal(_bits(out), _bits(command))
        assert norm == tracker.last_info["step_norm"]
    assert out.size == n


def _run(nominal, plant, make, exact, q0, targets, joint_limits="clamp"):
    return fp.track(nominal, plant, targets, q0, make(exact), SCHEDULE, joint_limits=joint_limits)


@pytest.mark.parametrize("name", list(SOLVERS))
def test_whole_runs_match_the_generic_lane(arm, name):
    nominal, exact = arm
    make, q0, targets = SOLVERS[name], _q0(nominal), _targets(nominal)
    task = TrackTask(nominal, fp.ModelPlant(exact), targets, q0, make(exact), SCHEDULE)
    assert fast.fusable(task.prepared())
    twin = _run(nominal, fp.ModelPlant(exact), make, exact, q0, targets)
    ref = _run(nominal, Sensor(exact), make, exact, q0, targets)
    assert twin.status == ref.status == "ok"
    assert twin.measurements == ref.measurements
    sensitivity = rounding_sensitivity(
        lambda q_: _run(nominal, Sensor(exact), make, exact, q_, targets).q, ref.q, q0
    )
    tol = max(REFERENCE_TOL, SENSITIVITY_FACTOR * sensitivity)
    np.testing.assert_allclose(twin.q, ref.q, rtol=0, atol=tol)
    np.testing.assert_allclose(twin.measured, ref.measured, rtol=0, atol=tol)
    # The continuous joints stay wound up (their turns kept), the others within their limits.
    assert abs(twin.q[-1, CONTINUOUS[0]] - q0[CONTINUOUS[0]]) < math.pi
    assert np.all(np.abs(np.delete(twin.q, CONTINUOUS, axis=1)) <= 2.0)


def test_lockstep_groups_are_bit_identical_to_serial_runs(arm):
    nominal, exact = arm
    targets = _targets(nominal, 12)
    rng = np.random.default_rng(11)
    tasks = []
    makers = [*SOLVERS.values(), lambda exact: fp.SecantSolver()]
    for make in makers:
        for _ in range(2):
            q0 = _q0(nominal) + 0.05 * rng.standard_normal(nominal.nq)
            tasks.append(TrackTask(nominal, fp.ModelPlant(exact), targets, q0, make(exact)))
    assert all(fast.lockstep_key(task.prepared()) is not None for task in tasks)
    for task, result in zip(tasks, run_chunk(tasks), strict=True):
        serial = task.run()
        assert result.status == serial.status
        np.testing.assert_array_equal(result.q, serial.q)
        np.testing.assert_array_equal(result.measured, serial.measured)


def test_a_continuous_joint_winds_on_past_the_divergence_bound_in_both_lanes(arm):
    nominal, exact = arm
    j = CONTINUOUS[1]
    q0 = _q0(nominal)
    q0[j] = DIVERGED_Q - 0.2  # after a long run
    roll = np.zeros(nominal.nq)
    roll[j] = 1.0
    targets = np.array([exact.pose12(q0 + roll * 0.05 * k) for k in range(12)])
    runs = [_run(nominal, plant, SOLVERS["pinv"], exact, q0, targets, "ignore")
            for plant in (fp.ModelPlant(exact), Sensor(exact))]  # fmt: skip
    twin, ref = runs
    assert twin.status == ref.status == "ok"
    assert twin.q[-1, j] > DIVERGED_Q
    np.testing.assert_allclose(twin.q, ref.q, rtol=0, atol=REFERENCE_TOL * DIVERGED_Q)
    # Point IK's commit judges the angle itself, in both lanes: the same start diverges.
    kw = dict(tol_position=POINT_TOL, tol_orientation=POINT_TOL, max_iter=20)
    a = solve(nominal, fp.ModelPlant(exact), targets[-1], q0, fp.PseudoinverseSolver(), **kw)
    b = solve(nominal, Sensor(exact), targets[-1], q0, fp.PseudoinverseSolver(), **kw)
    assert a.status == b.status and a.status.startswith("diverged")
    assert a.iterations == b.iterations


def test_a_noisy_plant_matches_the_generic_lane(arm):
    nominal, exact = arm
    noise, seed = 1e-5, 21
    make, q0, targets = SOLVERS["pinv"], _q0(nominal), _targets(nominal)
    plant = fp.ModelPlant(exact, noise, noise, rng=np.random.default_rng(seed))
    sensor = NoisySensor(exact, noise, noise, np.random.default_rng(seed))
    stream = copy.deepcopy(sensor.rng)
    twin = _run(nominal, plant, make, exact, q0, targets)
    ref = _run(nominal, sensor, make, exact, q0, targets)
    assert twin.status == ref.status and twin.measurements == ref.measurements
    sensitivity = rounding_sensitivity(
        lambda q_: _run(nominal, NoisySensor(exact, noise, noise, copy.deepcopy(stream)), make,
                        exact, q_, targets).q,
        ref.q, q0,
    )  # fmt: skip
    tol = max(REFERENCE_TOL, SENSITIVITY_FACTOR * sensitivity)
    np.testing.assert_allclose(twin.q, ref.q, rtol=0, atol=tol)


@pytest.mark.parametrize("robot_name", ["turning", "kinova"])
@pytest.mark.parametrize("mode", ["clamp", "wrap"])
def test_point_ik_takes_the_compiled_lane_and_agrees(arm, robot_name, mode):
    robot = arm[0] if robot_name == "turning" else fp.load_robot("kinova")
    seed = home_configuration(robot)  # kinova's middle configuration is singular (σ ~ 1e-14)
    seed[[i for i, kind in enumerate(robot.joint_types) if kind == "continuous"]] += 2 * math.pi
    rng = np.random.default_rng(4)
    kw = dict(tol_position=POINT_TOL, tol_orientation=POINT_TOL, max_iter=60, joint_limits=mode)
    for make in (fp.PseudoinverseSolver, fp.DampedLeastSquaresSolver):
        compiled = fp.PointIK(robot, fp.ModelPlant(robot), make(), **kw)
        generic = fp.PointIK(robot, Sensor(robot), make(), **kw)
        for _ in range(4):
            target = robot.pose12(seed + 0.3 * rng.standard_normal(robot.nq))
            (a, _), (b, _) = compiled.solve(target, seed), generic.solve(target, seed)
            assert compiled.compiled_ok and not generic.compiled_ok
            assert a.status == b.status and a.iterations == b.iterations
            np.testing.assert_allclose(a.q, b.q, rtol=0, atol=POINT_TOL)
