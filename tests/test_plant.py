"""The sensor boundary: ModelPlant and its noise."""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.pose import check_pose12, orientation_error, position_error

NOISE_SAMPLES = 400
STD_RTOL = 0.15  # sample std of NOISE_SAMPLES draws is within ~15 % of the true std


def test_noiseless_plant_is_the_model(exact, rng):
    plant = fp.ModelPlant(exact)
    q = exact.random_configuration(rng)
    np.testing.assert_array_equal(plant.measure(q), exact.pose12(q))
    assert plant.nq == 8 and plant.calls == 1
    assert isinstance(plant, fp.Plant)


def test_noise_has_the_requested_size_and_keeps_rotations_orthonormal(exact, rng):
    plant = fp.ModelPlant(exact, noise_std_position=1e-3, noise_std_rotation=2e-3, rng=rng)
    q = exact.random_configuration(rng)
    truth = exact.pose12(q)
    readings = np.array([plant.measure(q) for _ in range(NOISE_SAMPLES)])
    for x in readings:
        check_pose12(x, tol=1e-12)
    dp = readings[:, 9:] - truth[9:]
    assert np.std(dp) == pytest.approx(1e-3, rel=STD_RTOL)
    angles = orientation_error(np.tile(truth, (NOISE_SAMPLES, 1)), readings)
    # |w| of a 3-D isotropic Gaussian has RMS sqrt(3) σ.
    assert np.sqrt(np.mean(angles**2)) == pytest.approx(np.sqrt(3) * 2e-3, rel=STD_RTOL)
    assert np.mean(position_error(np.tile(truth, (NOISE_SAMPLES, 1)), readings)) > 0


def test_noise_is_reproducible_from_the_seed(exact):
    q = np.full(8, 0.1)
    a = fp.ModelPlant(exact, 1e-3, 1e-3, rng=np.random.default_rng(5)).measure(q)
    b = fp.ModelPlant(exact, 1e-3, 1e-3, rng=np.random.default_rng(5)).measure(q)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("kwargs", [{"noise_std_position": -1.0}, {"noise_std_rotation": np.nan}])
def test_negative_or_nan_noise_is_rejected(exact, kwargs):
    with pytest.raises(fp.ParameterError, match="noise_std"):
        fp.ModelPlant(exact, **kwargs)


def test_bad_q_is_a_measurement_error(exact):
    with pytest.raises(fp.MeasurementError, match="expects shape"):
        fp.ModelPlant(exact).measure(np.zeros(3))
