"""Every solver behind the common protocol, on the paper arms and on panda."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.solvers.fpi import AbstractRadiusWarning
from tests.helpers import Q0, scenario1_targets
from tests.helpers import Sensor as CountingPlant

PINV_TRACKING_TOL = 1e-4  # [m], the issue's bound
BROYDEN_TRACKING_TOL = 1e-6  # [m]
FPI_BOUND = 2.0  # [m] the FPI's error must stay below its initial error (~1.6 m) bound
#: Two lanes' solutions at a singular solution: the null direction is free [rad].
SINGULAR_LANE_TOL = 1e-4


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
    Jh = np.sqrt(solver.F)[:, None] * J * np.sqrt(solver.W)[None, :]  # the weighted Jacobian
    assert solver.damping(Jh) > solver.mu


def test_dls_error_damping_converges_near_a_singular_solution():
    # ur5's wrist 3 mrad from straight (σ_min 1.6e-3): a fixed μ = 1e-4 contracts that
    # direction by μ/(σ² + μ) ≈ 0.97 per step; a damping bounded by |ê|² vanishes with it.
    ur5 = fp.Robot.from_example_robot_data("ur5")
    q = np.array([0.3, -1.0, 1.2, -0.8, 3e-3, 0.4])
    start = q + 0.05 * np.array([1, -1, 1, 1, 1, -1])
    kw = dict(max_iter=200, tol_position=1e-9, tol_orientation=1e-9, joint_limits="ignore")
    fixed = fp.solve(
        ur5, fp.ModelPlant(ur5), ur5.pose12(q), start, fp.DampedLeastSquaresSolver(), **kw
    )
    assert not fixed.converged
    for plant in (fp.ModelPlant(ur5), CountingPlant(ur5)):  # the compiled twin, the reference
        solver = fp.DampedLeastSquaresSolver(error_damping=True)
        res = fp.solve(ur5, plant, ur5.pose12(q), start, solver, **kw)
        assert res.converged and res.iterations <= 10


@pytest.mark.parametrize(
    "q",
    [[0.3, -1.0, 1.2, -0.8, 0.0, 0.4], [0.3, -1.0, 0.0, -0.8, 0.5, 0.4]],
    ids=["wrist-straight", "elbow-straight"],
)
def test_dls_error_damping_twin_steps_at_an_exactly_singular_solution(q):
    # μ = |ê|² falls below rounding at a singular solution: the twin's Cholesky of H Hᵀ + μ I
    # failed and its step was NaN where the reference's SVD converged.
    ur5 = fp.Robot.from_example_robot_data("ur5")
    q = np.array(q)
    start = q + 1e-6 * np.linspace(1.0, -1.0, 6)
    kw = dict(max_iter=50, tol_position=1e-14, tol_orientation=1e-14, joint_limits="ignore")
    runs = [
        fp.solve(ur5, plant, ur5.pose12(q), start, fp.DampedLeastSquaresSolver(error_damping=True),
                 **kw)
        for plant in (fp.ModelPlant(ur5), CountingPlant(ur5))  # the compiled twin, the reference
    ]  # fmt: skip
    for res in runs:
        assert res.converged, res.status
    np.testing.assert_allclose(runs[0].q, runs[1].q, rtol=0, atol=SINGULAR_LANE_TOL)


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
        (fp.FPISolver, {"F": 1.5}, r"\[0, 1\]"),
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


# --------------------------------------------------------------------------- declared parameters
def declared_cases():
    """(solver name, parameter name) for every parameter every registered solver declares."""
    return [(s, p) for s, cls in fp.SOLVERS.items() for p in cls.parameters()]


def build(name, nominal, **params):
    """A registered solver by name; one that uses the exact model gets ``nominal`` as it."""
    return fp.make_solver(name, exact=nominal, **params)


def bad_values(decl):
    """Values a declaration must reject: wrong types, NaN, strings, just outside its range."""
    bad = [float("nan"), "0.5", object()]
    if not isinstance(decl, fp.solvers.Flag):
        bad += [True, np.bool_(False)]  # bools are not numbers, names or weights
    if decl.default is not None:
        bad.append(None)
    if isinstance(decl, fp.solvers.Real):
        bad += [np.inf, -np.inf, 1j, [0.5]]
        if decl.gt is not None:
            bad += [decl.gt, decl.gt - 1.0]
        if decl.ge is not None:
            bad += [np.nextafter(decl.ge, -np.inf), decl.ge - 1.0]
        if decl.lt is not None:
            bad += [decl.lt, decl.lt + 1.0]
        if decl.le is not None:
            bad += [np.nextafter(decl.le, np.inf)]
    elif isinstance(decl, fp.solvers.Integer):
        bad += [decl.ge + 0.5, decl.ge - 1, np.int64(decl.ge - 1), np.inf]
    elif isinstance(decl, fp.solvers.Flag):
        bad += [0, 1, "no", "False"]
    elif isinstance(decl, fp.solvers.Choice):
        bad += ["not-a-choice", decl.choices[0].upper(), 1, [decl.choices[0]]]
    elif isinstance(decl, fp.solvers.Weights):
        bad += [
            0.0,
            -0.5,
            1.5,
            np.inf,
            [],
            [[0.5]],
            [0.5, "a"],
            [0.5, True],
            np.array([0.5, np.nan]),
        ]
        if decl.size is not None:
            bad.append([0.5] * (decl.size - 1))
    else:  # a new kind of declaration needs its bad values here
        pytest.fail(f"no bad values known for {type(decl).__name__}")
    return bad


def other_value(decl):
    """A valid value different from the default."""
    if isinstance(decl, fp.solvers.Real):
        if decl.default is None or isinstance(decl.default, str):
            return (decl.gt if decl.gt is not None else decl.ge or 0.0) + 1.5
        for candidate in (decl.default * 1.5, decl.default * 0.5):
            try:
                return decl.validate(candidate)
            except fp.ParameterError:
                continue
        pytest.fail(f"no other value for {decl}")
    if isinstance(decl, fp.solvers.Integer):
        return decl.default + 1
    if isinstance(decl, fp.solvers.Flag):
        return not decl.default
    if isinstance(decl, fp.solvers.Choice):
        return next(c for c in reversed(decl.choices) if c != decl.default)
    if isinstance(decl, fp.solvers.Weights):
        return 0.5 if decl.size is None else list(np.linspace(0.25, 1.0, decl.size))
    pytest.fail(f"no other value known for {type(decl).__name__}")


@pytest.mark.parametrize(("solver", "param"), declared_cases())
def test_every_declared_parameter_rejects_bad_values(nominal, solver, param):
    decl = fp.SOLVERS[solver].parameters()[param]
    for value in bad_values(decl):
        with pytest.raises(fp.ParameterError, match=rf"^{param} ") as info:  # names it first
            build(solver, nominal, **{param: value})
        if isinstance(decl, fp.solvers.Choice):
            assert all(choice in str(info.value) for choice in decl.choices), str(info.value)


@pytest.mark.parametrize(("solver", "param"), declared_cases())
def test_every_declared_parameter_accepts_its_bounds_and_other_values(nominal, solver, param):
    decl = fp.SOLVERS[solver].parameters()[param]
    good = [other_value(decl)]
    if isinstance(decl, fp.solvers.Real):
        good += [b for b in (decl.ge, decl.le) if b is not None] + list(decl.words)
        good += [np.float64(good[0]), np.array(good[0])] if not isinstance(good[0], str) else []
    if isinstance(decl, fp.solvers.Integer):
        good += [decl.ge, float(decl.ge), np.int64(decl.ge)]
    if isinstance(decl, fp.solvers.Flag):
        good += [np.bool_(True), False]
    for value in good:
        solver_ = build(solver, nominal, **{param: value})
        stored = solver_.params()[param]
        if isinstance(decl, fp.solvers.Weights) and np.ndim(value) == 0:
            assert np.all(np.asarray(stored) == value)
        else:
            assert stored == (value.item() if isinstance(value, np.generic | np.ndarray) else value)


def test_fpi_defaults_are_the_papers():
    params = fp.FPISolver().params()
    assert params["R_a"] == 100.0 and params["lambda_a"] == 5e-4
    assert params["counter_rotation"] == "joint" and params["q_pp_max"] == 0.1
    assert params["F"] == [1.0] * 12 and params["W"] is None


@pytest.mark.parametrize("name", list(fp.SOLVERS))
def test_params_round_trip_rebuilds_an_equal_solver(nominal, name):
    import json

    decls = fp.SOLVERS[name].parameters()
    for solver in (
        build(name, nominal),
        build(name, nominal, **{k: other_value(d) for k, d in decls.items()}),
    ):
        params = solver.params()
        assert list(params) == list(decls)
        json.dumps(params, allow_nan=False)  # plain JSON
        rebuilt = build(name, nominal, **params)
        assert type(rebuilt) is type(solver) and rebuilt.params() == params
        solver.reset(nominal, Q0)  # W sized to the robot: still rebuilds an equal one
        assert build(name, nominal, **solver.params()).params() == solver.params()
    assert build(name, nominal).params() != solver.params()  # the other values show


@pytest.mark.parametrize("name", list(fp.SOLVERS))
def test_step_before_reset_is_a_clear_error(nominal, exact, name):
    solver = build(name, nominal)
    f, target = exact.pose12(Q0), nominal.pose12(Q0)
    with pytest.raises(fp.ParameterError, match="before reset"):
        solver.step(nominal, Q0, f, target)
    solver.reset(nominal, Q0)
    assert np.all(np.isfinite(solver.step(nominal, Q0, f, target).q))


def test_unknown_parameters_and_positional_values_are_rejected(nominal):
    with pytest.raises(fp.ParameterError, match="takes no lambda_a; its parameters: gain, rcond"):
        fp.PseudoinverseSolver(lambda_a=1.0)
    with pytest.raises(fp.ParameterError, match="does not use the exact model"):
        fp.FPISolver(nominal)
    with pytest.raises(fp.ParameterError, match="uses the exact model"):
        fp.OracleSolver()
    with pytest.raises(fp.ParameterError, match="uses the exact model"):
        fp.OracleSolver(gain=0.5)


def test_the_factory_gives_the_exact_model_only_to_solvers_that_use_it(nominal, exact):
    plant = fp.ModelPlant(exact)
    oracle = fp.make_solver("oracle", plant=plant, gain=0.5)
    assert oracle.exact is exact and oracle.gain == 0.5
    assert fp.make_solver("oracle", plant=plant, exact=nominal).exact is nominal
    fpi = fp.make_solver("fpi", plant=plant)
    assert not hasattr(fpi, "exact")
    with pytest.raises(fp.ParameterError, match="needs a ModelPlant"):
        fp.make_solver("oracle")


def test_the_issue_examples_are_rejected():
    with pytest.raises(fp.ParameterError, match="adaptive must be True or False, got 'no'"):
        fp.DampedLeastSquaresSolver(adaptive="no")
    with pytest.raises(fp.ParameterError, match="sweeps must be an integer >= 1, got nan"):
        fp.KrylovFPISolver(sweeps=float("nan"))


def test_declarations_show_in_the_signature_and_docstring():
    import inspect

    sig = inspect.signature(fp.DampedLeastSquaresSolver)
    names = ["mu", "adaptive", "sigma_threshold", "mu_max", "gain", "error_damping", "F", "W"]
    assert list(sig.parameters) == names
    assert sig.parameters["mu"].default == 1e-4
    assert next(iter(inspect.signature(fp.OracleSolver).parameters)) == "exact"
    assert "q_pp_max: bound of the tanh limiter [rad or m]" in fp.FPISolver.__doc__


def test_a_new_solver_is_one_class_with_declarations(nominal, exact):
    class HalfStep(fp.Solver):
        """Half a pseudoinverse step (a test solver)."""

        name = "half"
        fraction = fp.solvers.Real(0.5, "fraction of the step", gt=0, le=1)

        def step(self, robot, q, measured, target):
            dq = np.linalg.pinv(robot.jacobian12(q)) @ (target - measured)
            return fp.solvers.StepResult(q + self.fraction * dq)

    with pytest.raises(fp.ParameterError, match=r"fraction must be a finite number > 0 and <= 1"):
        HalfStep(fraction=2.0)
    solver = HalfStep(fraction=0.25)
    assert solver.params()["fraction"] == 0.25 and "F" in solver.params()
    result = fp.solve(nominal, fp.ModelPlant(exact), exact.pose12(Q0 + 0.05), Q0, solver)
    assert np.all(np.isfinite(result.q))


def _scaled_arm(scale):
    from tests.helpers import chain_urdf

    joints = [("revolute", [0, 0, 0.3 * scale], [0, 0, 1]),
              ("revolute", [0, 0, 0.1 * scale], [0, 1, 0]),
              ("revolute", [0.4 * scale, 0, 0], [0, 1, 0]),
              ("revolute", [0.3 * scale, 0, 0], [0, 1, 0])]  # fmt: skip
    return fp.Robot.from_urdf_string(chain_urdf(joints, tool=[0.1 * scale, 0, 0]))


#: lambda_a="auto": relative tracking errors of one arm at two sizes agree this closely.
AUTO_SIZE_TOL = 0.25


def test_fpi_auto_lambda_a_is_invariant_to_the_arm_size():
    """The same arm at 1 m and at 15 m, the same motion scaled: with lambda_a="auto" the
    relative errors agree; the paper's fixed 5e-4 tracks one size and not the other."""
    q0 = np.array([0.2, 0.4, -0.6, 0.5])
    qs = q0 + np.outer(np.linspace(0, 0.3, 150), [1.0, 0.5, -0.5, 0.3])
    F = [0.0] * 9 + [1.0] * 3  # positions only: the task scales exactly with the arm
    rel = {}
    for lam in ("auto", 5e-4):
        for scale in (1.0, 15.0):
            arm = _scaled_arm(scale)
            targets = np.array([arm.pose12(q) for q in qs])
            r = fp.track(
                arm, fp.ModelPlant(arm), targets, q0, fp.FPISolver(lambda_a=lam, F=F, R_a="auto")
            )
            rel[lam, scale] = r.position_error[10:].max() / scale
    # Measured: 1.9e-3 vs 2.2e-3 (auto), 0.20 vs 3.1e-3 (5e-4). The abstract rotation mixes q
    # with J̆ᵀ F x in one space, which no gain makes exactly scale-free: hence AUTO_SIZE_TOL.
    assert rel["auto", 1.0] == pytest.approx(rel["auto", 15.0], rel=AUTO_SIZE_TOL)
    assert max(rel[5e-4, 1.0], rel[5e-4, 15.0]) > 3 * min(rel[5e-4, 1.0], rel[5e-4, 15.0])
    assert fp.FPISolver(lambda_a="auto").params()["lambda_a"] == "auto"
    with pytest.raises(fp.ParameterError, match='"auto"'):
        fp.FPISolver(lambda_a="fast")


