"""Every solver behind the common protocol, on the paper arms and on panda."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.solvers.fpi import AbstractRadiusWarning
from tests.helpers import Q0, scenario1_targets
from tests.helpers import Sensor as CountingPlant

PINV_TRACKING_TOL = 1e-4  # [m], the bound
BROYDEN_TRACKING_TOL = 1e-6  # [m]
FPI_BOUND = 2.0  # [m] the FPI's error must stay below its initial error (~1.6 m) bound


def all_solvers(plant, gain_scale=1.0):
    """One of each solver; ``gain_scale`` rescales the transpose-type gains (units 1/m²)."""
    scaled = {"fpi": {"lambda_a": 5e-4 * gain_scale}, "jt": {"gain": 5e-4 * gain_scale}}
    return [fp.make_solver(name, plant=plant, **scaled.get(name, {})) for name in fp.SOLVERS]


def test_solvers_need_only_measure_and_nq(nominal, exact):
    plant = CountingPlant(exact)
    targets = scenario1_targets(nominal, 15)
    schedule = fp.Schedule(first=5, first_points=2, rest=3)
    for name, cls in fp.SOLVERS.items():
        if cls.uses_exact_model:
            with pytest.raises(fp.ParameterError, match="needs a ModelPlant"):
                fp.make_solver(name, plant=plant)
            continue
        plant.calls = 0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AbstractRadiusWarning)
            solver = fp.make_solver(name, plant=plant)
            result = fp.track(nominal, plant, targets, Q0, solver, schedule)
        expected = 1 + 2 * 5 + 13 * 3  # one at q0, then one per iteration
        assert result.measurements == plant.calls == expected, name
        assert result.ok, name


@pytest.mark.parametrize("robot_name", ["paper", "panda"])
def test_every_solver_reduces_the_error_toward_a_reachable_target(robot_name, rng):
    if robot_name == "paper":
        nominal, exact = fp.paper_arm("nominal"), fp.paper_arm("exact")
        q0, gain_scale = Q0, 1.0
    else:
        nominal = exact = fp.Robot.from_example_robot_data("panda")
        # λ_a multiplies J̆ᵀJ̆ [m²]: the paper's value is for a 15 m arm; panda spans ~1 m.
        q0, gain_scale = nominal.middle_configuration(), 200.0
    plant = fp.ModelPlant(exact)
    q_goal = q0 + rng.uniform(-0.2, 0.2, nominal.nq)
    target = exact.pose12(q_goal)
    start = fp.pose.position_error(target, plant.measure(q0))
    for solver in all_solvers(plant, gain_scale):
        result = fp.solve(nominal, plant, target, q0, solver, max_iter=300)
        assert np.all(np.isfinite(result.q)), solver.name
        assert result.position_error < 0.5 * start, solver.name


def test_pinv_tracks_scenario1_with_measured_feedback(nominal, exact):
    result = fp.track(
        nominal, fp.ModelPlant(exact), scenario1_targets(nominal), Q0, fp.PseudoinverseSolver()
    )
    assert result.ok
    assert result.position_error[10:].max() < PINV_TRACKING_TOL
    # Without feedback the model error costs far more: the open-loop answer is off by ~1 m.
    open_loop = fp.track_open_loop(nominal, fp.ModelPlant(exact), scenario1_targets(nominal), Q0)
    assert open_loop.position_error[10:].min() > 100 * PINV_TRACKING_TOL


def test_broyden_tracks_scenario1(nominal, exact):
    result = fp.track(
        nominal, fp.ModelPlant(exact), scenario1_targets(nominal), Q0, fp.BroydenSolver()
    )
    assert result.position_error[10:].max() < BROYDEN_TRACKING_TOL


def test_krylov_fpi_reaches_pinv_accuracy_without_inversion(nominal, exact):
    targets = scenario1_targets(nominal)
    krylov = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.KrylovFPISolver())
    pinv = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.PseudoinverseSolver())
    assert krylov.position_error[10:].max() < 1.01 * pinv.position_error[10:].max() + 1e-9


@pytest.mark.parametrize("counter_rotation", ["joint", "task", "off"])
def test_fpi_paper_defaults_stay_finite_and_bounded(nominal, exact, counter_rotation):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        result = fp.track(
            nominal,
            fp.ModelPlant(exact),
            scenario1_targets(nominal),
            Q0,
            fp.FPISolver(counter_rotation=counter_rotation),
        )
    assert result.ok
    assert np.all(np.isfinite(result.q))
    assert result.position_error.max() < FPI_BOUND
    # The initial error relaxes (Section 4.2).
    assert result.position_error[-1] < 0.5 * result.position_error[0]
    for key in ("n_angle", "abstract_angle"):
        assert key in result.diagnostics and np.all(np.isfinite(result.diagnostics[key]))
    if counter_rotation == "off":
        assert np.all(result.diagnostics["n_angle"] == 0)
    else:
        assert result.diagnostics["n_angle"].max() > 0


def test_fpi_joint_weights_slow_the_weighted_joints(nominal, exact):
    targets = scenario1_targets(nominal, 40)
    free = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.FPISolver())
    w = np.ones(8)
    w[6:] = 0.01
    blocked = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.FPISolver(W=w))
    move_free = np.abs(free.q[:, 6:] - Q0[6:]).max()
    move_blocked = np.abs(blocked.q[:, 6:] - Q0[6:]).max()
    assert move_blocked < 0.1 * move_free


def test_fpi_warns_once_when_vectors_exceed_the_radius(nominal, exact):
    targets = scenario1_targets(nominal, 5)
    with pytest.warns(AbstractRadiusWarning) as record:
        fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.FPISolver(R_a=10.0))
    assert len([w for w in record if issubclass(w.category, AbstractRadiusWarning)]) == 1


def test_fpi_auto_radius_never_overflows(nominal, exact):
    targets = scenario1_targets(nominal, 20)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AbstractRadiusWarning)
        result = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.FPISolver(R_a="auto"))
    assert result.diagnostics["overflow"].max() == 0


def test_fpi_limiter_readings_differ(nominal, exact):
    target = exact.pose12(Q0 + 0.3)
    plant = fp.ModelPlant(exact)
    f = plant.measure(Q0)
    for limiter in ("step", "position", "off"):
        solver = fp.FPISolver(R_a="auto", lambda_a=0.5, q_pp_max=0.01, limiter=limiter)
        solver.reset(nominal, Q0)
        q1 = solver.step(nominal, Q0, f, target).q
        if limiter == "step":
            assert np.abs(q1 - Q0).max() <= 0.01 + 1e-12
        elif limiter == "position":
            assert np.abs(q1).max() <= 0.01 + 1e-12
        else:
            assert np.abs(q1 - Q0).max() > 0.01


def test_dls_adaptive_damping_grows_near_singularity(nominal):
    solver = fp.DampedLeastSquaresSolver(adaptive=True, sigma_threshold=1.0, mu_max=0.1)
    solver.reset(nominal, Q0)
    q_singular = np.zeros(8)  # q = 0: the paper arm's axes 2 and 3 are parallel
    J = nominal.jacobian12(q_singular)
    Jh, _, _ = solver._scaled_jacobian(J)
    assert solver.damping(Jh) > solver.mu


def test_svd_drops_small_singular_values(nominal, exact):
    solver = fp.TruncatedSVDSolver(threshold=1e3)
    solver.reset(nominal, Q0)
    f = exact.pose12(Q0)
    step = solver.step(nominal, Q0, f, nominal.pose12(Q0))
    assert step.info["rank"] == 0
    np.testing.assert_array_equal(step.q, Q0)


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (fp.FPISolver, {"R_a": 0.0}, "R_a"),
        (fp.FPISolver, {"R_a": "big"}, "R_a"),
        (fp.FPISolver, {"lambda_a": -1e-4}, "lambda_a"),
        (fp.FPISolver, {"F": 1.5}, r"\(0, 1\]"),
        (fp.FPISolver, {"W": [0.0, 1.0]}, r"\(0, 1\]"),
        (fp.FPISolver, {"counter_rotation": "sideways"}, "joint, task, off"),
        (fp.FPISolver, {"limiter": "clip"}, "step, position, off"),
        (fp.DampedLeastSquaresSolver, {"mu": -1.0}, "mu"),
        (fp.TruncatedSVDSolver, {"threshold": 0.0}, "threshold"),
        (fp.JacobianTransposeSolver, {"gain": np.inf}, "gain"),
        (fp.BroydenSolver, {"anchor": "model"}, "nominal, none"),
        (fp.KrylovFPISolver, {"sweeps": 0}, "sweeps"),
    ],
)
def test_out_of_range_parameters_are_rejected(cls, kwargs, match):
    with pytest.raises(fp.ParameterError, match=match):
        cls(**kwargs)


def test_w_of_the_wrong_size_is_rejected_at_reset(nominal):
    solver = fp.FPISolver(W=[1.0, 0.5, 0.5])
    with pytest.raises(fp.ParameterError, match="expected 1 or 8"):
        solver.reset(nominal, Q0)


def test_make_solver_lists_names():
    with pytest.raises(fp.ParameterError, match="fpi, fpi-krylov, pinv"):
        fp.make_solver("newton")
    assert isinstance(fp.make_solver("dls", mu=1e-3), fp.DampedLeastSquaresSolver)
    with pytest.raises(fp.ParameterError, match="bad parameters"):
        fp.make_solver("dls", R_a=3)


def test_broyden_reset_on_growth_settles_near_the_noise_floor(nominal, exact):
    from fpik_pin.experiments.scenarios import SCENARIOS

    _, qs, targets = SCENARIOS["S1"].trajectory(nominal)
    targets = targets[:300]
    plant = fp.ModelPlant(exact, 1e-3, 0.0, rng=np.random.default_rng(1))
    r = fp.track(nominal, plant, targets, qs[0], fp.BroydenSolver(reset_on_growth=2.0))
    true = fp.pose.position_error(targets, np.array([exact.pose12(q) for q in r.q]))
    # Textbook Broyden (reset_on_growth=None) drifts to metres on this run (docs/reliability.md).
    assert np.median(true[150:]) < 1e-2


def test_broyden_reset_factor_is_validated():
    with pytest.raises(fp.ParameterError, match="reset_on_growth"):
        fp.BroydenSolver(reset_on_growth=0.5)
