"""calibrate(prior=(shift, turn)): a Gaussian prior on the corrections, centred on the nominal.

Through fp.calibrate, CalibrationResult.save / load / table and ``fpik calibrate --prior``:
the prior keeps so100's nearly unidentifiable parameters (positions only) near nominal without
costing model accuracy, a tight one pins the model to nominal, a loose one changes nothing,
and the table names it.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.calibration import CalibrationResult, excitation_poses
from tests.helpers import noisy_twin_samples, quiet_calibrate, run_cli

#: Samples and noise std [m] of so100's position-only calibration (docs/calibration.md).
SO100_SAMPLES, SIGMA = 20, 1e-4
#: A prior of the size of perturbed twins' errors: (shift [m], turn [rad]).
PRIOR = (0.05, 0.1)
#: Turns beyond this [rad] (about 6 x the twin's largest tilt, 5°) are the nearly
#: unidentifiable parameters the prior is for.
WILD_TURN = 0.5
#: The prior's model may be this much less accurate than the plain fit's (it is better here).
ACCURACY_SLACK = 1.1
#: Far tighter than any correction (pins the model), far looser than any (changes nothing).
PINNED, FREE = (1e-9, 1e-9), (1e3, 1e3)
#: Agreement of a fit under the loose prior with the plain fit [m and rad].
SAME_FIT_TOL = 1e-9


@pytest.fixture(scope="module")
def so100():
    nominal, exact, q, measured = noisy_twin_samples("so100", SO100_SAMPLES, SIGMA)
    X = measured[:, 9:]
    q_test = excitation_poses(nominal, 200, rng=np.random.default_rng(3))
    return nominal, exact, q, X, q_test


def _largest_turn(result: CalibrationResult) -> float:
    return max(abs(p.value) for p in result.parameters if p.unit == "rad")


def test_the_prior_keeps_nearly_unidentifiable_turns_near_nominal(so100, tmp_path):
    nominal, exact, q, X, q_test = so100
    plain = quiet_calibrate(nominal, q, X, sigma_position=SIGMA)
    held = quiet_calibrate(nominal, q, X, sigma_position=SIGMA, prior=PRIOR)
    assert _largest_turn(plain) > WILD_TURN > _largest_turn(held)
    error = [r.error_against(exact, q_test)["position_rms"] for r in (plain, held)]
    assert error[1] <= ACCURACY_SLACK * error[0]
    rows = {p.name: p for p in held.parameters}
    assert rows["shoulder_pan.tx"].prior == PRIOR[0] and rows["shoulder_pan.rx"].prior == PRIOR[1]
    assert all(math.isnan(p.prior) for p in plain.parameters)
    assert " prior " in held.table().splitlines()[0] and " prior " not in plain.table()
    loaded = CalibrationResult.load(held.save(tmp_path / "held.json"))
    assert [p.prior for p in loaded.parameters] == [p.prior for p in held.parameters]
    assert held.prior == loaded.prior == PRIOR and plain.prior is None
    d = json.loads((tmp_path / "held.json").read_text())
    del d["prior"]  # saved before the result recorded it: read from the table
    (tmp_path / "table.json").write_text(json.dumps(d))
    assert CalibrationResult.load(tmp_path / "table.json").prior == PRIOR
    for p in d["parameters"]:
        del p["prior"]  # a result saved before priors existed
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = CalibrationResult.load(tmp_path / "old.json")
    assert all(math.isnan(p.prior) for p in old.parameters) and old.prior is None


def test_a_tight_prior_pins_the_model_and_a_loose_one_changes_nothing(so100):
    nominal, _, q, X, _ = so100
    pinned = quiet_calibrate(nominal, q, X, sigma_position=SIGMA, prior=PINNED)
    assert max(abs(p.value) for p in pinned.parameters) < 1e-6
    plain = quiet_calibrate(nominal, q, X, sigma_position=SIGMA, params="placements")
    free = quiet_calibrate(nominal, q, X, sigma_position=SIGMA, params="placements", prior=FREE)
    values = [[p.value for p in r.parameters] for r in (plain, free)]
    np.testing.assert_allclose(values[1], values[0], atol=SAME_FIT_TOL)


def test_the_base_registration_has_no_prior(so100):
    nominal, _, q, X, _ = so100
    result = quiet_calibrate(
        nominal, q, X, sigma_position=SIGMA, params="placements,base", prior=PRIOR
    )
    assert all(math.isnan(p.prior) == (p.group == "base") for p in result.parameters)


@pytest.mark.parametrize("value", [0.05, "0.05,0.1", (0.05, 0.0), (math.inf, 0.1), [1, 2, 3]])
def test_a_prior_that_is_not_two_positive_stds_is_refused(so100, value):
    nominal, _, q, X, _ = so100
    with pytest.raises(fp.ParameterError, match=r"^prior") as e:
        fp.calibrate(nominal, q, X, prior=value)
    assert "\n" not in str(e.value)


def test_cli_takes_a_prior_and_refuses_a_bad_one(capsys):
    argv = ["calibrate", "--robot", "so100", "--perturb-seed", "0", "--excite", "20"]
    argv += ["--measure", "position", "--noise-position", "1e-4"]
    code, out, err = run_cli([*argv, "--prior", "0.05,0.1"], capsys)
    assert code in (0, 1) and " prior " in out, err
    code, out, err = run_cli([*argv, "--prior", "0.05"], capsys)
    assert code == 2 and "must be M,RAD" in err and len(err.strip().splitlines()) == 1