@pytest.mark.parametrize("name", list(fp.SOLVERS))
def test_parameters_set_after_construction_are_checked_and_used(nominal, exact, name):
    # The compiled kernels lay F (12) and W (nq) out by size and read them unchecked: an F
    # of 6 set after construction ran there on whatever followed it, a W set was ignored.
    targets = scenario1_targets(nominal, 4)
    schedule = fp.Schedule(first=4, first_points=1, rest=3)
    F, W = np.r_[np.full(9, 0.5), 1.0, 0.9, 1.0], np.linspace(0.6, 1.0, nominal.nq)

    def solver(**params):
        return fp.make_solver(name, plant=fp.ModelPlant(exact), **params)

    for plant in (fp.ModelPlant(exact), CountingPlant(exact)):  # both lanes
        bad = solver()
        for key, value, word in (("F", np.ones(6), "F has 6"), ("W", np.ones(3), "W has 3"),
                                 ("F", np.r_[np.ones(11), 2.0], "F entries")):  # fmt: skip
            setattr(bad, key, value)
            with pytest.raises(fp.ParameterError, match=word):
                fp.track(nominal, plant, targets, Q0, bad, schedule)
            bad = solver()
        late = solver()
        fp.track(nominal, plant, targets, Q0, late, schedule)  # sized W at reset
        late.F, late.W = F, W
        got = fp.track(nominal, plant, targets, Q0, late, schedule)
        fresh = fp.track(nominal, plant, targets, Q0, solver(F=F, W=W), schedule)
        np.testing.assert_array_equal(got.q, fresh.q)
        assert got.solver_params == fresh.solver_params


