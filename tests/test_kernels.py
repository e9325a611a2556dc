"""The compiled FPI against its readable reference, on whole runs and adversarial steps."""

from __future__ import annotations

import itertools
import math
import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import numba
import numpy as np
import pinocchio as pin
import pytest

import fpik_pin as fp
from fpik_pin.kernels import common as kc
from fpik_pin.kernels.measure import EXP3_TAYLOR, exp3
from fpik_pin.rotations import PlaneRotation
from fpik_pin.solvers.fpi import AbstractRadiusWarning, FPIState, ReferenceFPISolver, reference_step
from tests.helpers import Q0, Sensor, scenario1_targets

#: The kernel's arithmetic differs from the reference's only in rounding.
REFERENCE_TOL = 1e-12
#: N's angle is between J̆ᵀFΔf and Δq = q_k - q_(k-1), differences of O(1) numbers that are
#: O(1e-5) apart: rounding of 1e-16 in q is 1e-11 relative in Δq, so the angle agrees to ~1e-10.
N_ANGLE_TOL = 1e-9
SCHEDULE = fp.Schedule(first=20, first_points=3, rest=5)
#: A frame pose composed from its parent joint's placement vs Pinocchio's: a few ulps, relative
#: to the arm's reach.
FRAME_TOL = 1e-15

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


def _compiled_vs_reference(robot, solver, q, f, target, state):
    """One step from the same state: (compiled q, info), (reference q, info)."""
    solver.state = state
    a = solver.step(robot, q, f, target)
    b_q, b_info, _ = reference_step(solver, robot.jacobian12(q), q, f, target, state)
    return a, (b_q, b_info)


def _assert_same_step(a, b, tol=REFERENCE_TOL):
    np.testing.assert_allclose(a.q, b[0], rtol=0, atol=tol)
    for key, value in b[1].items():
        assert a.info[key] == pytest.approx(value, rel=0, abs=tol), key


def _check_steps(nominal, exact, targets, q0, params, iterations=6):
    """Along the reference's own run, the kernel's step from the same state agrees to 1e-12."""
    plant = fp.ModelPlant(exact)
    ref, fast = ReferenceFPISolver(**params), fp.FPISolver(**params)
    ref.reset(nominal, q0)
    fast.reset(nominal, q0)
    q, f = q0.copy(), plant.measure(q0)
    rotated = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        for target in targets:
            for _ in range(iterations):
                fast.state = ref.state
                a = fast.step(nominal, q, f, target)
                b = ref.step(nominal, q, f, target)
                _assert_same_step(a, (b.q, b.info))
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
    ref = _run(ReferenceFPISolver(**params), nominal, exact, targets)
    ulp = _run(ReferenceFPISolver(**params), nominal, exact, targets, q0=np.nextafter(Q0, 1))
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


@numba.njit(cache=False)
def _kernel_plane_rotation(u, v, x):
    # The kernel's own helpers (between, rodrigues) on one workspace row: (angle, O x).
    m = u.size
    w = np.zeros((1, 7 * m))
    w[0, :m], w[0, m : 2 * m], w[0, 2 * m : 3 * m] = u, v, x
    angle = kc.between(w, 0, 0, m, m, 3 * m, 4 * m)
    if angle == 0.0:
        return 0.0, x.copy()
    kc.rodrigues(w, 0, 3 * m, 4 * m, math.sin(angle), 1.0 - math.cos(angle), 2 * m, 5 * m,
                 6 * m, m)  # fmt: skip
    return angle, w[0, 5 * m : 6 * m].copy()


#: (u, v) pairs the plane rotation finds hard: N turning by nearly π, (anti)parallel to 1e-13,
#: zero vectors, extreme scales.
ADVERSARIAL = {
    "antiparallel-1e-13": lambda u, w: (u, -2.0 * u + 1e-13 * w),
    "antiparallel-1e-9": lambda u, w: (u, -u + 1e-9 * w),
    "near-pi-1e-6": lambda u, w: (u, -3.0 * u + 1e-6 * w),
    "exactly-antiparallel": lambda u, w: (u, -u),
    "parallel-1e-13": lambda u, w: (u, 5.0 * u + 1e-13 * w),
    "zero-u": lambda u, w: (0.0 * u, w),
    "zero-v": lambda u, w: (u, 0.0 * w),
    "tiny-and-huge": lambda u, w: (1e-12 * u, 1e9 * (w - u)),
}


