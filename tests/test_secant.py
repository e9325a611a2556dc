"""The inversion-free secant solver: no inversion, convergence, no fold jump, noise, drops."""

from __future__ import annotations

import contextlib
import json

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.batch import TrackTask
from fpik_pin.experiments.runs import arms, scenario_inputs
from fpik_pin.perturb import perturbed_twin
from fpik_pin.pose import orientation_error, position_error
from fpik_pin.solvers.secant import CompiledSecantSolver, probe_reach
from fpik_pin.tracking import fast
from tests.helpers import Sensor

#: The issue's noise-free accuracy goal [m and rad].
CONVERGED_TOL = 1e-9
#: Every numpy.linalg routine that inverts, factorizes or decomposes.
INVERTING = (
    "inv", "pinv", "solve", "lstsq", "svd", "qr", "cholesky", "eig", "eigh", "eigvals",
    "eigvalsh", "det", "slogdet", "tensorinv", "tensorsolve", "matrix_power", "svdvals",
)  # fmt: skip
#: A short stretch of the redundant singularity study that crosses a fold of pinv.
FOLD_POINTS = 110
FOLD_SCHEDULE = fp.Schedule(first=20, first_points=5, rest=3)
#: pinv jumps by more than this on that stretch [rad]; the oracle steps ~2e-4 rad.
PINV_JUMP = 0.1
#: The issue's bound on the peak step relative to the oracle's on the same path.
PEAK_RATIO = 1.5
Q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])


class _InversionCalledError(AssertionError):
    pass


@contextlib.contextmanager
def _no_inversion():
    """numpy.linalg's inverting routines raise inside the block."""
    saved = {name: getattr(np.linalg, name) for name in INVERTING if hasattr(np.linalg, name)}

    def raiser(name):
        def fail(*args, **kwargs):
            raise _InversionCalledError(f"numpy.linalg.{name} called")

        return fail

    try:
        for name in saved:
            setattr(np.linalg, name, raiser(name))
        yield
    finally:
        for name, fn in saved.items():
            setattr(np.linalg, name, fn)


def _guarded(cls, monkeypatch):
    """Makes every step and reset of ``cls`` run under :func:`_no_inversion`."""
    for method in ("step", "_reset_state"):
        original = getattr(cls, method)

        def wrapped(self, *args, _original=original, **kwargs):
            with _no_inversion():
                return _original(self, *args, **kwargs)

        monkeypatch.setattr(cls, method, wrapped)


def _s1_targets(nominal, points):
    qs = np.tile(Q0, (points, 1))
    qs[:, 0] += 1e-3 * np.arange(points)
    return np.array([nominal.pose12(q) for q in qs])


def test_the_solving_path_never_inverts(monkeypatch, nominal, exact):
    targets = _s1_targets(nominal, 30)
    schedule = fp.Schedule(first=8, first_points=3, rest=4)
    _guarded(fp.SecantSolver, monkeypatch)
    _guarded(fp.PseudoinverseSolver, monkeypatch)
    # The guard bites: an inverting solver fails under it (its numpy step: the generic lane;
    # its compiled twin solves the 6×n system without numpy.linalg).
    with pytest.raises(_InversionCalledError):
        fp.track(nominal, Sensor(exact), targets, Q0, fp.PseudoinverseSolver(), schedule)
    noisy = fp.ModelPlant(exact, 1e-5, 1e-5, rng=np.random.default_rng(3))
    for plant in (fp.ModelPlant(exact), noisy):
        solver = fp.SecantSolver.from_plant(plant)
        result = fp.track(nominal, plant, targets, Q0, solver, schedule)
        assert result.ok
        assert np.any(result.diagnostics["probe"] > 0)  # the probe path ran too
    # The noise-free run took the compiled lane (its reset and constants under the guard);
    # the kernel's machine code links no LAPACK: tests/test_kernels_secant.py reads it.
    task = TrackTask(nominal, fp.ModelPlant(exact), targets, Q0, fp.SecantSolver(), schedule)
    assert fast.fusable(task.prepared())


def test_converges_on_a_reachable_target_of_the_paper_arm(nominal, exact, rng):
    plant = fp.ModelPlant(exact)
    target = exact.pose12(Q0 + rng.uniform(-0.2, 0.2, 8))
    result = fp.solve(
        nominal, plant, target, Q0, fp.SecantSolver(), max_iter=200,
        tol_position=CONVERGED_TOL, tol_orientation=CONVERGED_TOL,
    )  # fmt: skip
    assert result.position_error < CONVERGED_TOL
    assert result.orientation_error < CONVERGED_TOL


