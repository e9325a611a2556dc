"""The sensor boundary: ModelPlant and its noise."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import fpik_pin as fp
from fpik_pin.plant import with_noise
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


@pytest.mark.parametrize(
    "kwargs",
    [
        {"noise_std_position": -1.0},
        {"noise_std_rotation": np.nan},
        # No sensor: a reading's rotation at random, or its position kilometres off; the
        # draws of 1e200 rad made NaN readings (one lane dropped them, the other stopped).
        {"noise_std_rotation": 1e200},
        {"noise_std_rotation": 3.2},
        {"noise_std_position": 1e308},
        {"noise_std_position": 1001.0},
    ],
)
def test_negative_nan_or_absurd_noise_is_rejected(exact, kwargs):
    with pytest.raises(fp.ParameterError, match="noise_std"):
        fp.ModelPlant(exact, **kwargs)


def test_bad_q_is_a_measurement_error(exact):
    with pytest.raises(fp.MeasurementError, match="expects shape"):
        fp.ModelPlant(exact).measure(np.zeros(3))


#: Readings drawn ahead in the draw-ahead tests.
DRAWN = 50


@pytest.mark.parametrize("levels", [(1e-3, 2e-3), (1e-3, 0.0), (0.0, 2e-3)])
def test_noise_drawn_ahead_is_what_measure_would_draw(exact, levels):
    """One block of normals equals with_noise's draws one reading at a time, in its order."""
    std_p, std_r = levels
    plant = fp.ModelPlant(exact, std_p, std_r, rng=np.random.default_rng(9))
    draws = plant.draw_noise(DRAWN)
    assert plant.noisy and draws.values.shape == (DRAWN, 6)
    rng = np.random.default_rng(9)
    x = exact.pose12(np.full(8, 0.2))
    for m in range(DRAWN):
        w, n = draws.values[m, :3], draws.values[m, 3:]
        expected = with_noise(x, rng, std_p, std_r)
        np.testing.assert_array_equal(x[9:] + n, expected[9:])  # the same normals, bit for bit
        rotated = x[:9].reshape(3, 3) @ pin.exp3(w) if std_r else x[:9]
        np.testing.assert_array_equal(np.ravel(rotated), expected[:9])
    # A level of 0 draws nothing: its columns stay zero.
    assert np.any(draws.values[:, :3]) == (std_r > 0)
    assert np.any(draws.values[:, 3:]) == (std_p > 0)


def test_committed_draws_leave_the_stream_where_measure_would(exact):
    q = np.full(8, 0.1)
    plant = fp.ModelPlant(exact, 1e-3, 1e-3, rng=np.random.default_rng(4))
    twin = fp.ModelPlant(exact, 1e-3, 1e-3, rng=np.random.default_rng(4))
    draws = plant.draw_noise(DRAWN)
    np.testing.assert_array_equal(plant.measure(q), twin.measure(q))  # drawing took nothing
    draws = plant.draw_noise(DRAWN)
    draws.commit(7)
    for _ in range(7):
        twin.measure(q)
    np.testing.assert_array_equal(plant.measure(q), twin.measure(q))
    with pytest.raises(fp.ParameterError, match="already committed"):
        draws.commit(1)
    with pytest.raises(fp.ParameterError, match="used must be in"):
        plant.draw_noise(3).commit(4)


def test_noise_set_after_a_noise_free_construction_needs_a_generator(nominal, exact):
    # It had none: measure raised AttributeError ('NoneType' object has no attribute 'normal').
    plant = fp.ModelPlant(exact)
    plant.noise_std_position = 1e-4
    q = np.full(8, 0.1)
    with pytest.raises(fp.ParameterError, match="without a generator: build it with rng="):
        plant.measure(q)
    with pytest.raises(fp.ParameterError, match="without a generator"):  # the compiled lane
        fp.track(nominal, plant, exact.pose12(q)[None], q)