@pytest.mark.parametrize("case", ADVERSARIAL, ids=list(ADVERSARIAL))
@pytest.mark.parametrize("m", [8, 12])  # the joint-space and the task-space N
def test_kernel_plane_rotation_matches_the_reference_on_adversarial_inputs(case, m):
    rng = np.random.default_rng(5)
    for _ in range(20):
        u, v = ADVERSARIAL[case](rng.normal(size=m), rng.normal(size=m))
        x = rng.normal(size=m) * 10.0
        angle, Ox = _kernel_plane_rotation(u, v, x)
        ref = PlaneRotation.between(u, v)
        assert angle == pytest.approx(ref.angle, rel=0, abs=REFERENCE_TOL)
        np.testing.assert_allclose(Ox, ref.apply(x), rtol=0, atol=REFERENCE_TOL * 10.0)
        if case.startswith("near-pi") or case == "antiparallel-1e-9":
            assert angle > np.pi - 1e-5  # N really turns by nearly π here


def _adversarial_state(robot, solver, q, f, rng, *, cosine, perp):
    """A previous (q, f) whose Δq makes the given angle with u = J̆ᵀ F Δf (joint N).

    ``cosine`` -1 is antiparallel; ``perp`` is the size of Δq's part orthogonal to u,
    relative to |u|.
    """
    J = robot.jacobian12(q)
    df = rng.normal(0.0, 1e-3, 12)
    u = (J.T * solver.F) @ df
    other = rng.normal(size=u.size)
    other -= (other @ u) / (u @ u) * u
    dq = cosine * u + perp * np.linalg.norm(u) * other / np.linalg.norm(other)
    return FPIState(q - dq, f - df, 0.0)


@pytest.mark.parametrize(
    ("cosine", "perp"), [(-1.0, 1e-2), (-1.0, 1e-3), (1.0, 1e-3), (0.0, 1.0)],
    ids=["near-pi-1e-2", "near-pi-1e-3", "near-parallel", "orthogonal"],
)  # fmt: skip
def test_whole_steps_agree_when_n_turns_by_nearly_pi(nominal, rng, cosine, perp):
    """A whole step with Δq nearly antiparallel to J̆ᵀ F Δf: N turns by nearly π.

    Closer to π than ~1e-3 the plane of N is set by the rounding of u = J̆ᵀ F Δf, which the
    kernel (from the 6×n joint Jacobians) and the reference (from the 12×n pose Jacobian)
    compute in different, equally exact ways; the rotation itself is compared on identical
    inputs down to 1e-13 above.
    """
    solver = fp.FPISolver(lambda_a=0.3)
    solver.reset(nominal, Q0)
    for _ in range(5):
        q = Q0 + rng.normal(0, 0.2, 8)
        f = nominal.pose12(q + rng.normal(0, 0.05, 8))
        target = nominal.pose12(q + rng.normal(0, 0.05, 8))
        state = _adversarial_state(nominal, solver, q, f, rng, cosine=cosine, perp=perp)
        a, b = _compiled_vs_reference(nominal, solver, q, f, target, state)
        _assert_same_step(a, b)
        if cosine == -1.0:
            assert a.info["n_angle"] > np.pi - 2 * perp


@pytest.mark.parametrize("case", ["zero-df", "zero-dq", "both-zero", "first-step"])
def test_kernel_and_reference_agree_on_zero_vectors(nominal, rng, case):
    solver = fp.FPISolver(counter_rotation="joint")
    solver.reset(nominal, Q0)
    q = Q0 + rng.normal(0, 0.2, 8)
    f = nominal.pose12(q)
    target = nominal.pose12(q + rng.normal(0, 0.05, 8))
    q_prev = q if case in ("zero-dq", "both-zero") else q - rng.normal(0, 1e-3, 8)
    f_prev = f if case in ("zero-df", "both-zero") else f - rng.normal(0, 1e-3, 12)
    state = FPIState() if case == "first-step" else FPIState(q_prev, f_prev, 0.0)
    a, b = _compiled_vs_reference(nominal, solver, q, f, target, state)
    _assert_same_step(a, b)
    assert a.info["n_angle"] == 0.0 or case not in ("zero-df", "zero-dq", "both-zero")


