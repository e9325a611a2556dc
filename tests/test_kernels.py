"""The FPI kernel against a straightforward reference, numba against numpy, determinism."""

from __future__ import annotations

import itertools
import math
import pickle
import warnings

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin import _kernels
from fpik_pin.rotations import PlaneRotation, abstract_rotation
from fpik_pin.solvers.base import Solver, StepResult
from fpik_pin.solvers.fpi import AbstractRadiusWarning
from tests.test_solvers import Q0, scenario1_targets

#: The kernel's arithmetic differs from the reference's only in rounding.
REFERENCE_TOL = 1e-12
#: N's angle is between J̆ᵀFΔf and Δq = q_k - q_(k-1), differences of O(1) numbers that are
#: O(1e-5) apart: rounding of 1e-16 in q is 1e-11 relative in Δq, so the angle agrees to ~1e-10.
N_ANGLE_TOL = 1e-9
SCHEDULE = fp.Schedule(first=20, first_points=3, rest=5)
#: A frame pose composed from its parent joint's placement vs Pinocchio's: a few ulps, relative
#: to the arm's reach.
FRAME_TOL = 1e-15


class ReferenceFPI(Solver):
    """The FPI step written out plainly: the pose Jacobian J12, n×n-free rotations."""

    name = "fpi-reference"

    def __init__(
        self,
        R_a=100.0,
        lambda_a=5e-4,
        counter_rotation="joint",
        q_pp_max=0.1,
        limiter="step",
        eps_a=1e-12,
        aortb="orthogonal",
        F=None,
        W=None,
    ):
        super().__init__(F=F, W=W)
        self.R_a, self.lambda_a, self.cr = R_a, lambda_a, counter_rotation
        self.q_pp_max, self.limiter, self.eps_a, self.aortb = q_pp_max, limiter, eps_a, aortb

    def _reset_state(self, robot, q0):
        self.q_prev = self.f_prev = None
        self.norm_seen = 0.0

    def step(self, robot, q, measured, target):
        J = robot.jacobian12(q)
        N = None
        if self.cr != "off" and self.q_prev is not None:
            dq, df = q - self.q_prev, measured - self.f_prev
            if self.cr == "joint":
                N = PlaneRotation.between((J.T * self.F) @ df, dq)
            else:
                N = PlaneRotation.between(df, J @ dq)

        def project(pose):
            if N is not None and self.cr == "task":
                pose = N.apply(pose)
            v = (J.T * self.F) @ pose
            if N is not None and self.cr == "joint":
                v = N.apply(v)
            return self.W * v

        realized, desired = project(measured), project(target)
        if self.R_a == "auto":
            largest = max(math.sqrt(v @ v) for v in (realized, desired, q))
            self.norm_seen = max(self.norm_seen, largest)
            R = max(100.0, 2.0 * self.norm_seen)
        else:
            R = self.R_a
        res = abstract_rotation(
            realized, q, desired, R, self.lambda_a, self.eps_a, aortb=self.aortb
        )
        m = self.q_pp_max
        if self.limiter == "step":
            q_new = q + m * np.tanh((res.deformed - q) / m)
        elif self.limiter == "position":
            q_new = m * np.tanh(res.deformed / m)
        else:
            q_new = res.deformed
        self.q_prev, self.f_prev = q.copy(), measured.copy()
        info = {
            "n_angle": 0.0 if N is None else N.angle,
            "abstract_angle": res.angle,
            "radius": R,
            "overflow": float(res.overflow),
        }
        return StepResult(q_new, info)


CASES = [
    {"counter_rotation": cr, "limiter": lim, "aortb": ab, "R_a": ra}
    for cr, lim, ab, ra in itertools.product(
        ("joint", "task", "off"),
        ("step", "position", "off"),
        ("orthogonal", "listing"),
        (100.0, "auto"),
    )
]