def test_converges_on_panda_against_a_perturbed_twin(rng):
    nominal = fp.Robot.from_example_robot_data("panda")
    exact, _ = perturbed_twin(nominal, np.random.default_rng(5))
    q0 = nominal.middle_configuration()
    target = exact.pose12(q0 + rng.uniform(-0.2, 0.2, nominal.nq))
    result = fp.solve(
        nominal, fp.ModelPlant(exact), target, q0, fp.SecantSolver(), max_iter=200,
        tol_position=CONVERGED_TOL, tol_orientation=CONVERGED_TOL, joint_limits="clamp",
    )  # fmt: skip
    assert result.position_error < CONVERGED_TOL
    assert result.orientation_error < CONVERGED_TOL


def test_a_six_dof_arm_has_nothing_to_probe_and_still_converges(rng):
    nominal = fp.Robot.from_example_robot_data("ur5")
    exact, _ = perturbed_twin(nominal, np.random.default_rng(2))
    q0 = nominal.middle_configuration()
    targets = np.array([exact.pose12(q0 + 0.01 * k) for k in range(12)])
    result = fp.track(nominal, fp.ModelPlant(exact), targets, q0, fp.SecantSolver())
    assert result.ok and not result.warnings
    assert np.all(result.diagnostics["probe"] == 0)
    assert result.position_error[-1] < CONVERGED_TOL


def test_no_jump_on_a_short_path_through_a_fold_of_the_nominal_model():
    inp = scenario_inputs("singular-8dof")
    nominal, exact = arms("singular-8dof")
    targets, s = inp["targets"][:FOLD_POINTS], inp["s"][:FOLD_POINTS]

    def peak(solver_of):
        plant = fp.ModelPlant(exact)
        r = fp.track(nominal, plant, targets, inp["q0"], solver_of(plant), FOLD_SCHEDULE, s=s)
        assert r.ok
        return r, r.joint_steps[FOLD_SCHEDULE.first_points :].max()

    _, pinv = peak(lambda plant: fp.PseudoinverseSolver())
    _, oracle = peak(lambda plant: fp.make_solver("oracle", plant=plant))
    secant, mine = peak(fp.SecantSolver.from_plant)
    assert pinv > PINV_JUMP  # the fold is on this stretch
    assert mine <= PEAK_RATIO * oracle
    assert not secant.warnings
    # It probed (and the probes are not in the recorded path: the peak step says so).
    assert np.any(secant.diagnostics["probe"] > 0)
    assert secant.position_error[-1] < CONVERGED_TOL


class _DroppingNoisyPlant:
    """Noisy readings of a model; every ``every``-th reading is lost."""

    def __init__(self, robot, sigma, every, rng):
        self._plant = fp.ModelPlant(robot, sigma, sigma, rng=rng)
        self.nq = robot.nq
        self.noise_std_position = self.noise_std_rotation = sigma
        self._every, self._count = every, 0

    def measure(self, q):
        self._count += 1
        if self._count % self._every == 0:
            raise fp.MeasurementError("marker occluded")
        return self._plant.measure(q)


@pytest.mark.parametrize("sigma", [1e-6, 1e-4])
def test_stays_finite_and_near_the_noise_under_noise_and_drops(nominal, exact, sigma):
    plant = _DroppingNoisyPlant(exact, sigma, 7, np.random.default_rng(11))
    targets = _s1_targets(nominal, 60)
    W = np.ones(8)
    W[6:] = 0.1
    F = np.ones(12)
    F[:9] = 0.5
    solver = fp.SecantSolver.from_plant(plant, F=F, W=W)
    assert solver.noise_std == sigma
    result = fp.track(nominal, plant, targets, Q0, solver, fp.Schedule(20, 10, 8))
    assert result.ok and result.dropped > 0 and not result.warnings
    assert np.all(np.isfinite(result.q))
    true = np.array([exact.pose12(q) for q in result.q[10:]])
    # TRUE error (the tool, not the noisy reading) within a few σ: the goal is 2.5σ RMS.
    assert np.sqrt(np.mean(position_error(targets[10:], true) ** 2)) < 2.5 * sigma
    assert np.sqrt(np.mean(orientation_error(targets[10:], true) ** 2)) < 2.5 * sigma


