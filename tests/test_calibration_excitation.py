"""Optimal excitation designs: the continuous refinement's gradient and its local optimum."""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.calibration import excitation_poses
from fpik_pin.calibration.excitation import _Criterion, _limits, _log_loss, _Model
from fpik_pin.calibration.identification import Samples, regressor
from fpik_pin.calibration.parameters import Parameterization

#: The criteria's q-gradient (forward differences of the regressor, step 1e-6) against
#: central differences of the criterion, relative to its largest entry.
GRADIENT_REL_TOL = 1e-4
#: A design that is a local optimum in q: its projected log-det gradient is at most this
#: fraction of a random design's (the pool-confined designs before the refinement: ~0.06).
STATIONARY_RATIO = 1e-3
#: Central-difference step [rad].
FD_STEP = 1e-5


@pytest.fixture(scope="module")
def ur5() -> fp.Robot:
    return fp.Robot.from_example_robot_data("ur5")


def _random(robot, n, seed):
    rng = np.random.default_rng(seed)
    return np.array([robot.random_configuration(rng) for _ in range(n)])


@pytest.mark.parametrize("method", ["d-optimal", "i-optimal"])
@pytest.mark.parametrize("measure", ["pose", "position"])
def test_criterion_gradient_matches_finite_differences(ur5, method, measure):
    model = _Model(ur5, measure, "placements,tool", 1e-4, 2e-4)
    model.blocks(_random(ur5, 100, 1))  # the structural base set
    D = model.blocks(_random(ur5, 200, 2), rows="position")
    crit = _Criterion(method, np.einsum("nij,nik->jk", D, D) / len(D), 1e-12)
    q = _random(ur5, 10, 3)
    _, g = _log_loss(model, q, crit, gradient=True)
    fd = np.zeros_like(q)
    for k in range(len(q)):
        for j in range(ur5.nq):
            step = np.zeros_like(q)
            step[k, j] = FD_STEP
            plus, _ = _log_loss(model, q + step, crit, gradient=False)
            minus, _ = _log_loss(model, q - step, crit, gradient=False)
            fd[k, j] = (plus - minus) / (2 * FD_STEP)
    assert np.abs(g - fd).max() <= GRADIENT_REL_TOL * np.abs(fd).max()


def test_d_optimal_poses_are_a_local_optimum_within_the_limits(ur5):
    param = Parameterization(ur5)
    lo, hi = _limits(ur5)

    def logdet(q):
        n = len(q)
        data = Samples(q, np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), "pose", 1.0, 1.0)
        J = regressor(param, np.zeros(len(param)), data).reshape(-1, len(param))
        return np.sum(np.log(np.linalg.svd(J, compute_uv=False)[: 4 * ur5.nq + 6]))

    def projected_gradient(q):
        g = np.zeros_like(q)
        for k in range(len(q)):
            for j in range(ur5.nq):
                step = np.zeros_like(q)
                step[k, j] = FD_STEP
                g[k, j] = (logdet(q + step) - logdet(q - step)) / (2 * FD_STEP)
        g[(q <= lo + FD_STEP) & (g < 0)] = 0.0  # at a limit, only moves inward count
        g[(q >= hi - FD_STEP) & (g > 0)] = 0.0
        return np.abs(g).max()

    design = excitation_poses(ur5, 8, "d-optimal", rng=np.random.default_rng(15), candidates=300)
    assert np.all(design >= lo) and np.all(design <= hi)
    random = excitation_poses(ur5, 8, rng=np.random.default_rng(16))
    assert projected_gradient(design) <= STATIONARY_RATIO * projected_gradient(random)
