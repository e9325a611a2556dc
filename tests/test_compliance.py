"""The gravity-compliance plant: a q-dependent error that no kinematic correction expresses."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.calibration import CalibrationWarning, calibrate, excitation_poses
from fpik_pin.compliance import GravityCompliancePlant
from fpik_pin.robot import generalized_gravity

#: The fixed point q_real = q - K⁻¹ g(q_real) holds to this [rad].
EQUILIBRIUM_TOL = 1e-12


@pytest.fixture(scope="module")
def panda() -> fp.Robot:
    return fp.Robot.from_example_robot_data("panda")


def test_deflection_balances_gravity_with_the_springs(panda, rng):
    k = np.linspace(1000.0, 3000.0, panda.nq)
    plant = GravityCompliancePlant(panda, k)
    for _ in range(5):
        q = panda.random_configuration(rng)
        d = plant.deflection(q)
        assert np.abs(k * d + generalized_gravity(panda, q + d)).max() / k.min() <= EQUILIBRIUM_TOL
        assert np.abs(plant.measure(q) - panda.pose12(q + d)).max() == 0.0


def test_stiffer_joints_deflect_less(panda, rng):
    q = panda.random_configuration(rng)
    soft = np.abs(GravityCompliancePlant(panda, 500.0).deflection(q)).max()
    stiff = np.abs(GravityCompliancePlant(panda, 5000.0).deflection(q)).max()
    assert 0 < stiff < soft


def test_it_is_a_plant_and_calibration_cannot_remove_its_error(panda):
    plant = GravityCompliancePlant(panda, 800.0)
    assert isinstance(plant, fp.Plant)
    q = excitation_poses(panda, 40, rng=np.random.default_rng(1))
    X = np.array([plant.measure(qk) for qk in q])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        result = calibrate(panda, q, X)
    after = result.after.summary()["position_rms"]
    before = result.before.summary()["position_rms"]
    assert after < before  # the average sag is fitted ...
    assert after > 1e-6  # ... the q-dependent rest is not: no exact recovery


def test_bad_stiffness_and_massless_arms_are_refused(panda, nominal):
    with pytest.raises(fp.ParameterError, match="stiffness"):
        GravityCompliancePlant(panda, 0.0)
    with pytest.raises(fp.ParameterError, match="stiffness"):
        GravityCompliancePlant(panda, [1.0, 2.0])
    with pytest.raises(fp.ParameterError, match="no gravity load"):
        GravityCompliancePlant(nominal, 1000.0)  # the paper's arms have no masses


def test_noise_set_after_a_noise_free_construction_is_not_ignored(panda):
    plant = GravityCompliancePlant(panda, 1000.0)
    plant.noise_std_rotation = 1e-3  # it read on without noise, without a word
    with pytest.raises(fp.ParameterError, match="without a generator: build it with rng="):
        plant.measure(panda.middle_configuration())