@pytest.mark.parametrize("snr", [1.0, 3.0, 10.0])
def test_at_the_probe_reach_a_probe_adds_as_much_uncertainty_as_it_removes(snr):
    drift, noise = 2.5, 1e-4
    reach = probe_reach(drift, noise, snr)

    def after(s):  # G's variance after a probe and its take-back, from uncertainty s
        a = snr * np.sqrt(2.0) * noise / s  # the probe's amplitude [rad]
        return s * s / (1.0 + snr * snr) + 2.0 * (drift * a) ** 2

    assert after(reach) == pytest.approx(reach**2, rel=1e-12)
    assert after(2.0 * reach) < (2.0 * reach) ** 2
    assert after(0.5 * reach) > (0.5 * reach) ** 2


def test_under_large_noise_probing_stops_where_it_cannot_pay():
    """The fold stretch at σ = 1e-4: without the reach floor the solver probes at almost every grid
    point (each probe's own motion regrows the uncertainty it was meant to remove)."""
    inp = scenario_inputs("singular-8dof")
    nominal, exact = arms("singular-8dof")
    points = 150

    def run(**params):
        plant = fp.ModelPlant(exact, 1e-4, 1e-4, rng=np.random.default_rng(1))
        solver = CompiledSecantSolver.from_plant(plant, **params)
        targets, s = inp["targets"][:points], inp["s"][:points]
        r = fp.track(nominal, plant, targets, inp["q0"], solver, fp.PAPER_SCHEDULE, s=s)
        assert r.ok and not r.warnings
        true = np.array([exact.pose12(q) for q in r.q[10:]])
        return solver.probes, np.sqrt(np.mean(position_error(targets[10:], true) ** 2))

    # The floor alone (the uncertainty damping, on by default, also keeps the steps from
    # the motion that regrows G's uncertainty).
    unfloored, _ = run(probe_floor=0.0, uncertainty_damping=0.0)
    floored, _ = run(uncertainty_damping=0.0)
    probes, rms = run()
    assert unfloored > 0.8 * points
    assert 0 < floored < 0.1 * points
    assert 0 < probes < 0.1 * points
    assert rms < 2.5e-4  # the goal, 2.5σ


def test_the_model_jacobian_matches_finite_differences_of_the_learned_error(nominal, rng):
    """model() maps a learned error e(q) = e0 + G (q - q0) to the Jacobian of f̆(q) ⊕ e(q)."""
    solver = fp.SecantSolver()
    solver.reset(nominal, Q0)
    lin, ang = solver._filters
    e0 = np.array([0.3, -0.2, 0.25])
    G_lin, G_ang = rng.normal(size=(3, 8)), 0.1 * rng.normal(size=(3, 8))
    lin.theta[:, 0], lin.theta[:, 1:] = [0.1, 0.2, -0.3], G_lin
    ang.theta[:, 0], ang.theta[:, 1:] = e0, G_ang
    x, J12 = nominal.pose12_and_jacobian12(Q0)
    _, J6 = solver.model(x, J12)

    def real(q):
        xn = nominal.pose12(q)
        w = e0 + G_ang @ (q - Q0)
        theta = np.sqrt(w @ w)
        K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / theta
        E = np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K
        p = xn[9:] + lin.theta[:, 0] + G_lin @ (q - Q0)
        return E @ xn[:9].reshape(3, 3), p

    h = 1e-6
    R0, _ = real(Q0)
    for i in range(8):
        dq = np.zeros(8)
        dq[i] = h
        (Rp, pp), (Rm, pm) = real(Q0 + dq), real(Q0 - dq)
        S = (Rp - Rm) / (2 * h) @ R0.T
        omega = 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])
        np.testing.assert_allclose(J6[:3, i], (pp - pm) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(J6[3:, i], omega, atol=1e-7)


def test_the_nominal_part_of_the_model_is_pinocchios_frame_jacobian(nominal, rng):
    solver = fp.SecantSolver()
    q = Q0 + rng.uniform(-1, 1, 8)
    solver.reset(nominal, q)
    x, J12 = nominal.pose12_and_jacobian12(q)
    pose, J6 = solver.model(x, J12)
    np.testing.assert_allclose(J6, nominal.jacobian6(q), atol=1e-12)
    np.testing.assert_allclose(pose, x, atol=1e-15)


@pytest.mark.parametrize(
    "bad",
    [
        {"noise_std": -1.0},
        {"sweeps": 0},
        {"probe_at": 1.5},
        {"probe_min": 1e-2, "probe_max": 1e-3},
        {"prior": 0.0},
        {"discrepancy": float("nan")},
    ],
)
def test_bad_parameters_name_themselves(bad):
    with pytest.raises(fp.ParameterError, match=next(iter(bad)).split("_")[0]):
        fp.SecantSolver(**bad)


def test_the_cli_gives_the_secant_the_plants_noise_level(tmp_path, capsys):
    from tests.helpers import run_cli

    argv = ["track", "--robot", "paper", "--trajectory", "joint:2:0.1sin", "--solver", "secant",
            "--noise-position", "1e-5", "--noise-rotation", "2e-5", "--out", tmp_path / "o",
            "--json", "--no-plots", "--resolution", "0.1", "--iters-first", "5", "--iters", "3"]  # fmt: skip
    code, stdout, err = run_cli(argv, capsys)
    assert code == 0, err
    params = json.loads(stdout)["solver_params"]
    assert params["noise_std"] == 1e-5 and params["noise_std_rotation"] == 2e-5
    code, stdout, err = run_cli([*argv, "--noise-std", "3e-5"], capsys)
    assert code == 0, err
    assert json.loads(stdout)["solver_params"]["noise_std"] == 3e-5


def test_the_uncertainty_damping_shortens_the_steps_the_model_is_unsure_of(nominal, exact):
    """At reset G is at its prior: the damped first step is shorter than the undamped one (and
    in the same row space); a damped noise-free run still tracks to the goal."""
    target = exact.pose12(Q0 + 0.01)
    reading = exact.pose12(Q0)

    def first_step(damping):
        solver = fp.SecantSolver(uncertainty_damping=damping)
        solver.reset(nominal, Q0)
        return solver.step(nominal, Q0, reading, target).q - Q0

    damped, undamped = first_step(1.0), first_step(0.0)
    assert np.linalg.norm(damped) < 0.5 * np.linalg.norm(undamped)
    targets = _s1_targets(exact, 30)
    r = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.SecantSolver())
    assert r.ok and not r.warnings
    assert r.position_error[-1] < CONVERGED_TOL and r.orientation_error[-1] < CONVERGED_TOL