def _run(solver, nominal, exact, targets, q0=Q0, plant=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        return fp.track(nominal, plant or fp.ModelPlant(exact), targets, q0, solver, SCHEDULE)


def _compare(a, b, tol):
    assert a.status == b.status
    assert a.measurements == b.measurements
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=tol)
    # f(q) amplifies q's rounding by the arm's reach (the paper arm: ~13 m).
    reach = max(1.0, np.abs(b.measured[:, 9:]).max())
    np.testing.assert_allclose(a.measured, b.measured, rtol=0, atol=tol * reach)
    for key in ("abstract_angle", "radius", "overflow", "step_norm", "grid_index"):
        np.testing.assert_allclose(a.diagnostics[key], b.diagnostics[key], rtol=0, atol=tol)
    np.testing.assert_allclose(
        a.diagnostics["n_angle"], b.diagnostics["n_angle"], rtol=0, atol=N_ANGLE_TOL
    )


def _ids(p):
    return "-".join(map(str, p.values()))


def _check_steps(nominal, exact, targets, q0, params, iterations=6):
    """Along the reference's own run, the kernel's step from the same state agrees to 1e-12."""
    n = nominal.nq
    plant = fp.ModelPlant(exact)
    ref, fast = ReferenceFPI(**params), fp.FPISolver(**params)
    ref.reset(nominal, q0)
    fast.reset(nominal, q0)
    q, f = q0.copy(), plant.measure(q0)
    rotated = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        for target in targets:
            for _ in range(iterations):
                if ref.q_prev is not None:  # the kernel's state := the reference's
                    fast._st[0], fast._st[1] = 1.0, ref.norm_seen
                    fast._st[2 : 2 + n], fast._st[2 + n : 14 + n] = ref.q_prev, ref.f_prev
                a = fast.step(nominal, q, f, target)
                b = ref.step(nominal, q, f, target)
                np.testing.assert_allclose(a.q, b.q, rtol=0, atol=REFERENCE_TOL)
                for key, value in b.info.items():
                    assert a.info[key] == pytest.approx(value, rel=0, abs=REFERENCE_TOL), key
                rotated += a.info["n_angle"] > 0
                q, f = b.q, plant.measure(b.q)
    assert rotated > 0 or params.get("counter_rotation") == "off"


@pytest.mark.parametrize("params", CASES, ids=_ids)
def test_every_fpi_step_matches_the_reference_step(nominal, exact, params):
    _check_steps(nominal, exact, scenario1_targets(nominal, 12), Q0, params)


@pytest.mark.parametrize("params", CASES, ids=_ids)
def test_fpi_runs_match_the_reference_runs(nominal, exact, params):
    """Whole runs agree to 1e-12 wherever the method itself is that well conditioned.

    N is built from differences of consecutive iterates, and with the "position" limiter the
    iteration is chaotic: there the reference run differs from itself by up to 0.1 rad when q0
    moves by one ulp, and only the per-step test above can hold to 1e-12.
    """
    targets = scenario1_targets(nominal, 40)
    ref = _run(ReferenceFPI(**params), nominal, exact, targets)
    ulp = _run(ReferenceFPI(**params), nominal, exact, targets, q0=np.nextafter(Q0, 1))
    fast = _run(fp.FPISolver(**params), nominal, exact, targets)
    sensitivity = np.abs(ref.q - ulp.q).max()
    gap = np.abs(fast.q - ref.q).max()
    assert fast.status == ref.status and fast.measurements == ref.measurements
    if sensitivity < 1e-13:
        _compare(fast, ref, REFERENCE_TOL)
    else:
        assert gap <= max(REFERENCE_TOL, 100 * sensitivity)


@pytest.mark.parametrize("counter_rotation", ["joint", "task"])
def test_fpi_steps_match_the_reference_on_panda_with_weights(counter_rotation):
    panda = fp.Robot.from_example_robot_data("panda")
    q0 = panda.middle_configuration()
    q_goal = q0 + np.linspace(-0.3, 0.3, panda.nq)
    targets = np.array([panda.pose12(q0 + t * (q_goal - q0)) for t in np.linspace(0, 1, 8)])
    params = {
        "lambda_a": 0.1,
        "F": np.linspace(0.5, 1.0, 12),
        "W": np.linspace(0.2, 1.0, 7),
        "counter_rotation": counter_rotation,
        "R_a": "auto",
    }
    _check_steps(panda, panda, targets, q0, params)