@pytest.mark.parametrize("aortb", ["orthogonal", "listing"])
def test_kernel_and_reference_agree_past_the_abstract_radius(nominal, rng, aortb):
    """Vectors longer than R_a: the listing's abs() case, flagged as an overflow."""
    solver = fp.FPISolver(R_a=2.0, lambda_a=0.2, aortb=aortb)
    solver.reset(nominal, Q0)
    overflows = 0
    for _ in range(5):
        q = Q0 + rng.normal(0, 0.2, 8)
        f = nominal.pose12(q)
        target = nominal.pose12(q + rng.normal(0, 0.3, 8))
        state = FPIState(q - rng.normal(0, 1e-3, 8), f - rng.normal(0, 1e-3, 12), 0.0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AbstractRadiusWarning)
            a, b = _compiled_vs_reference(nominal, solver, q, f, target, state)
        _assert_same_step(a, b)
        overflows += a.info["overflow"] == 1.0
    assert overflows == 5


@pytest.mark.parametrize("counter_rotation", ["joint", "task"])
def test_generic_lane_matches_the_compiled_lane(nominal, exact, counter_rotation):
    """The same solver through solver.step (a plant that is not a ModelPlant): same numbers.

    The compiled lane composes the measured frame pose itself: the same to rounding, which
    the task-space N amplifies over a run as much as a one-ulp change of q0 does.
    """
    targets = scenario1_targets(nominal, 30)

    def run(**kwargs):
        return _run(fp.FPISolver(counter_rotation=counter_rotation), nominal, exact, targets,
                    **kwargs)  # fmt: skip

    compiled, generic = run(), run(plant=Sensor(exact))
    sensitivity = np.abs(run(q0=np.nextafter(Q0, 1)).q - compiled.q).max()
    _compare(compiled, generic, max(REFERENCE_TOL, 100 * sensitivity))


def test_a_zero_noise_model_plant_with_a_generator_takes_the_compiled_lane(nominal, exact):
    plant = fp.ModelPlant(exact, 0.0, 0.0, rng=np.random.default_rng(1))
    assert plant.kinematics_buffers() is not None
    assert not plant.noisy and plant.draw_noise(5) is None  # nothing to draw ahead
    targets = scenario1_targets(nominal, 10)
    a = _run(fp.FPISolver(), nominal, exact, targets, plant=plant)
    b = _run(fp.FPISolver(), nominal, exact, targets)
    np.testing.assert_array_equal(a.q, b.q)


@pytest.mark.parametrize("arm", ["paper", "panda"])
def test_compiled_measurements_are_the_plants(nominal, exact, arm):
    """The compiled lane's reading of the plant is ModelPlant.measure to rounding."""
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
    b = _run(ReferenceFPISolver(lambda_a=0.05), nominal, nominal, target[None, :])
    _compare(a, b, REFERENCE_TOL)


def test_compiled_track_reports_divergence_like_the_generic_lane(nominal, exact):
    targets = scenario1_targets(nominal, 5)
    params = {"R_a": 1e9, "lambda_a": 1.0, "limiter": "off"}
    q0 = np.full(8, 9999.0)
    result = _run(fp.FPISolver(**params), nominal, exact, targets, q0=q0)
    ref = _run(ReferenceFPISolver(**params), nominal, exact, targets, q0=q0)
    generic = _run(fp.FPISolver(**params), nominal, exact, targets, q0=q0, plant=Sensor(exact))
    assert result.status == ref.status == generic.status
    assert result.status.startswith("diverged at grid point")
    assert len(result.q) == len(ref.q) == len(generic.q)