#: A step in 6 rows against the same step in pose12's 12 rows: rounding only [rad].
ROWS_TOL = 1e-12
#: ... after a few steps: CGLS's rounding stops (|Aᵀ r| at 1e-12 |A| |r|) may end a sweep
#: apart in the two forms, and the steps that follow carry that difference on [rad].
ROWS_RUN_TOL = 1e-8


@pytest.mark.parametrize("solver", [fp.SecantSolver, CompiledSecantSolver])
@pytest.mark.parametrize("arm", ["paper", "so100"])
def test_the_six_row_steps_are_the_twelve_row_least_squares(nominal, exact, arm, solver, rng):
    """F's nine rotation weights one number: the steps' 6-row form takes the same steps.

    One ulp off in one rotation weight sends the solver to the 12-row form; a reading that
    is not a rigid pose away from the target (a rotation error and an unreachable 6-D pose
    for so100's 5 joints) makes the rows' rest count.
    """
    if arm == "so100":
        nominal = fp.load_robot("so100")
        exact, _ = perturbed_twin(nominal, np.random.default_rng(4))
    q = nominal.middle_configuration() + 0.2
    F = np.array([0.5] * 9 + [1.0, 0.7, 0.9])  # position weights may differ
    off = F.copy()
    off[4] = np.nextafter(0.5, 1.0)
    runs = [solver(F=F, noise_std=1e-4), solver(F=off, noise_std=1e-4)]
    target = exact.pose12(q + rng.uniform(-0.3, 0.3, nominal.nq))
    for s in runs:
        s.reset(nominal, q)
    qs = [q.copy(), q.copy()]
    for k in range(8):  # the probe at iteration 1 and its take-back at 2 included
        steps = [
            s.step(nominal, qk, exact.pose12(qk), target).q for s, qk in zip(runs, qs, strict=True)
        ]
        tol = ROWS_TOL if k < 3 else ROWS_RUN_TOL
        np.testing.assert_allclose(steps[0], steps[1], rtol=0, atol=tol, err_msg=str(k))
        qs = steps
    assert runs[0].probes == runs[1].probes
    assert runs[0].probes > 0 or nominal.nq <= 6  # the paper arm's probe went through both