def test_generic_step_matches_the_fused_loop(nominal, exact):
    """A plant that is not a ModelPlant goes through solver.step: the same numbers."""

    class Sensor:
        def __init__(self, robot):
            self.robot, self.nq = robot, robot.nq

        def measure(self, q):
            return self.robot.pose12(q)

    targets = scenario1_targets(nominal, 30)
    for cr in ("joint", "task"):
        fused = _run(fp.FPISolver(counter_rotation=cr), nominal, exact, targets)
        generic = _run(
            fp.FPISolver(counter_rotation=cr), nominal, exact, targets, plant=Sensor(exact)
        )
        # The fused loop composes the measured frame pose itself: the same to rounding.
        _compare(fused, generic, REFERENCE_TOL)


@pytest.mark.parametrize("arm", ["paper", "panda"])
def test_fused_measurements_are_the_plants(nominal, exact, arm):
    """The fused loop's reading of the plant is ModelPlant.measure to rounding."""
    if arm == "panda":  # a frame offset with a rotation, not only a translation
        nominal = exact = fp.Robot.from_example_robot_data("panda")
        q0 = nominal.middle_configuration()
        targets = np.array([nominal.pose12(q0 + 0.01 * t) for t in range(5)])
    else:
        q0, targets = Q0, scenario1_targets(nominal, 20)
    result = _run(fp.FPISolver(lambda_a=0.1), nominal, exact, targets, q0=q0)
    plant = fp.ModelPlant(exact)
    measured = np.array([plant.measure(q) for q in result.q])
    reach = np.abs(measured[:, 9:]).max()
    np.testing.assert_allclose(result.measured, measured, rtol=0, atol=FRAME_TOL * reach)


#: The well-conditioned settings: N in joint space or off, the step limiter or none. (The task
#: counter-rotation and the position limiter are chaotic over whole runs; every single step of
#: theirs is checked by the tests above.)
WELL_CONDITIONED = [
    p for p in CASES if p["counter_rotation"] != "task" and p["limiter"] != "position"
]


@pytest.mark.skipif(_kernels.fused_step is None, reason="numba is not installed")
@pytest.mark.parametrize("params", WELL_CONDITIONED[::2], ids=_ids)
def test_fused_loop_without_numba_matches_the_compiled_one(nominal, exact, params, monkeypatch):
    targets = scenario1_targets(nominal, 30)
    compiled = _run(fp.FPISolver(**params), nominal, exact, targets)
    ulp = _run(fp.FPISolver(**params), nominal, exact, targets, q0=np.nextafter(Q0, 1))
    assert np.abs(compiled.q - ulp.q).max() < 1e-11  # these settings are well conditioned
    monkeypatch.setattr(_kernels, "fused_step", None)
    monkeypatch.setattr(_kernels, "fused_record", None)
    plain = _run(fp.FPISolver(**params), nominal, exact, targets)
    _compare(plain, compiled, REFERENCE_TOL)


def test_runs_are_bit_identical_and_survive_pickling(nominal, exact):
    targets = scenario1_targets(nominal, 30)
    first = _run(fp.FPISolver(R_a="auto"), nominal, exact, targets)
    again = _run(fp.FPISolver(R_a="auto"), nominal, exact, targets)
    nominal2, exact2 = pickle.loads(pickle.dumps((nominal, exact)))
    pickled = _run(fp.FPISolver(R_a="auto"), nominal2, exact2, targets)
    for other in (again, pickled):
        np.testing.assert_array_equal(first.q, other.q)
        np.testing.assert_array_equal(first.measured, other.measured)


def test_plant_sharing_the_nominal_robot(nominal):
    """Point IK measures with the nominal robot itself: the plant keeps its own data."""
    target = nominal.pose12(Q0 + 0.05)
    a = _run(fp.FPISolver(lambda_a=0.05), nominal, nominal, target[None, :])
    b = _run(ReferenceFPI(lambda_a=0.05), nominal, nominal, target[None, :])
    _compare(a, b, REFERENCE_TOL)


