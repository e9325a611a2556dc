"""The calibration experiment's building blocks (the study and the benchmark use them)."""

from __future__ import annotations

import warnings

import numpy as np

import fpik_pin as fp
from fpik_pin.calibration import CalibrationWarning, calibrate_results
from fpik_pin.experiments import calibration_runs as runs
from fpik_pin.experiments.scenarios import Q_INI, scenario


def test_a_recorded_run_keeps_every_iteration_and_calibrates(nominal, exact):
    s, _, targets = scenario("S1").trajectory(nominal, quick=True)
    result = runs.track_with(
        nominal, fp.ModelPlant(exact), targets, Q_INI, "pinv", s=s, record=True
    )
    assert len(result.iteration_q) == len(result.iteration_measured) == result.measurements
    assert np.array_equal(result.iteration_measured[-1], result.measured[-1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        cal = calibrate_results(nominal, [result], iterations=True, max_iter=15)
    assert any("poorly conditioned" in w for w in cal.warnings)  # S1 moves mostly q1
    assert len(cal.train_index) == result.measurements
    before, after = cal.before.summary(), cal.after.summary()
    assert after["position_rms"] < 1e-4 * before["position_rms"]


def test_simulated_calibration_reports_errors_in_sigma(nominal, exact):
    row = runs.simulated_calibration(nominal, exact, n=25, sigma=1e-4, seed=3)
    assert row["position_rms_sigma"] == row["position_rms"] / 1e-4
    assert row["rank"] == row["structural_rank"] == 38
    assert 0 < row["position_rms"] < 1e-3
    assert runs.worst([row, {**row, "position_rms": 1.0}], "position_rms", n=25) == 1.0
