"""Every Jacobian solver's compiled twin against its readable numpy step.

A step from the same state goes through ``track`` twice: on a noise-free ModelPlant (the
compiled lane, the twin) and on ``tests.helpers.Sensor`` (the generic lane, the reference).
Where the reference is itself well conditioned the two agree to 1e-12; where it is not (DLS
with a small damping, CGLS run to the task rank), to the reference's own sensitivity: how
far its step moves when q moves by one part in 1e15 (three random nudges).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.batch import TrackTask, run_chunk
from fpik_pin.perturb import perturbed_twin
from fpik_pin.solvers import (
    BroydenSolver,
    DampedLeastSquaresSolver,
    JacobianTransposeSolver,
    KrylovFPISolver,
    OracleSolver,
    PseudoinverseSolver,
    TruncatedSVDSolver,
)
from fpik_pin.tracking import fast
from tests.helpers import NUDGE, Q0, NoisySensor, Sensor, rounding_sensitivity, scenario1_targets

#: Agreement of a well-conditioned step, relative to the step's scale max(1, |Δq|).
REFERENCE_TOL = 1e-12
#: How many times the reference's own rounding sensitivity a twin may differ by.
SENSITIVITY_FACTOR = 50.0
ONE_STEP = fp.Schedule(first=1, first_points=1, rest=1)
SCHEDULE = fp.Schedule(first=10, first_points=3, rest=4)
F = np.r_[np.full(9, 0.3), 1.0, 0.8, 1.0]

SOLVERS = {
    "jt": lambda exact, W, F=F: JacobianTransposeSolver(F=F, W=W),
    "pinv": lambda exact, W, F=F: PseudoinverseSolver(gain=0.7, F=F, W=W),
    "dls": lambda exact, W, F=F: DampedLeastSquaresSolver(F=F, W=W),
    "dls-adaptive": lambda exact, W, F=F: DampedLeastSquaresSolver(
        adaptive=True, sigma_threshold=2.0, F=F, W=W
    ),
    "dls-error": lambda exact, W, F=F: DampedLeastSquaresSolver(
        error_damping=True, mu=1e-2, F=F, W=W
    ),
    "svd": lambda exact, W, F=F: TruncatedSVDSolver(F=F, W=W),
    "svd-cut": lambda exact, W, F=F: TruncatedSVDSolver(threshold=0.3, F=F, W=W),
    "fpi-krylov": lambda exact, W, F=F: KrylovFPISolver(F=F, W=W),
    "fpi-krylov-2": lambda exact, W, F=F: KrylovFPISolver(sweeps=2, F=F, W=W),
    "broyden": lambda exact, W, F=F: BroydenSolver(mu=1e-3, F=F, W=W),
    "broyden-none": lambda exact, W, F=F: BroydenSolver(
        anchor="none", reset_on_growth=2.0, mu=1e-3, F=F, W=W
    ),
    "oracle": lambda exact, W, F=F: OracleSolver(exact, F=F, W=W),
}


@pytest.fixture(scope="module")
def arms():
    paper_nominal = fp.load_robot("paper:nominal")
    paper_exact = fp.load_robot("paper:exact")
    panda = fp.Robot.from_example_robot_data("panda")
    panda_exact, _ = perturbed_twin(panda, np.random.default_rng(3))
    ur5 = fp.Robot.from_example_robot_data("ur5")
    ur5_exact, _ = perturbed_twin(ur5, np.random.default_rng(3))
    return {
        "paper": (paper_nominal, paper_exact),
        "panda": (panda, panda_exact),
        "ur5": (ur5, ur5_exact),
    }


def _weights(robot):
    return np.linspace(0.5, 1.0, robot.nq)


def _one_step(nominal, exact, make, q, target, plant=None):
    W = _weights(nominal)
    plant = plant if plant is not None else fp.ModelPlant(exact)
    return fp.track(nominal, plant, target[None], q, make(exact, W), ONE_STEP)


def _assert_step(nominal, exact, make, q, target, rounding_keys=()):
    """The twin's step against the reference's, from q toward target.

    ``rounding_keys``: diagnostics that rounding decides (not compared).
    """
    twin = _one_step(nominal, exact, make, q, target)
    ref = _one_step(nominal, exact, make, q, target, Sensor(exact))
    assert twin.status == ref.status
    if ref.status != "ok":
        return
    scale = max(1.0, float(np.abs(ref.q[0] - q).max()))
    sensitivity = rounding_sensitivity(
        lambda q_: _one_step(nominal, exact, make, q_, target, Sensor(exact)).q, ref.q, q
    )
    tol = max(REFERENCE_TOL * scale, SENSITIVITY_FACTOR * sensitivity)
    np.testing.assert_allclose(twin.q[0], ref.q[0], rtol=0, atol=tol)
    for key in set(ref.diagnostics) - set(rounding_keys):
        np.testing.assert_allclose(
            twin.diagnostics[key], ref.diagnostics[key], rtol=1e-9, atol=tol, err_msg=key
        )


@pytest.mark.parametrize("arm", ["paper", "panda"])
@pytest.mark.parametrize("name", list(SOLVERS))
def test_twin_steps_match_the_reference(arms, arm, name):
    nominal, exact = arms[arm]
    rng = np.random.default_rng(7)
    for _ in range(4):
        q = nominal.random_configuration(rng)
        target = exact.pose12(q + 0.1 * rng.standard_normal(nominal.nq))
        _assert_step(nominal, exact, SOLVERS[name], q, target)


@pytest.mark.parametrize("name", list(SOLVERS))
def test_twin_steps_match_on_adversarial_inputs(arms, name):
    nominal, exact = arms["paper"]
    make = SOLVERS[name]
    q_straight = np.zeros(nominal.nq)  # stretched out: a singular Jacobian
    q = Q0.copy()
    far = exact.pose12(q).copy()
    far[9:] += np.array([3e3, -2e3, 1e3])  # a huge position error [m]
    flipped = exact.pose12(q).copy()
    flipped[:9] = (exact.placement(q).rotation @ np.diag([-1.0, -1.0, 1.0])).reshape(9)
    cases = [
        (q_straight, exact.pose12(q_straight + 0.01)),  # singular
        (q_straight, exact.pose12(q_straight)),  # singular and zero error
        (q, exact.pose12(q)),  # zero error
        (q, far),
        (q, flipped),  # the orientation error at π
    ]
    for q_start, target in cases:
        _assert_step(nominal, exact, make, q_start, target)


#: Where the adaptive threshold ε sits relative to σ_min, as factors: the twin decides with a
#: Cholesky of Ĵ Ĵᵀ − ε² I whether σ_min may be under ε, the reference with an SVD.
THRESHOLD_FACTORS = (1 - 1e-3, 1 - 1e-12, 1.0, 1 + 1e-12, 1 + 1e-3, 3.0)


@pytest.mark.parametrize("arm", ["paper", "panda"])
def test_adaptive_damping_agrees_at_its_threshold(arms, arm):
    """ε just under, at and just over σ_min of Ĵ = F½ J̆ W½: both branches of the twin's test."""
    nominal, exact = arms[arm]
    W = _weights(nominal)
    rng = np.random.default_rng(11)
    for _ in range(3):
        q = nominal.random_configuration(rng)
        target = exact.pose12(q + 0.05 * rng.standard_normal(nominal.nq))
        Jh = np.sqrt(F)[:, None] * nominal.jacobian12(q) * np.sqrt(W)[None, :]
        smin = np.linalg.svd(Jh, compute_uv=False)[5]
        for factor in THRESHOLD_FACTORS:

            def make(exact_, W_, eps=smin * factor):
                return DampedLeastSquaresSolver(adaptive=True, sigma_threshold=eps, F=F, W=W_)

            _assert_step(nominal, exact, make, q, target)


