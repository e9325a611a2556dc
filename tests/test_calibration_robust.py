"""calibrate(loss=...): robust losses against outliers (calibration/robust.py).

Through fp.calibrate, calibrate_results, CalibrationResult.save / load and ``fpik calibrate
--loss``: outliers that pull the plain fit leave the robust fits as accurate as a fit without
them, clean data give the plain fit's model, the weights, stds, outlier flags, misfit warning
and hold-out keep their meaning, and a loss the package does not know is refused.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.calibration import LOSSES, CalibrationResult, CalibrationWarning, excitation_poses
from fpik_pin.calibration.identification import Samples, levenberg_marquardt
from fpik_pin.calibration.parameters import Parameterization
from fpik_pin.calibration.robust import DOWN_WEIGHT, rho, weight
from fpik_pin.exceptions import ParameterError, ResultFileError
from fpik_pin.experiments.calibration_outliers import add_outliers
from tests.helpers import assert_bad_input, noisy_twin_samples, quiet_calibrate, run_cli

#: Samples, noise std [m and rad] (the issue's example: 40 samples at 1e-4).
SAMPLES, SIGMA = 40, 1e-4
ROBUST = tuple(loss for loss in LOSSES if loss != "linear")
#: A robust fit on data with outliers may be this much less accurate than the plain fit on
#: the same data without them (measured here: 0.98-1.39 with 10 % at 1 cm, soft_l1 the
#: worst; cauchy and trim 0.98-1.0 with 20 % at 10 cm, where huber and soft_l1 reach 1.9).
ACCURACY_SLACK = 1.5
#: The plain fit's error with those outliers is at least this many times the clean fit's
#: (measured: 13 with positions, 56 with poses): the outliers matter here.
PULL = 5.0
#: Noise-free data: every loss gives the plain fit's model to this [m] (measured 3e-14).
NOISE_FREE_TOL = 1e-10
#: Outlier-free noisy data: huber and trim weigh every sample 1 (the plain fit, bit for bit);
#: soft_l1 and cauchy weigh them a little below 1: their models differ by up to this many σ
#: (measured here: 0.08 σ and 0.17 σ; the benchmark's worst over 5 arms, 0.64 σ, leaves the
#: RMS error at 0.767 σ against the plain fit's 0.745 σ).
CLEAN_TOL_SIGMAS = 0.5
#: Robust stds on data with outliers against the plain stds without them (ratio, both ways;
#: measured: trim 1.0, cauchy 0.94-0.95).
STD_RATIO = 1.3
#: A central finite difference of ρ against the weight ρ'.
FD_STEP, FD_TOL = 1e-6, 1e-7
#: Test poses for the model error.
TEST_POSES = 200
#: The last joint's angle in every sample but one [rad], and that one's index.
WRIST, LONE = 0.3, 7


@pytest.fixture(scope="module")
def ur5():
    nominal, exact, q, clean = noisy_twin_samples("ur5", SAMPLES, SIGMA)
    dirty, bad = add_outliers(clean, 0.1, 0.01, np.random.default_rng(3))
    q_test = excitation_poses(nominal, TEST_POSES, rng=np.random.default_rng(4))
    truth = np.array([exact.pose12(qk) for qk in q_test])
    return nominal, exact, q, clean, dirty, bad, q_test, truth


def _error(result: CalibrationResult, q_test, truth) -> float:
    p = result.predict(q_test)[:, 9:]
    return float(np.sqrt(np.mean(np.sum((p - truth[:, 9:]) ** 2, axis=1))))


@pytest.mark.parametrize("loss", ROBUST)
@pytest.mark.parametrize("measure", ["pose", "position"])
def test_outliers_that_pull_the_plain_fit_leave_a_robust_one_accurate(ur5, loss, measure):
    nominal, _, q, clean, dirty, bad, q_test, truth = ur5
    cols = slice(None) if measure == "pose" else slice(9, None)
    keep = np.setdiff1d(np.arange(SAMPLES), bad)
    without = _error(quiet_calibrate(nominal, q[keep], clean[keep][:, cols]), q_test, truth)
    plain = _error(quiet_calibrate(nominal, q, dirty[:, cols]), q_test, truth)
    result = quiet_calibrate(nominal, q, dirty[:, cols], loss=loss)
    assert plain > PULL * without
    assert _error(result, q_test, truth) <= ACCURACY_SLACK * without
    assert result.loss == loss and result.weights.shape == (SAMPLES,)
    assert np.all(result.weights[bad] < DOWN_WEIGHT) and np.all(result.outliers[bad])
    assert result.summary()["down_weighted"] == len(bad)


def test_gross_outliers_in_a_fifth_of_the_samples_do_not_move_cauchy_or_trim(ur5):
    nominal, _, q, clean, _, _, q_test, truth = ur5
    dirty, bad = add_outliers(clean, 0.2, 0.1, np.random.default_rng(5))
    keep = np.setdiff1d(np.arange(SAMPLES), bad)
    without = _error(quiet_calibrate(nominal, q[keep], clean[keep][:, 9:]), q_test, truth)
    for loss in ("cauchy", "trim"):
        result = quiet_calibrate(nominal, q, dirty[:, 9:], loss=loss)
        assert _error(result, q_test, truth) <= ACCURACY_SLACK * without, loss
    trimmed = quiet_calibrate(nominal, q, dirty[:, 9:], loss="trim")
    assert np.array_equal(np.flatnonzero(trimmed.weights == 0), bad)


@pytest.mark.parametrize("loss", ROBUST)
def test_noise_free_data_give_the_plain_model(ur5, loss):
    nominal, exact, q, *_, q_test, _ = ur5
    X = np.array([exact.pose12(qk) for qk in q])
    plain, robust = quiet_calibrate(nominal, q, X), quiet_calibrate(nominal, q, X, loss=loss)
    gap = np.abs(plain.predict(q_test)[:, 9:] - robust.predict(q_test)[:, 9:]).max()
    assert gap <= NOISE_FREE_TOL


@pytest.mark.parametrize("loss", ROBUST)
def test_outlier_free_noisy_data_give_the_plain_model(ur5, loss):
    nominal, _, q, clean, *_, q_test, _ = ur5
    plain, robust = (
        quiet_calibrate(nominal, q, clean),
        quiet_calibrate(nominal, q, clean, loss=loss),
    )
    a, b = plain.predict(q_test)[:, 9:], robust.predict(q_test)[:, 9:]
    if loss in ("huber", "trim"):  # nothing beyond the bound: every weight stays 1
        assert np.array_equal(a, b) and np.all(robust.weights == 1.0)
    assert np.linalg.norm(a - b, axis=1).max() <= CLEAN_TOL_SIGMAS * SIGMA
    assert np.all(robust.weights >= DOWN_WEIGHT) and not robust.outliers.any()


@pytest.mark.parametrize("loss", ["cauchy", "trim"])
def test_robust_stds_are_those_of_the_fit_without_the_outliers(ur5, loss):
    nominal, _, q, clean, dirty, bad, *_ = ur5
    keep = np.setdiff1d(np.arange(SAMPLES), bad)
    reference = quiet_calibrate(nominal, q[keep], clean[keep])
    plain = quiet_calibrate(nominal, q, dirty)
    robust = quiet_calibrate(nominal, q, dirty, loss=loss)
    ref = np.array([p.std for p in reference.parameters if p.identified])
    std = np.array([p.std for p in robust.parameters if p.identified])
    assert np.all(std <= STD_RATIO * ref) and np.all(ref <= STD_RATIO * std)
    assert robust.residual_scale <= STD_RATIO * reference.residual_scale
    assert plain.residual_scale > 3 * reference.residual_scale  # the plain scale took them in


def test_noise_larger_than_stated_is_still_named_and_not_down_weighted_wholesale(ur5):
    nominal, exact, q, *_ = ur5
    plant = fp.ModelPlant(exact, 10 * SIGMA, 10 * SIGMA, rng=np.random.default_rng(6))
    X = np.array([plant.measure(qk) for qk in q])
    with pytest.warns(CalibrationWarning, match="noise is larger than stated"):
        result = fp.calibrate(nominal, q, X, loss="cauchy")
    assert np.count_nonzero(result.weights < DOWN_WEIGHT) <= 1


def test_the_holdout_validates_a_robust_fit_on_unseen_samples(ur5):
    nominal, _, q, _, dirty, bad, *_ = ur5
    result = quiet_calibrate(
        nominal, q, dirty, loss="trim", holdout=0.25, rng=np.random.default_rng(7)
    )
    assert result.weights.shape == result.train_index.shape
    held_bad = np.isin(result.holdout_index, bad)
    assert held_bad.any()  # the case: outliers among the held-out samples
    ha = result.holdout_after.position[~held_bad]
    assert np.sqrt(np.mean(ha**2)) <= 3 * SIGMA < result.holdout_before.summary()["position_rms"]
    trained_bad = np.isin(result.train_index, bad)
    assert np.all(result.weights[trained_bad] == 0) and np.all(result.weights[~trained_bad] == 1)
    # The check rejects exactly the held-out outliers, as the fit rejected the fitted ones.
    check = result.holdout
    assert np.array_equal(check.rejected, result.holdout_index[held_bad])
    assert check.position_rms == pytest.approx(np.sqrt(np.mean(ha**2)), rel=1e-12)
    assert result.holdout_after.summary()["position_rms"] > 3 * SIGMA  # the raw figure, kept
    kept = result.summary()["holdout_kept"]
    assert kept["rejected"] == kept["outliers"] == sorted(int(i) for i in check.rejected)
    assert kept["samples"] == len(result.holdout_index) - int(held_bad.sum())


def test_the_linear_holdout_rejects_nothing_and_flags_the_outliers(ur5):
    nominal, _, q, _, dirty, bad, *_ = ur5
    result = quiet_calibrate(nominal, q, dirty, holdout=0.25, rng=np.random.default_rng(7))
    check = result.holdout
    assert not check.rejected.size and check.kept.all()
    assert check.position_rms == result.holdout_after.summary()["position_rms"]
    assert set(check.index[check.outliers]) <= set(bad) and check.outliers.any()


def test_cli_holdout_judges_a_robust_fit_without_the_held_out_outliers(ur5, tmp_path, capsys):
    nominal, _, q, _, dirty, bad, *_ = ur5
    pairs = tmp_path / "pairs.npz"
    np.savez(pairs, q=q, measured=dirty)
    result = quiet_calibrate(nominal, q, dirty, loss="trim", holdout=0.25)  # the CLI's split
    assert np.isin(result.holdout_index, bad).any()
    argv = ["calibrate", "--robot", "ur5", "--data", pairs, "--holdout", "0.25", "--loss", "trim"]
    code, out, _ = run_cli([*argv, "--json"], capsys)
    summary = json.loads(out)
    assert code == 0, summary["failures"]
    assert summary["holdout_after"]["position_rms"] > summary["tolerance"]  # raw: the outliers
    assert summary["holdout_kept"]["position_rms"] <= summary["tolerance"]
    assert summary["holdout_kept"]["rejected"] == [int(i) for i in result.holdout.rejected]
    _, out, err = run_cli(argv, capsys)
    assert "the trim loss rejects (samples" in out + err


def test_loss_and_weights_survive_save_and_load_and_old_files_load_as_plain(ur5, tmp_path):
    nominal, _, q, _, dirty, *_ = ur5
    result = quiet_calibrate(nominal, q, dirty[:, 9:], loss="huber")
    path = result.save(tmp_path / "r.json")
    back = CalibrationResult.load(path)
    assert back.loss == "huber" and np.array_equal(back.weights, result.weights)
    d = json.loads(path.read_text())
    for key in ("loss", "weights"):
        d.pop(key)
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = CalibrationResult.load(tmp_path / "old.json")
    assert old.loss == "linear" and np.array_equal(old.weights, np.ones(SAMPLES))
    for key, value, words in (
        ("loss", "tukey", "loss must be one of linear, huber"),
        ("weights", [1.0] * 3, "weights must be 40 numbers in [0, 1]"),
        ("weights", [2.0] * SAMPLES, "weights must be 40 numbers in [0, 1]"),
    ):
        (tmp_path / "bad.json").write_text(json.dumps({**d, key: value}))
        with pytest.raises(ResultFileError, match=words.replace("[", r"\[").replace("]", r"\]")):
            CalibrationResult.load(tmp_path / "bad.json")


@pytest.mark.parametrize("value", ["tukey", "Huber", None, 1])
def test_an_unknown_loss_is_refused_with_the_valid_names(ur5, value):
    nominal, _, q, clean, *_ = ur5
    with pytest.raises(ParameterError) as e:
        fp.calibrate(nominal, q, clean, loss=value)
    assert str(e.value).startswith("loss must be one of linear, huber, soft_l1, cauchy, trim")


def test_calibrate_results_and_the_cli_take_the_loss(ur5, tmp_path, capsys):
    nominal, _, q, _, dirty, bad, *_ = ur5
    pairs = tmp_path / "pairs.npz"
    np.savez(pairs, q=q, measured=dirty)
    with pytest.warns(CalibrationWarning, match="4 down-weighted by the trim loss"):
        result = fp.calibrate_results(nominal, str(pairs), loss="trim")
    assert result.loss == "trim" and np.all(result.weights[bad] == 0)
    argv = ["calibrate", "--robot", "ur5", "--data", str(pairs), "--json"]
    plain_code, _, _ = run_cli(argv, capsys)
    code, out, _ = run_cli([*argv, "--loss", "cauchy"], capsys)
    summary = json.loads(out)
    # The plain fit's residuals on the clean samples exceed the tolerance; the robust one's not.
    assert (plain_code, code) == (1, 0), summary["failures"]
    assert summary["loss"] == "cauchy" and summary["down_weighted"] == len(bad)
    assert_bad_input(
        [*argv, "--loss", "tukey"], capsys, "--loss", "'tukey'", "linear", "cauchy", "trim"
    )


@pytest.mark.parametrize("loss", LOSSES)
def test_each_weight_is_the_derivative_of_its_loss(loss):
    z = np.array([0.0, 0.3, 0.99, 1.01, 2.0, 40.0, 1e4]) + FD_STEP
    h = FD_STEP * np.maximum(1.0, z)  # relative steps: ρ is nearly linear far out
    fd = (rho(loss, z + h) - rho(loss, z - h)) / (2 * h)
    assert np.allclose(weight(loss, z), fd, rtol=FD_TOL, atol=FD_TOL)
    assert np.all(np.diff(weight(loss, z)) <= 0) and weight(loss, np.zeros(1))[0] == 1.0


def test_a_zero_weight_leaves_the_sample_out_of_the_fit(ur5):
    nominal, _, q, clean, dirty, bad, *_ = ur5
    param = Parameterization(nominal, ("placements", "tool"))

    def data(X):
        return Samples(q, X[:, :9].reshape(-1, 3, 3), X[:, 9:], "position", SIGMA, SIGMA)

    fitted = quiet_calibrate(nominal, q, clean[:, 9:])  # the columns these data identify
    free = [j for j, p in enumerate(fitted.parameters) if p.identified]
    x0 = np.array([p.value for p in fitted.parameters])  # near the minimum: one basin
    w = np.ones(SAMPLES)
    w[bad] = 0.0
    weighted = levenberg_marquardt(param, x0, data(dirty), free, sample_weights=w)
    keep = np.setdiff1d(np.arange(SAMPLES), bad)
    sub = Samples(
        q[keep], clean[keep, :9].reshape(-1, 3, 3), clean[keep, 9:], "position", SIGMA, SIGMA
    )
    left_out = levenberg_marquardt(param, x0, sub, free)
    ones = levenberg_marquardt(param, x0, data(dirty), free, sample_weights=np.ones(SAMPLES))
    plain = levenberg_marquardt(param, x0, data(dirty), free)
    assert np.allclose(weighted.x, left_out.x, rtol=0, atol=1e-9)
    assert np.array_equal(ones.x, plain.x)


@pytest.mark.parametrize("measure", ["pose", "position"])
def test_an_outlier_that_alone_excites_parameters_does_not_identify_them(ur5, measure):
    nominal, exact, q, *_ = ur5
    q = q.copy()
    q[:, -1] = WRIST  # the last joint never moves ...
    q[LONE, -1] = -WRIST  # ... but in one sample, whose reading is grossly wrong
    plant = fp.ModelPlant(exact, SIGMA, SIGMA, rng=np.random.default_rng(8))
    X = np.array([plant.measure(qk) for qk in q])
    X[LONE, 9:] += 0.05 * np.array([0.6, -0.8, 0.0])
    cols = slice(None) if measure == "pose" else slice(9, None)
    keep = np.setdiff1d(np.arange(SAMPLES), [LONE])
    without = quiet_calibrate(nominal, q[keep], X[keep][:, cols])
    trimmed = quiet_calibrate(nominal, q, X[:, cols], loss="trim")
    assert trimmed.weights[LONE] == 0.0
    # The selection of the fit without that sample, and its conditioning and stds.
    assert [p.identified for p in trimmed.parameters] == [p.identified for p in without.parameters]
    assert any(p.reason == "not excited" for p in trimmed.parameters)
    assert trimmed.condition <= STD_RATIO * without.condition
    std = np.array([p.std for p in trimmed.parameters if p.identified])
    ref = np.array([p.std for p in without.parameters if p.identified])
    assert np.all(std <= STD_RATIO * ref) and np.all(ref <= STD_RATIO * std)


def test_refits_that_end_before_the_weights_settle_are_not_converged(ur5, monkeypatch):
    """One refit allowed: cauchy's weights still move after it, so the fit says so and warns."""
    import fpik_pin.calibration.robust as robust

    nominal, _, q, _, dirty, _, _, _ = ur5
    settled = quiet_calibrate(nominal, q, dirty, loss="cauchy")
    assert settled.converged and settled.stop != "reweighting"
    monkeypatch.setattr(robust, "MAX_REWEIGHTS", 1)
    with pytest.warns(CalibrationWarning) as caught:  # the outliers are named too
        cut = fp.calibrate(nominal, q, dirty, loss="cauchy")
    assert any("weights settled" in str(w.message) for w in caught)
    assert cut.stop == "reweighting" and not cut.converged
    assert quiet_calibrate(nominal, q, dirty).stop != "reweighting"  # the plain fit has none