def _random_inputs(rng, n, robot):
    q = rng.uniform(-1, 1, n)
    J, Rj, pj, offset = (np.array(a, copy=True) for a in robot._world_jacobians(q))
    f = robot.pose12(q + rng.normal(0, 0.1, n))
    t = robot.pose12(q + rng.normal(0, 0.1, n))
    return q, f, t, J, Rj, pj, offset


@pytest.mark.skipif(_kernels.fpi_step_numba is None, reason="numba is not installed")
@pytest.mark.parametrize("params", CASES[::3], ids=lambda p: "-".join(map(str, p.values())))
def test_numba_and_numpy_kernels_agree(nominal, rng, params):
    n = nominal.nq
    par = _kernels.pack_params(
        counter_rotation=params["counter_rotation"],
        limiter=params["limiter"],
        aortb=params["aortb"],
        R_a=None if params["R_a"] == "auto" else params["R_a"],
        lambda_a=0.3,
        eps_a=1e-12,
        q_pp_max=0.1,
        diverged_q=1e4,
        F=np.linspace(0.3, 1, 12),
        W=np.linspace(0.5, 1, n),
    )
    states = [np.zeros(_kernels.state_size(n)) for _ in range(2)]
    for it in range(6):
        args = _random_inputs(rng, n, nominal)
        outs = []
        for kernel, st in zip(
            (_kernels.fpi_step_numba, _kernels.fpi_step_numpy), states, strict=True
        ):
            qn, diag = np.empty(n), np.zeros(5)
            code = kernel(*args, par, st, qn, diag)
            outs.append((code, qn, diag, st[: 14 + n].copy()))
        (c1, q1, d1, s1), (c2, q2, d2, s2) = outs
        assert c1 == c2 == _kernels.OK
        np.testing.assert_allclose(q1, q2, rtol=0, atol=REFERENCE_TOL)
        np.testing.assert_allclose(d1, d2, rtol=0, atol=REFERENCE_TOL)
        np.testing.assert_allclose(s1, s2, rtol=0, atol=REFERENCE_TOL)
        if it and params["counter_rotation"] != "off":
            assert d1[0] > 0


@pytest.mark.parametrize("clamped", [False, True])
def test_kernel_reports_non_finite_and_diverged_steps(nominal, rng, clamped):
    """Also with clamping into [-1, 1]: the checks judge the proposal, before the clamp."""
    n = nominal.nq
    limits = (np.full(n, -1.0), np.full(n, 1.0)) if clamped else None
    cases = ((np.nan, _kernels.NON_FINITE), (np.inf, _kernels.NON_FINITE), (1e5, _kernels.DIVERGED))
    for kernel in filter(None, (_kernels.fpi_step_numba, _kernels.fpi_step_numpy)):
        for q_scale, expected in cases:
            par = _kernels.pack_params(
                counter_rotation="off",
                limiter="off",
                aortb="orthogonal",
                R_a=1e6,
                lambda_a=5e-4,
                eps_a=1e-12,
                q_pp_max=0.1,
                diverged_q=1e4,
                F=np.ones(12),
                W=np.ones(n),
            )
            args = list(_random_inputs(rng, n, nominal))
            args[0] = np.full(n, q_scale)
            qn = np.empty(n)
            st = np.zeros(_kernels.state_size(n))
            with warnings.catch_warnings():  # numpy says "invalid value" on inf inputs
                warnings.simplefilter("ignore", RuntimeWarning)
                code = kernel(*args, par, st, qn, np.zeros(5), limits=limits)
            assert code == expected, (kernel, q_scale)
            if clamped and expected == _kernels.DIVERGED:
                np.testing.assert_array_equal(qn, limits[1])  # clamped, yet reported


def test_fused_track_reports_divergence_like_the_generic_loop(nominal, exact):
    targets = scenario1_targets(nominal, 5)
    solver = fp.FPISolver(R_a=1e9, lambda_a=1.0, limiter="off")
    result = _run(solver, nominal, exact, targets, q0=np.full(8, 9999.0))
    ref = _run(
        ReferenceFPI(R_a=1e9, lambda_a=1.0, limiter="off"),
        nominal,
        exact,
        targets,
        q0=np.full(8, 9999.0),
    )
    assert result.status == ref.status
    assert len(result.q) == len(ref.q)