def _adaptive(exact, W, F=F):
    """DLS with its adaptive damping at the default ε (0.1: above σ_min of ur5's task nearly
    everywhere, so each step takes the smallest-eigenvalue path)."""
    return DampedLeastSquaresSolver(adaptive=True, F=F, W=W)


#: Configurations where the task's smallest singular values vanish [rad]: ur5's wrist (q5 = 0:
#: joints 4 and 6 aligned; σ6 ~ 1e-16), next to it (σ6 ~ 1e-6), and with the forearm folded
#: back too (σ5 ~ 2e-3, σ6 ~ 1e-16: two small); panda stretched out (joints 1, 3, 5, 7
#: aligned: σ6 ~ σ7 ~ 1e-17, repeated) and next to it; the paper arm stretched out.
SINGULAR_POSES = {
    "ur5": [
        np.array([0.3, -1.2, 1.4, -0.6, 0.0, 0.4]),
        np.array([0.3, -1.2, 1.4, -0.6, 1e-6, 0.4]),
        np.array([0.3, 0.7, 3.0387, -0.6, 0.0, 0.4]),
    ],
    "panda": [np.zeros(7), np.r_[0.0, 1e-6, 0.0, -1e-6, 0.0, 1e-6, 0.0]],
    "paper": [np.zeros(8)],
}