#: The kernel's exp([w]x) against Pinocchio's exp3, entry by entry: the same formula, so a few
#: ulps at most (here they agree bit for bit).
EXP3_TOL = 1e-15


def test_the_noise_rotation_is_pinocchios_exp3_on_adversarial_vectors():
    rng = np.random.default_rng(12)
    d = rng.standard_normal(3)
    d /= np.linalg.norm(d)
    angles = (0.0, 1e-300, 1e-9, EXP3_TAYLOR * (1 - 1e-12), EXP3_TAYLOR * (1 + 1e-12), 1e-3,
              np.pi - 1e-9, np.pi, 4.0, 50.0)  # fmt: skip
    vectors = [t * d for t in angles] + [np.array([0.0, 0.0, -1e-7]), np.array([2.0, 0, 0])]
    vectors += list(rng.normal(0.0, 1e-4, (50, 3))) + list(rng.normal(0.0, 1.0, (50, 3)))
    for w in vectors:
        np.testing.assert_allclose(np.reshape(exp3(*w), (3, 3)), pin.exp3(w), rtol=0,
                                   atol=EXP3_TOL, err_msg=str(w))  # fmt: skip


#: The repository (where the child process finds the package).
ROOT = Path(__file__).resolve().parents[1]
_NOISE_OUT_OF_ROWS = """
import numba, numpy as np
from fpik_pin.kernels import common as kc
from fpik_pin.kernels.measure import measure

@numba.njit
def reading(tab, W, m):
    measure(tab, 0, W, 0, m)
    return W[0, 9]

# The plant's joint at the origin, an identity frame offset (at 12), draws of 4 readings.
joint_R, joint_p = np.asfortranarray(np.eye(3)), np.zeros(3)
W = np.zeros((1, 24))
W[0, 12:21] = np.eye(3).reshape(-1)
draws = np.zeros((4, 6))
draws[:, 3] = np.arange(4.0)  # reading m moves the position by m along x
tab = np.zeros((1, kc.TAB_WIDTH), dtype=np.int64)
tab[0, kc.T_PRJ] = joint_R.ctypes.data
tab[0, kc.T_PPJ] = joint_p.ctypes.data
tab[0, kc.T_POFF] = 12
tab[0, kc.T_NOISE], tab[0, kc.T_NOISE_ROWS] = draws.ctypes.data, len(draws)
print(*(reading(tab, W, m) for m in range(4)))
for m in (4, -1):
    try:
        reading(tab, W, m)
    except IndexError:
        print("IndexError")
"""


def test_a_reading_beyond_the_noise_draws_is_refused_when_numba_checks_bounds(tmp_path):
    # The normal build does not test the row (the draws are sized for every reading a run
    # takes); the audit's build (NUMBA_BOUNDSCHECK=1, a cache of its own) refuses one.
    env = {**os.environ, "NUMBA_BOUNDSCHECK": "1", "NUMBA_CACHE_DIR": str(tmp_path)}
    child = subprocess.run([sys.executable, "-c", _NOISE_OUT_OF_ROWS], capture_output=True,
                           text=True, env=env, timeout=300, cwd=ROOT)  # fmt: skip
    assert child.returncode == 0, child.stderr[-2000:]
    assert child.stdout.split() == ["0.0", "1.0", "2.0", "3.0", "IndexError", "IndexError"]


class _ShortDrawsPlant(fp.ModelPlant):
    """A model plant whose noise drawn ahead is one reading short of what it was asked."""

    def draw_noise(self, measurements):
        return super().draw_noise(measurements - 1)


def test_noise_draws_too_short_for_the_run_are_refused(nominal, exact):
    rng = np.random.default_rng(2)
    plant = _ShortDrawsPlant(exact, noise_std_position=1e-4, rng=rng)
    before = rng.bit_generator.state
    with pytest.raises(fp.ParameterError, match=r"_ShortDrawsPlant.draw_noise\(\d+\).*shape"):
        fp.track(nominal, plant, scenario1_targets(nominal, 3), Q0, fp.FPISolver())
    assert rng.bit_generator.state == before  # nothing read
