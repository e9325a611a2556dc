"""Sensor faults, sensor noise, singular starts, joint limits and divergence, for every solver.

The driver's contract under faults (see docs/reliability.md): a lost reading (the plant raises
MeasurementError) or a reading with a non-finite entry is a *drop*: the driver keeps its last
accepted state (q and f(q)), goes on with the next iteration and counts it in
``result.dropped``. Whatever happens, ``result.q`` never holds NaN, and a run that blows up
stops with a status instead of returning garbage.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.experiments.singularity import Q_SINGULAR_8DOF, sigma6

#: The paper scenarios' start configuration [rad].
Q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
SHORT = fp.Schedule(first=10, first_points=2, rest=4)
#: σ6 below this (relative to σ1) counts as exactly singular (machine precision ~ 1e-16).
SINGULAR_REL = 1e-12
#: A nominal paper-arm configuration with σ6 = 3.5e-15 (σ1 = 20): found by minimizing σ6 with
#: Nelder-Mead from random starts. q = 0 is *not* singular (two parallel axes, 7 others left).
Q_SINGULAR_NOMINAL = np.array(
    [
        2.1586942041632815,
        -0.5221988840621721,
        0.9111550250319622,
        -2.819030808101701,
        1.607957404807765,
        1.6266704715962694,
        2.079988747104966,
        0.7929244057651481,
    ]
)
#: σ6 of the paper arms at q = 0 (axes 2 and 3 parallel): far from zero.
SIGMA6_AT_ZERO = {"nominal": 0.0941, "exact": 0.1024}
#: Linear-tracking tolerance of the fault runs with pinv [m].
FAULT_TRACKING_TOL = 1e-3


@pytest.fixture(scope="module")
def panda() -> fp.Robot:
    return fp.Robot.from_example_robot_data("panda")


@pytest.fixture(scope="module")
def ur5() -> fp.Robot:
    return fp.Robot.from_example_robot_data("ur5")


def every_solver(plant) -> list[fp.Solver]:
    return [fp.make_solver(name, plant=plant) for name in fp.SOLVERS]


SOLVER_NAMES = list(fp.SOLVERS)


def make(name: str, plant) -> fp.Solver:
    """A solver by name; the oracle gets the plant's model (a FaultyPlant has one too)."""
    return fp.make_solver(name, exact=plant.robot)


def scenario_targets(robot: fp.Robot, q0: np.ndarray, points: int, rate: float = 1e-3):
    """Targets along q1 (the paper's S1 direction) from q0 on ``robot``."""
    qs = np.tile(q0, (points, 1))
    qs[:, 0] += rate * np.arange(points)
    return np.array([robot.pose12(q) for q in qs])


def assert_clean(result: fp.TrackResult) -> None:
    """No NaN in anything the driver produced."""
    for name in ("q", "measured", "position_error", "orientation_error"):
        assert np.all(np.isfinite(getattr(result, name))), name


class FaultyPlant:
    """A plant that loses the readings whose call number is in ``lost``, or fakes them.

    Args:
        robot: The real arm's model.
        lost: Call numbers (1-based; call 1 is the driver's reading at q0) that fail.
        mode: ``"raise"`` (MeasurementError), ``"nan"`` (all NaN), ``"one-nan"`` (one NaN
            entry) or ``"inf"``.
    """

    def __init__(self, robot: fp.Robot, lost, mode: str = "raise"):
        self.robot, self.nq, self.lost, self.mode = robot, robot.nq, set(lost), mode
        self.calls = 0
        self.seen: list[np.ndarray] = []

    def measure(self, q):
        self.calls += 1
        self.seen.append(np.array(q, copy=True))
        if self.calls not in self.lost:
            return self.robot.pose12(q)
        if self.mode == "raise":
            raise fp.MeasurementError("marker occluded")
        x = self.robot.pose12(q)
        if self.mode == "nan":
            return np.full(12, np.nan)
        x[10] = np.nan if self.mode == "one-nan" else np.inf
        return x


