"""Levenberg-Marquardt's stop (calibration/identification.py): which test ended the fit.

Through fp.calibrate, CalibrationResult.save / load and ``fpik calibrate``: a fit that meets a
convergence test names it, one cut short by max_iter says so, and one whose damping gives up
while the gradient is not zero (a stall) is not called converged, warns and is reported.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.calibration import (
    CalibrationResult,
    CalibrationWarning,
    identification,
)
from fpik_pin.calibration.identification import STOPS, gradient_cosine
from tests.helpers import noisy_twin_samples, quiet_calibrate, run_cli

#: Samples per fit (ur5's 30 base parameters need >= 5 poses).
SAMPLES = 20
#: Noise std [m and rad].
SIGMA = 1e-4


@pytest.fixture(scope="module")
def ur5():
    nominal, _, q, measured = noisy_twin_samples("ur5", SAMPLES, SIGMA)
    return nominal, q, measured


@pytest.fixture
def stalled(monkeypatch):
    """Every trial step raises the cost: no damping helps, and the gradient is not zero."""
    original = identification.residuals
    monkeypatch.setattr(identification, "residuals", lambda *a: original(*a) + 1.0)


def test_a_converged_fit_names_its_convergence_test(ur5, tmp_path):
    result = quiet_calibrate(*ur5)
    assert result.converged and STOPS[result.stop][0] and result.stop != "nothing"
    assert result.summary()["stop"] == result.stop
    back = CalibrationResult.load(result.save(tmp_path / "r.json"))
    assert back.stop == result.stop and back.converged


def test_max_iter_is_named_as_the_stop(ur5):
    with pytest.warns(CalibrationWarning, match="stopped by 'iterations'"):
        result = fp.calibrate(*ur5, max_iter=1)
    assert result.stop == "iterations" and not result.converged


def test_a_damping_stall_is_not_converged_and_is_reported(ur5, stalled, tmp_path, capsys):
    with pytest.warns(CalibrationWarning, match="stopped by 'damping'.*a stall"):
        result = fp.calibrate(*ur5)
    assert result.stop == "damping" and not result.converged
    assert not result.summary()["converged"]
    _, q, X = ur5
    pairs = tmp_path / "pairs.npz"
    np.savez(pairs, q=q, measured=X)
    argv = ["calibrate", "--robot", "ur5", "--data", pairs]
    code, out, _ = run_cli([*argv, "--json"], capsys)
    summary = json.loads(out)
    assert summary["stop"] == "damping" and summary["converged"] is False
    assert any("stopped by 'damping'" in w for w in summary["warnings"])
    # A stalled fit fails the run, with the stop named, though the data identify everything.
    assert code == 1 and summary["identifiable"]
    assert "the fit did not converge (stopped by damping)" in summary["failures"]
    code, out, err = run_cli(argv, capsys)
    assert code == 1 and "NOT converged: stopped by damping" in out + err


def test_old_files_load_with_the_stop_unrecorded_and_a_contradiction_is_refused(ur5, tmp_path):
    path = quiet_calibrate(*ur5).save(tmp_path / "r.json")
    d = json.loads(path.read_text())
    del d["stop"]
    (tmp_path / "old.json").write_text(json.dumps(d))
    assert CalibrationResult.load(tmp_path / "old.json").stop == "unrecorded"
    for value, words in (("damping", "contradicts stop"), ("stuck", "stop must be one of")):
        (tmp_path / "bad.json").write_text(json.dumps({**d, "stop": value}))
        with pytest.raises(fp.ResultFileError, match=words):
            CalibrationResult.load(tmp_path / "bad.json")


def test_the_gradient_cosine_is_zero_at_a_least_squares_solution():
    rng = np.random.default_rng(3)
    J, b = rng.normal(size=(30, 5)), rng.normal(size=30)
    x, *_ = np.linalg.lstsq(J, b, rcond=None)
    assert gradient_cosine(J, J @ x - b) <= identification.GRADIENT_TOL
    assert gradient_cosine(J, -b) > identification.GRADIENT_TOL
    assert gradient_cosine(J, np.zeros(30)) == 0.0