@pytest.mark.parametrize("name", [*fp.SOLVERS, "secant-compiled"])
def test_a_step_off_the_reset_sizes_is_refused(nominal, exact, name):
    # The compiled steps read nq joint columns and 12 pose entries unchecked: a robot of
    # another size or a short reading was read past its end.
    from fpik_pin.solvers.secant import CompiledSecantSolver

    plant = fp.ModelPlant(exact)
    solver = CompiledSecantSolver() if "-" in name else fp.make_solver(name, plant=plant)
    panda = fp.Robot.from_example_robot_data("panda")
    x = nominal.pose12(Q0)
    solver.reset(nominal, Q0)
    with pytest.raises(fp.ParameterError, match="reset for nq = 8; step got a robot with nq = 7"):
        solver.step(panda, panda.middle_configuration(), x, x)
    if isinstance(solver, (fp.FPISolver, CompiledSecantSolver)):  # numpy steps raise their own
        for args, error in (((Q0, x[9:], x), fp.PoseError), ((Q0, x, np.r_[x, 0.0]), fp.PoseError),
                            ((Q0[:7], x, x), fp.ConfigurationError)):  # fmt: skip
            with pytest.raises(error, match="shape"):
                solver.step(nominal, *args)
    assert np.all(np.isfinite(solver.step(nominal, Q0, x, x).q))  # the sizes it was reset for