# --------------------------------------------------------------------------- sensor faults
@pytest.mark.parametrize("mode", ["raise", "nan", "one-nan", "inf"])
def test_drops_are_counted_exactly_and_the_run_goes_on(nominal, exact, mode):
    targets = scenario_targets(nominal, Q0, 40)
    lost = set(range(5, 10_000, 7))
    plant = FaultyPlant(exact, lost, mode)
    r = fp.track(nominal, plant, targets, Q0, fp.PseudoinverseSolver(), SHORT)
    assert r.ok and len(r.q) == len(targets)
    assert r.measurements == plant.calls == 1 + r.iterations.sum()
    assert r.dropped == len(lost & set(range(1, plant.calls + 1)))
    assert_clean(r)
    assert r.position_error[-1] < FAULT_TRACKING_TOL


def test_a_lost_reading_keeps_the_last_state(nominal, exact):
    """After the first reading every one is lost: q never moves off q0, and nothing is NaN."""
    plant = FaultyPlant(exact, range(2, 10_000))
    targets = scenario_targets(nominal, Q0, 5)
    r = fp.track(nominal, plant, targets, Q0, fp.PseudoinverseSolver(), SHORT)
    assert r.ok and r.dropped == r.measurements - 1
    np.testing.assert_array_equal(r.q, np.tile(Q0, (len(targets), 1)))
    np.testing.assert_array_equal(r.measured, np.tile(exact.pose12(Q0), (len(targets), 1)))
    # Within a grid point the solver is asked again from the same state (the same target), so
    # the plant keeps seeing the same proposal (call 1 was at q0).
    first = plant.seen[1 : 1 + SHORT.first]
    assert all(np.array_equal(first[0], q) for q in first)


@pytest.mark.parametrize("name", SOLVER_NAMES)
def test_every_solver_survives_random_drops(nominal, exact, name):
    rng = np.random.default_rng(8)
    lost = set(np.flatnonzero(rng.random(2000) < 0.2) + 2)  # 20 % of readings, never the first
    plant = FaultyPlant(exact, lost, "raise")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fp.solvers.AbstractRadiusWarning)
        r = fp.track(
            nominal, plant, scenario_targets(nominal, Q0, 30), Q0, make(name, plant), SHORT
        )
    assert r.ok and r.dropped > 0
    assert r.dropped == len(lost & set(range(1, plant.calls + 1)))
    assert_clean(r)


class RaggedPlant:
    """A plant whose readings after the first are ragged nested lists (a broken driver)."""

    def __init__(self, robot: fp.Robot):
        self.robot, self.nq, self.calls = robot, robot.nq, 0

    def measure(self, q):
        self.calls += 1
        return self.robot.pose12(q) if self.calls == 1 else [[1.0, 2.0], [3.0]]


def test_a_ragged_reading_is_a_named_plant_fault(nominal, exact):
    targets = scenario_targets(nominal, Q0, 3)
    r = fp.track(nominal, RaggedPlant(exact), targets, Q0, fp.PseudoinverseSolver(), SHORT)
    assert not r.ok and "not a numeric pose" in r.status
    tracker = fp.Tracker(nominal)
    with pytest.raises(fp.MeasurementError, match="not a numeric pose"):
        tracker.reset(Q0, [[1.0, 2.0], [3.0]])
    tracker.reset(Q0, exact.pose12(Q0))
    tracker.step(targets[1])
    with pytest.raises(fp.MeasurementError, match="not a numeric pose"):
        tracker.observe([[1.0, 2.0], [3.0]])


def test_solve_counts_drops_too(exact):
    plant = FaultyPlant(exact, range(3, 10_000, 3), "nan")
    res = fp.solve(exact, plant, exact.pose12(Q0 + 0.05), Q0)
    assert res.converged and np.all(np.isfinite(res.q))
    assert res.measurements == plant.calls


# --------------------------------------------------------------------------- sensor noise
#: Noise levels of the short noise runs [m and rad].
NOISE_LEVELS = (1e-5, 1e-3, 1e-2)
#: Settled true position error of pinv is below this many σ (measured: ≈ 10 σ, see
#: docs/reliability.md), plus the noise-free floor.
NOISE_GAIN_BOUND = 50.0