@pytest.mark.parametrize("arm", ["ur5", "panda", "paper"])
def test_adaptive_damping_matches_at_the_default_threshold(arms, arm):
    """σ_min² from the smallest eigenvalue of H Hᵀ against the reference's SVD of Ĵ, on a
    6-joint, a 7-joint and the 8-joint arm: random poses and exactly or nearly singular ones."""
    nominal, exact = arms[arm]
    rng = np.random.default_rng(29)
    cases = [nominal.random_configuration(rng) for _ in range(4)] + SINGULAR_POSES[arm]
    for q in cases:
        for offset in (0.0, 0.05):  # a zero and a small error
            target = exact.pose12(q + offset * rng.standard_normal(nominal.nq))
            _assert_step(nominal, exact, _adaptive, q, target)


def test_adaptive_damping_runs_match_on_a_six_joint_arm(arms):
    """A whole ur5 run (σ_min under ε throughout) in the compiled lane against the generic lane."""
    nominal, exact = arms["ur5"]
    q0 = nominal.middle_configuration() + 0.3
    targets = np.array([nominal.pose12(q0 + 0.01 * k) for k in range(12)])
    twin = _run(nominal, fp.ModelPlant(exact), _adaptive, exact, q0, targets)
    ref = _run(nominal, Sensor(exact), _adaptive, exact, q0, targets)
    assert twin.status == ref.status == "ok"
    assert np.all(twin.diagnostics["mu"] > DampedLeastSquaresSolver.mu.default)  # damped
    sensitivity = rounding_sensitivity(
        lambda q_: _run(nominal, Sensor(exact), _adaptive, exact, q_, targets).q, ref.q, q0
    )
    tol = max(REFERENCE_TOL, SENSITIVITY_FACTOR * sensitivity)
    np.testing.assert_allclose(twin.q, ref.q, rtol=0, atol=tol)
    np.testing.assert_allclose(twin.diagnostics["mu"], ref.diagnostics["mu"], rtol=1e-9)


def _run(nominal, plant, make, exact, q0, targets, joint_limits="ignore"):
    return fp.track(
        nominal, plant, targets, q0, make(exact, _weights(nominal)), SCHEDULE,
        joint_limits=joint_limits,
    )  # fmt: skip


def _assert_run(nominal, exact, make, targets, joint_limits="ignore"):
    """A whole run in the compiled lane against the generic lane's; returns the twin's."""
    twin = _run(nominal, fp.ModelPlant(exact), make, exact, Q0, targets, joint_limits)
    ref = _run(nominal, Sensor(exact), make, exact, Q0, targets, joint_limits)
    assert twin.status == ref.status
    assert twin.measurements == ref.measurements
    sensitivity = rounding_sensitivity(
        lambda q_: _run(nominal, Sensor(exact), make, exact, q_, targets, joint_limits).q,
        ref.q,
        Q0,
    )
    tol = max(REFERENCE_TOL, SENSITIVITY_FACTOR * sensitivity)
    np.testing.assert_allclose(twin.q, ref.q, rtol=0, atol=tol)
    return twin


@pytest.mark.parametrize("joint_limits", ["ignore", "clamp"])
@pytest.mark.parametrize("name", list(SOLVERS))
def test_whole_runs_match_the_generic_lane(arms, name, joint_limits):
    nominal, exact = arms["paper"]
    make = SOLVERS[name]
    twin = _assert_run(nominal, exact, make, scenario1_targets(nominal, 30), joint_limits)
    if joint_limits == "clamp":
        assert np.all(twin.q >= nominal.lower) and np.all(twin.q <= nominal.upper)


