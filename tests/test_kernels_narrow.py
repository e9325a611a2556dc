"""Arms with fewer than six joints: the compiled twins against the readable steps.

Their task system H (6×n) is tall, solved by :mod:`fpik_pin.kernels.narrow`'s QR (pinv,
truncated SVD, the oracle, the adaptive and error-bounded DLS); every other twin works on
any n. The same protocol as
``tests/test_kernels_solvers.py``: one step through the compiled lane (a noise-free
ModelPlant) and through the generic lane (``tests.helpers.Sensor``), from the same state.
"""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.batch import TrackTask
from fpik_pin.perturb import perturbed_twin
from fpik_pin.tracking import fast
from tests.helpers import Sensor, chain_urdf
from tests.test_kernels_solvers import SOLVERS, _assert_step

SCHEDULE = fp.Schedule(first=6, first_points=2, rest=3)
#: Whole runs: the two lanes agree to rounding, relative to the joint scale [rad].
RUN_TOL = 1e-9


def _chain(n: int, axes: np.ndarray | None = None) -> fp.Robot:
    rng = np.random.default_rng(10 + n)
    axes = rng.standard_normal((n, 3)) if axes is None else axes
    joints = [("revolute", [0.0, 0.0, 0.12], axis) for axis in axes]
    return fp.Robot.from_urdf_string(chain_urdf(joints, tool=[0.0, 0.05, 0.1], name=f"n{n}"))


@pytest.fixture(scope="module")
def arms():
    """(nominal, exact) pairs of 1 and 5 joints (so100), and of 4 with parallel axes."""
    parallel = _chain(4, np.array([[0, 0, 1.0], [0, 1.0, 0], [0, 1.0, 0], [0, 1.0, 0]]))
    out = {}
    for name, nominal in (("n1", _chain(1)), ("so100", fp.load_robot("so100")),
                          ("planar4", parallel)):  # fmt: skip
        out[name] = (nominal, perturbed_twin(nominal, np.random.default_rng(1))[0])
    return out


def _make(name, nominal, exact):
    return SOLVERS[name](exact, np.linspace(0.5, 1.0, nominal.nq))


#: The QR solve's users (and the CGLS, whose sweeps pass the rank here) on every arm; the
#: other twins, which take any n, on so100.
NARROW = ("pinv", "svd", "svd-cut", "oracle", "fpi-krylov", "dls-adaptive", "dls-error")
CASES = [(arm, name) for arm in ("n1", "planar4") for name in NARROW] + [
    ("so100", name) for name in sorted(SOLVERS)
]


@pytest.mark.parametrize(("arm", "name"), CASES)
def test_twin_steps_match_the_reference_below_six_joints(arms, arm, name):
    nominal, exact = arms[arm]
    rng = np.random.default_rng(3)
    run = TrackTask(nominal, fp.ModelPlant(exact), exact.pose12(nominal.middle_configuration())[None],
                    nominal.middle_configuration(), _make(name, nominal, exact), SCHEDULE).prepared()  # fmt: skip
    assert fast.fusable(run), name  # the compiled lane, or the comparison below is idle
    q = nominal.random_configuration(rng)
    zero = np.zeros(nominal.nq)
    cases = [
        (q, exact.pose12(q + 0.1 * rng.standard_normal(nominal.nq))),
        (q, exact.pose12(q)),  # zero error
        (zero, exact.pose12(zero + 0.01)),  # stretched out (planar4: a singular wrist)
    ]
    far = exact.pose12(q).copy()
    far[9:] += np.array([3e3, -2e3, 1e3])  # unreachable: a least-squares step [m]
    cases.append((q, far))
    for q_start, target in cases:
        _assert_step(nominal, exact, lambda ex, W, nm=nominal: _make(name, nm, ex), q_start, target)


@pytest.mark.parametrize("name", ["pinv", "svd", "svd-cut", "oracle", "dls-adaptive"])
def test_whole_runs_below_six_joints_match_the_generic_lane(arms, name):
    nominal, exact = arms["so100"]
    q0 = nominal.middle_configuration()
    rng = np.random.default_rng(4)
    path = q0 + np.linspace(0.0, 0.3, 8)[:, None] * rng.standard_normal(nominal.nq)
    targets = np.array([exact.pose12(q) for q in path])
    compiled = fp.track(nominal, fp.ModelPlant(exact), targets, q0, _make(name, nominal, exact),
                        SCHEDULE, joint_limits="ignore")  # fmt: skip
    generic = fp.track(nominal, Sensor(exact), targets, q0, _make(name, nominal, exact),
                       SCHEDULE, joint_limits="ignore")  # fmt: skip
    assert compiled.status == generic.status == "ok"
    np.testing.assert_allclose(compiled.q, generic.q, rtol=0, atol=RUN_TOL)


def test_point_ik_below_six_joints_runs_compiled_and_converges(arms):
    nominal, _ = arms["so100"]
    ik = fp.PointIK(nominal, fp.ModelPlant(nominal), tol_position=1e-9, tol_orientation=1e-9,
                    restarts=50)  # fmt: skip
    target = nominal.pose12(nominal.random_configuration(np.random.default_rng(5)))
    result, _ = ik.solve(target, nominal.middle_configuration())
    assert ik.compiled_ok and result.converged