@pytest.mark.parametrize("sigma", NOISE_LEVELS)
def test_noisy_tracking_settles_near_the_noise_floor(nominal, exact, sigma):
    targets = scenario_targets(nominal, Q0, 60)
    plant = fp.ModelPlant(exact, sigma, sigma, np.random.default_rng(3))
    r = fp.track(nominal, plant, targets, Q0, fp.PseudoinverseSolver(), SHORT)
    assert r.ok
    assert_clean(r)
    true = np.array([exact.pose12(q) for q in r.q])
    err = fp.pose.position_error(targets, true)[len(targets) // 2 :]
    assert np.median(err) < NOISE_GAIN_BOUND * sigma


@pytest.mark.parametrize("name", SOLVER_NAMES)
def test_every_solver_stays_finite_under_the_largest_noise(nominal, exact, name):
    plant = fp.ModelPlant(exact, 1e-2, 1e-2, np.random.default_rng(4))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fp.solvers.AbstractRadiusWarning)
        r = fp.track(
            nominal, plant, scenario_targets(nominal, Q0, 30), Q0, make(name, plant), SHORT
        )
    assert r.ok
    assert_clean(r)


def test_noise_study_returns_finite_arrays():
    from fpik_pin.experiments.reliability import noise_study

    study = noise_study(levels=(1e-4, 1e-2), solvers=("pinv", "fpi"), points=20, repeats=1)
    assert study.position_error.shape == (2, 2)
    assert study.orientation_error.shape == (2, 2)
    assert np.all(np.isfinite(study.position_error))
    assert np.all(np.isfinite(study.baseline_position_error))
    assert study.finite.all()
    pinv = study.solvers.index("pinv")
    # More noise, more error (pinv follows the noise).
    assert study.position_error[pinv, 1] > study.position_error[pinv, 0]


# --------------------------------------------------------------------------- singular starts
def test_paper_arm_at_zero_has_parallel_axes_but_is_not_singular(nominal, exact):
    for variant, robot in (("nominal", nominal), ("exact", exact)):
        axes = robot.joint_axes(np.zeros(8))
        assert abs(abs(axes[1] @ axes[2]) - 1.0) < (1e-12 if variant == "nominal" else 0.02)
        assert sigma6(robot, np.zeros(8)) == pytest.approx(SIGMA6_AT_ZERO[variant], abs=1e-4)


def relative_sigma6(robot: fp.Robot, q: np.ndarray) -> float:
    s = np.linalg.svd(robot.jacobian6(q), compute_uv=False)
    return float(s[5] / s[0])


def ur5_wrist_aligned() -> np.ndarray:
    """q5 = 0 puts the axes of joints 4 and 6 on one line: a wrist singularity."""
    return np.array([0.3, -1.2, 1.5, -0.4, 0.0, 0.7])


SINGULAR_STARTS = {
    "paper-nominal-singular": ("paper", lambda: Q_SINGULAR_NOMINAL),
    "paper-exact-singular": ("paper", lambda: Q_SINGULAR_8DOF),
    "panda-zero": ("panda", lambda: np.zeros(7)),
    "ur5-zero": ("ur5", lambda: np.zeros(6)),
    "ur5-wrist": ("ur5", ur5_wrist_aligned),
}


def models_for(kind: str, nominal, exact, panda, ur5) -> tuple[fp.Robot, fp.Robot]:
    return {"paper": (nominal, exact), "panda": (panda, panda), "ur5": (ur5, ur5)}[kind]


@pytest.mark.parametrize("case", list(SINGULAR_STARTS))
def test_the_singular_starts_are_exactly_singular(case, nominal, exact, panda, ur5):
    kind, q0 = SINGULAR_STARTS[case]
    model, real = models_for(kind, nominal, exact, panda, ur5)
    robot = real if case == "paper-exact-singular" else model
    assert relative_sigma6(robot, q0()) < (1e-9 if case == "paper-exact-singular" else SINGULAR_REL)