#: Partial tasks (zero weights): position only, position and the tool's z axis (a pointing
#: task: one rotation direction drops out), and one position row dropped.
PARTIAL_F = {
    "position-only": np.r_[np.zeros(9), 1.0, 1.0, 1.0],
    "pointing": np.r_[np.zeros(6), 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
    "no-z": np.r_[np.full(9, 0.3), 1.0, 1.0, 0.0],
}


@pytest.mark.parametrize("partial", list(PARTIAL_F))
@pytest.mark.parametrize("name", list(SOLVERS))
def test_partial_tasks_take_the_compiled_lane_and_match(arms, name, partial):
    """Zero task weights: the twin's 6-row form gets zero rows, its steps are the reference's."""
    nominal, exact = arms["paper"]
    weights = PARTIAL_F[partial]

    def make(exact_, W_):
        return SOLVERS[name](exact_, W_, F=weights)

    targets = scenario1_targets(nominal, 12)
    task_ = TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, make(exact, None), SCHEDULE)
    assert fast.fusable(task_.prepared())
    rng = np.random.default_rng(5)
    q_straight = np.zeros(nominal.nq)  # stretched out: a singular Jacobian
    cases = [(q_straight, exact.pose12(q_straight + 0.01))]
    for _ in range(3):
        q = nominal.random_configuration(rng)
        cases.append((q, exact.pose12(q + 0.1 * rng.standard_normal(nominal.nq))))
    # CGLS's sweeps past the task's rank run on rounding: their count is rounding's.
    for q, target in cases:
        _assert_step(nominal, exact, make, q, target, rounding_keys=("sweeps",))
    _assert_run(nominal, exact, make, targets)


#: Sensor noise of the noisy-lane runs [m and rad], and its seed.
NOISE, NOISE_SEED = 1e-5, 21


def _row_sensitivity(run, reference, q):
    """As :func:`tests.helpers.rounding_sensitivity`, per grid point (never less than at an earlier one)."""
    rng, worst = np.random.default_rng(0), np.zeros(len(reference))
    for _ in range(3):
        nudged = run(q + NUDGE * np.maximum(1.0, np.abs(q)) * rng.standard_normal(q.size)).q
        if nudged.shape == reference.shape:
            worst = np.maximum(worst, np.abs(nudged - reference).max(axis=1))
    return np.maximum.accumulate(worst)


#: The noisy-lane runs' solvers: the paper's FPI too.
NOISY_SOLVERS = {**SOLVERS, "fpi": lambda exact, W: fp.FPISolver(F=F, W=W)}


@pytest.mark.parametrize("name", list(NOISY_SOLVERS))
def test_noisy_model_plants_match_the_generic_lane(arms, name):
    """A noisy ModelPlant in the compiled lane against the same noise read by the generic lane.

    The plant's generator then stands where the generic lane's does, so a second run on the
    same plant reads the same continued stream in both lanes.
    """
    nominal, exact = arms["paper"]
    make = NOISY_SOLVERS[name]
    targets = scenario1_targets(nominal, 30)
    plant = fp.ModelPlant(exact, NOISE, NOISE, rng=np.random.default_rng(NOISE_SEED))
    sensor = NoisySensor(exact, NOISE, NOISE, np.random.default_rng(NOISE_SEED))
    run = TrackTask(nominal, plant, targets, Q0, make(exact, None), SCHEDULE).prepared()
    assert fast.fusable(run) and fast.lockstep_key(run) is None  # compiled, never grouped
    for start in (Q0, Q0 + 0.01):  # the second run continues each plant's stream
        stream = copy.deepcopy(sensor.rng)  # where this run's readings start

        def reference(q_, stream=stream):
            noisy = NoisySensor(exact, NOISE, NOISE, copy.deepcopy(stream))
            return _run(nominal, noisy, make, exact, q_, targets)

        calls = plant.calls
        twin = _run(nominal, plant, make, exact, start, targets)
        ref = _run(nominal, sensor, make, exact, start, targets)
        assert twin.status == ref.status
        assert twin.measurements == ref.measurements == plant.calls - calls
        q = ref.q[-1]
        np.testing.assert_array_equal(plant.measure(q), sensor.measure(q))  # the same next draw
        # Per grid point: some solvers amplify a rounding difference over a run (under noise
        # fpi-krylov-2 and broyden by 1e13); the well-conditioned ones are held to 1e-12.
        tol = np.maximum(
            REFERENCE_TOL, SENSITIVITY_FACTOR * _row_sensitivity(reference, ref.q, start)
        )
        assert np.all(np.abs(twin.q - ref.q) <= tol[:, None])
        assert np.all(np.abs(twin.measured - ref.measured) <= tol[:, None])


