"""Calibration of arms as they come: frames on a moving joint, tool points near the last axis.

Through fp.calibrate, CalibrationResult and ``fpik calibrate``: noise-free data from a known
exact arm must give back that arm at unseen poses, whatever the arm's frame choice.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.calibration import CalibrationResult, CalibrationWarning, excitation_poses
from fpik_pin.perturb import perturbed_twin

#: Noise-free identification: the model error at unseen q [m] and [rad].
RECOVERY_TOL = 1e-12
#: Unseen test poses of each comparison.
TEST_POSES = 100
#: Perturbation seeds of the position-only recovery (each a different exact arm).
SEEDS = range(6)


def _quiet(*args, **kwargs) -> CalibrationResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        return fp.calibrate(*args, **kwargs)


def _test_q(robot: fp.Robot, seed: int = 99) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([robot.random_configuration(rng) for _ in range(TEST_POSES)])


@pytest.fixture(scope="module")
def bravo() -> fp.Robot:
    return fp.load_robot("bravo7_no_ee")  # its frame lies close to the last joint's axis


@pytest.mark.parametrize("seed", SEEDS)
def test_position_only_data_recover_an_arm_whose_tool_point_is_near_the_last_axis(bravo, seed):
    # The base-parameter selection alternated between two tool columns at the estimates; the
    # result was then the zeroed, unfitted one (12 mm off at every pose).
    exact, _ = perturbed_twin(bravo, np.random.default_rng(seed))
    q = excitation_poses(bravo, 30, rng=np.random.default_rng(1000 + seed), measure="position")
    X = np.array([exact.pose12(qk)[9:] for qk in q])
    result = _quiet(bravo, q, X)
    assert result.identifiable and result.converged
    assert result.after.summary()["position_max"] <= RECOVERY_TOL
    assert result.error_against(exact, _test_q(bravo))["position_max"] <= RECOVERY_TOL