@pytest.mark.parametrize("case", list(SINGULAR_STARTS))
@pytest.mark.parametrize("target", ["near", "unreachable"])
def test_every_solver_stays_finite_from_a_singular_start(case, target, nominal, exact, panda, ur5):
    kind, q0_fn = SINGULAR_STARTS[case]
    model, real = models_for(kind, nominal, exact, panda, ur5)
    q0 = q0_fn()
    plant = fp.ModelPlant(real)
    if target == "near":
        targets = scenario_targets(model, q0, 12)
    else:  # straight out along the arm, three times as far: no solver can get there
        x = model.pose12(q0)
        x[9:] *= 3.0
        targets = np.tile(x, (12, 1))
    for solver in every_solver(plant):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", fp.solvers.AbstractRadiusWarning)
            r = fp.track(model, plant, targets, q0, solver, SHORT)
        assert r.ok or r.status.startswith(("diverged", "non-finite")), (solver.name, r.status)
        assert_clean(r)
        assert np.all(np.abs(r.q) <= fp.tracking.DIVERGED_Q)


@pytest.mark.parametrize("name", SOLVER_NAMES)
def test_point_ik_from_a_singular_start_is_finite(panda, name):
    plant = fp.ModelPlant(panda)
    target = panda.pose12(np.full(7, 0.05))
    res = fp.solve(panda, plant, target, np.zeros(7), make(name, plant), max_iter=60)
    assert np.all(np.isfinite(res.q)) and np.isfinite(res.position_error)
    assert res.status in ("converged", "max_iter") or res.status.startswith("diverged")


# --------------------------------------------------------------------------- joint limits
@pytest.mark.parametrize("side", ["lower", "upper"])
@pytest.mark.parametrize("arm", ["panda", "ur5_limited"])
def test_every_solver_stays_finite_from_a_joint_limit(arm, side):
    robot = fp.Robot.from_example_robot_data(arm)
    q0 = getattr(robot, side).copy()
    assert np.all(np.isfinite(q0))
    plant = fp.ModelPlant(robot)
    inward = -np.sign(q0 - robot.middle_configuration()) * 0.05
    targets = np.array([robot.pose12(q0 + inward * k / 10) for k in range(10)])
    for solver in every_solver(plant):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", fp.solvers.AbstractRadiusWarning)
            r = fp.track(robot, plant, targets, q0, solver, SHORT)
        assert r.ok, (solver.name, r.status)
        assert_clean(r)


# --------------------------------------------------------------------------- divergence
DIVERGING = {
    "pinv": {"gain": 1e6},
    "dls": {"gain": 1e6},
    "svd": {"gain": 1e6},
    "jt": {"gain": 1e6},
    "fpi-krylov": {"gain": 1e6},
}


@pytest.mark.parametrize("name", list(DIVERGING))
def test_divergence_is_reported_not_returned_as_nan(nominal, exact, name):
    solver = fp.make_solver(name, **DIVERGING[name])
    targets = np.tile(nominal.pose12(np.full(8, 0.3)), (10, 1))
    r = fp.track(nominal, fp.ModelPlant(exact), targets, np.zeros(8), solver, SHORT)
    assert r.status.startswith(("diverged", "non-finite")), r.status
    assert not r.ok
    assert_clean(r)
    assert len(r.q) < len(targets)


def test_fpi_cannot_diverge_its_q_stays_on_the_abstract_sphere(nominal, exact):
    """Without the limiter the abstract rotation alone keeps |q| <= R_a (no overflow)."""
    solver = fp.FPISolver(lambda_a=0.5, limiter="off", R_a="auto")
    targets = np.tile(nominal.pose12(np.full(8, 0.3)), (10, 1))
    r = fp.track(nominal, fp.ModelPlant(exact), targets, np.zeros(8), solver, SHORT)
    assert r.ok
    assert_clean(r)
    radius = r.diagnostics["radius"]
    assert np.all(np.linalg.norm(r.q, axis=1) <= radius.max() * (1 + 1e-12))