def test_every_solver_takes_the_compiled_lane(arms):
    nominal, exact = arms["paper"]
    targets = scenario1_targets(nominal, 3)
    for name, make in SOLVERS.items():
        run = TrackTask(
            nominal, fp.ModelPlant(exact), targets, Q0, make(exact, None), SCHEDULE
        ).prepared()
        assert fast.fusable(run), name
        run = TrackTask(nominal, Sensor(exact), targets, Q0, make(exact, None), SCHEDULE).prepared()
        assert not fast.fusable(run), name


def test_the_oracle_needs_its_own_exact_model_for_the_compiled_lane(arms):
    nominal, exact = arms["paper"]
    other = fp.load_robot("paper:exact")  # equal, but not the oracle's model
    targets = scenario1_targets(nominal, 3)
    run = TrackTask(
        nominal, fp.ModelPlant(other), targets, Q0, OracleSolver(exact), SCHEDULE
    ).prepared()
    assert not fast.fusable(run)


def test_lockstep_groups_of_mixed_solvers_are_bit_identical_to_serial(arms):
    nominal, exact = arms["paper"]
    targets = scenario1_targets(nominal, 20)
    rng = np.random.default_rng(11)
    tasks = []
    for make in SOLVERS.values():
        for _ in range(2):
            q0 = Q0 + 0.05 * rng.standard_normal(nominal.nq)
            solver = make(exact, _weights(nominal))
            tasks.append(TrackTask(nominal, fp.ModelPlant(exact), targets, q0, solver, SCHEDULE))
    grouped = run_chunk(tasks)
    for task, result in zip(tasks, grouped, strict=True):
        serial = task.run()
        assert result.status == serial.status
        np.testing.assert_array_equal(result.q, serial.q)
        np.testing.assert_array_equal(result.measured, serial.measured)
        for key, value in serial.diagnostics.items():
            np.testing.assert_array_equal(result.diagnostics[key], value)


def test_broyden_counts_resets_in_the_compiled_lane(arms):
    nominal, exact = arms["paper"]
    targets = scenario1_targets(nominal, 30)
    solver = BroydenSolver(anchor="none", reset_on_growth=1.01)
    result = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, solver, SCHEDULE)
    assert solver.resets == int(np.count_nonzero(result.diagnostics["reset"]))


#: Agreement of steps continued from a compiled run with the compiled run's own next steps.
CONTINUED_TOL = 1e-10


@pytest.mark.parametrize("name", ["broyden", "broyden-none"])
def test_broyden_continues_a_compiled_run_with_step(arms, name):
    """After a compiled run, step() goes on as the kernel would have (its state synced)."""
    nominal, exact = arms["paper"]
    targets = scenario1_targets(nominal, 12)
    K, more = len(targets), 3
    goal = exact.pose12(Q0 + 0.05)
    longer = np.vstack((targets, np.tile(goal, (more, 1))))

    def schedule(k):  # the same iterations, then one per extra grid point
        return SCHEDULE(k) if k < K else 1

    solver = SOLVERS[name](exact, _weights(nominal))
    run = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, solver, schedule,
                   joint_limits="ignore")  # fmt: skip
    extended = fp.track(nominal, fp.ModelPlant(exact), longer, Q0,
                        SOLVERS[name](exact, _weights(nominal)), schedule,
                        joint_limits="ignore")  # fmt: skip
    fresh = SOLVERS[name](exact, _weights(nominal))
    assert fast.fusable(prepare_for(nominal, exact, targets, fresh))  # the compiled lane ran
    np.testing.assert_array_equal(extended.q[:K], run.q)
    q = run.q[-1].copy()
    for m in range(more):
        q = solver.step(nominal, q, exact.pose12(q), goal).q
        np.testing.assert_allclose(q, extended.q[K + m], rtol=0, atol=CONTINUED_TOL)


def prepare_for(nominal, exact, targets, solver):
    """A prepared run of solver on a model plant (the compiled lane's candidate)."""
    from fpik_pin.tracking.run import prepare

    return prepare(nominal, fp.ModelPlant(exact), targets, Q0, solver, SCHEDULE, None,
                   "ignore", "grid")  # fmt: skip


def test_solvers_outside_the_twins_domain_take_the_generic_lane(arms):
    nominal, exact = arms["paper"]
    targets = scenario1_targets(nominal, 3)
    plant = fp.ModelPlant(exact)
    for solver in (
        DampedLeastSquaresSolver(mu=0.0),
        BroydenSolver(mu=0.0),
        PseudoinverseSolver(rcond=1e-16),
    ):
        assert not fast.fusable(TrackTask(nominal, plant, targets, Q0, solver, SCHEDULE).prepared())
