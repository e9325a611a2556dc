"""Data that are not of the robot: calibration's model-change bound and misfit warning.

Through fp.calibrate, fp.calibrate_results, CalibrationResult.save / load and ``fpik
calibrate``: data in other units or frames are refused (one line naming max_correction), what
the data do not measure does not count, an arm of the same structure and another size (a
scaled arm, the UR3, UR5 and UR10 against each other) is refused by its size while the paper's
exact arm and perturbed twins pass, and data in another joint order are named in a warning
(CLI: exit 1).
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pinocchio as pin
import pytest

import fpik_pin as fp
from fpik_pin.calibration import CalibrationResult, CalibrationWarning, excitation_poses
from fpik_pin.calibration.plausible import MAX_CORRECTION
from fpik_pin.perturb import perturbed_twin
from tests.helpers import chain_urdf, quiet_calibrate, run_cli

#: Samples per calibration (the arm's 4n + 6 = 22 base parameters need >= 4 poses).
SAMPLES = 12
#: A turn of the sensor's frame beyond the default bound's 1 rad [rad].
FRAME_TURN = 1.5
#: Scale of the "other arm" of the same structure (ur5 against ur10 is about 0.7).
ARM_SCALE = 0.7
#: A bound for a real arm whose errors are known to be small (docs/calibration.md).
TIGHT = (0.05, 0.05)
#: A size bound loose enough for ARM_SCALE.
LOOSE_SIZE = (0.5, 1.0, 0.5)


def _arm(scale: float = 1.0) -> fp.Robot:
    joints = [
        ("revolute", np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.0, 1.0])),
        ("revolute", np.array([0.0, 0.0, 0.2]), np.array([0.0, 1.0, 0.0])),
        ("revolute", np.array([0.3, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])),
        ("revolute", np.array([0.25, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])),
    ]
    joints = [(kind, scale * xyz, axis) for kind, xyz, axis in joints]
    urdf = chain_urdf(joints, tool=scale * np.array([0.05, 0.02, 0.1]))
    return fp.Robot.from_urdf_string(urdf, frame="tool")


@pytest.fixture(scope="module")
def arm() -> fp.Robot:
    return _arm()


@pytest.fixture(scope="module")
def data(arm):
    exact, _ = perturbed_twin(arm, np.random.default_rng(5))
    q = excitation_poses(arm, SAMPLES, rng=np.random.default_rng(6))
    return q, np.array([exact.pose12(qk) for qk in q])


def _refused(*args, **kwargs) -> str:
    with pytest.raises(fp.ConfigurationError) as e:
        quiet_calibrate(*args, **kwargs)
    text = str(e.value)
    assert "\n" not in text and "max_correction" in text and "not of this robot" in text
    return text


def _turned(X: np.ndarray, angle: float) -> np.ndarray:
    """Poses X as a sensor turned by ``angle`` about a fixed axis measures them."""
    B = pin.exp3(angle * np.array([0.2, 0.3, 1.0]) / np.linalg.norm([0.2, 0.3, 1.0]))
    out = X.copy()
    out[:, :9] = (B @ X[:, :9].reshape(-1, 3, 3)).reshape(-1, 9)
    out[:, 9:] = X[:, 9:] @ B.T
    return out


def test_a_perturbed_twin_is_accepted_and_its_change_recorded(arm, data, tmp_path):
    result = quiet_calibrate(arm, *data)
    change = result.change
    assert 0 < change.shift < MAX_CORRECTION[0] and 0 < change.orientation_rms < MAX_CORRECTION[1]
    loaded = CalibrationResult.load(result.save(tmp_path / "r.json"))
    assert loaded.change == change and loaded.summary()["model_change"] == result.model_change
    assert result.max_correction == loaded.max_correction == MAX_CORRECTION
    d = json.loads((tmp_path / "r.json").read_text())
    del d["model_change"], d["max_correction"]  # a result saved before they were recorded
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = CalibrationResult.load(tmp_path / "old.json")
    assert old.change is None and all(math.isnan(v) for v in old.max_correction)
    # Saved before the size was recorded: two bounds and a model change without a size.
    d["max_correction"] = [0.5, 1.0]
    d["model_change"] = {k: v for k, v in result.model_change.items() if k != "size"}
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = CalibrationResult.load(tmp_path / "old.json")
    assert old.max_correction[:2] == (0.5, 1.0) and math.isnan(old.max_correction[2])
    assert math.isnan(old.change.size) and old.change.within(MAX_CORRECTION)
    assert 1 / (1 + MAX_CORRECTION[2]) < change.size < 1 + MAX_CORRECTION[2]
    for bad in ([0.5], [0.5, -1.0], "0.5,1", [0.5, 1.0, 0.2, 1.0]):
        (tmp_path / "bad.json").write_text(json.dumps({**d, "max_correction": bad}))
        with pytest.raises(fp.ResultFileError, match="max_correction"):
            CalibrationResult.load(tmp_path / "bad.json")
    for bad in ({"position_rms": 1.0, "reach": 1.0, "orientation_rms": "a"},
                {"position_rms": -1.0, "reach": 1.0}, {"position_rms": 1.0}):  # fmt: skip
        d["model_change"] = bad
        (tmp_path / "bad.json").write_text(json.dumps(d))
        with pytest.raises(fp.ResultFileError, match="model_change must hold position_rms"):
            CalibrationResult.load(tmp_path / "bad.json")


def test_positions_in_millimetres_are_refused_even_with_a_base_registration(arm, data):
    X = data[1].copy()
    X[:, 9:] *= 1000.0
    text = _refused(arm, data[0], X, params="placements,tool,base")
    assert f"{arm.name}'s predictions by" in text
    quiet_calibrate(arm, data[0], X, params="placements,tool,base", max_correction=None)


def test_a_turned_frame_is_refused_unless_the_base_registers_it(arm, data):
    X = _turned(data[1], FRAME_TURN)
    assert "rad RMS" in _refused(arm, data[0], X)
    registered = quiet_calibrate(arm, data[0], X, params="placements,tool,base")
    assert registered.change.within(MAX_CORRECTION)  # the registration is not counted


def test_only_what_is_measured_counts(arm, data):
    no_turn = (MAX_CORRECTION[0], 1e-9)
    _refused(arm, *data, max_correction=no_turn)
    positions = quiet_calibrate(arm, *data, measure="position", max_correction=no_turn)
    assert math.isnan(positions.change.orientation_rms)


def test_a_scaled_arm_is_refused_by_its_size_unless_the_size_bound_is_loosened(arm):
    q = excitation_poses(arm, SAMPLES, rng=np.random.default_rng(7))
    X = np.array([_arm(ARM_SCALE).pose12(qk) for qk in q])
    text = _refused(arm, q, X)
    assert f"{ARM_SCALE:.3g} x its size" in text and "another arm of its family" in text
    # Within shift and turn: only the size tells (a perfect fit, no turn).
    loose = quiet_calibrate(arm, q, X, max_correction=LOOSE_SIZE)
    assert loose.change.shift < MAX_CORRECTION[0] and loose.change.orientation_rms < TIGHT[1]
    assert loose.change.size == pytest.approx(ARM_SCALE, rel=1e-9)
    assert loose.max_correction == LOOSE_SIZE
    _refused(arm, q, X, max_correction=TIGHT)  # a pair keeps the default size bound


@pytest.mark.parametrize(
    ("data", "model", "measure"),
    [("ur10", "ur5", "pose"), ("ur5", "ur10", "position"), ("ur3", "ur5", "pose")],
)
def test_data_of_another_size_of_the_same_arm_are_refused(data, model, measure):
    nominal, other = fp.load_robot(model), fp.load_robot(data)
    q = excitation_poses(nominal, SAMPLES, rng=np.random.default_rng(10))
    X = np.array([other.pose12(qk) for qk in q])
    X = X if measure == "pose" else X[:, 9:]
    assert "x its size" in _refused(nominal, q, X)
    fitted = quiet_calibrate(nominal, q, X, max_correction=None)  # a perfect fit otherwise
    assert fitted.after.position.max() <= 1e-9
    assert fitted.change.within(MAX_CORRECTION[:2])


@pytest.mark.parametrize("measure", ["pose", "position"])
def test_the_paper_arms_model_error_and_perturbed_twins_pass_the_size_bound(measure):
    cols = slice(None) if measure == "pose" else slice(9, None)
    nominal, exact = fp.paper_arm("nominal"), fp.paper_arm("exact")
    cases = [(nominal, exact), (exact, nominal)]
    for name, seed in (("ur5", 1), ("so100", 2), ("panda", 3)):
        robot = fp.load_robot(name)
        cases.append((robot, perturbed_twin(robot, np.random.default_rng(seed))[0]))
    for robot, truth in cases:
        q = excitation_poses(robot, 2 * SAMPLES, rng=np.random.default_rng(11))
        X = np.array([truth.pose12(qk) for qk in q])[:, cols]
        change = quiet_calibrate(robot, q, X).change
        assert change.size_change < MAX_CORRECTION[2], (robot.name, change)


@pytest.mark.parametrize(
    "value",
    [0.5, "0.5,1", (0.0, 1.0), (0.5, math.nan), (True, 1.0), (0.5, 1.0, 0.0), (1.0,) * 4],
    ids=repr,
)
def test_a_bound_that_is_not_two_or_three_positive_numbers_is_refused(arm, data, value):
    with pytest.raises(fp.ParameterError, match="max_correction") as e:
        fp.calibrate(arm, *data, max_correction=value)
    assert "\n" not in str(e.value)


def test_data_in_another_joint_order_are_named(arm, data):
    rng = np.random.default_rng(8)
    X = data[1] + np.concatenate((np.zeros((SAMPLES, 9)), rng.normal(0, 1e-4, (SAMPLES, 3))), 1)
    swapped = data[0][:, [0, 2, 1, 3]]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibrationWarning)
        fp.calibrate(arm, swapped, X, max_correction=None)
    assert any("cannot explain the data" in str(w.message) for w in caught)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibrationWarning)
        fp.calibrate(arm, data[0], X, measure="position")  # noise at the level stated


def test_calibrate_results_names_a_misspelt_option_and_the_valid_ones(arm):
    with pytest.raises(fp.ParameterError) as e:
        fp.calibrate_results(arm, [], sigma_pos=1e-3)
    text = str(e.value)
    assert text.startswith("calibrate_results got unknown option 'sigma_pos'; options: ")
    assert "sigma_position" in text and "max_correction" in text


def test_cli_refuses_a_scaled_arm_with_a_tight_bound(arm, tmp_path, capsys):
    exact = tmp_path / "small.urdf"
    exact.write_text(_arm(ARM_SCALE).urdf_xml)
    nominal = tmp_path / "arm.urdf"
    nominal.write_text(arm.urdf_xml)
    argv = ["calibrate", "--urdf", nominal, "--frame", "tool", "--exact", exact, "--excite"]
    argv += [SAMPLES, "--json"]
    for bound in ([], ["--max-correction", "0.05,0.05"]):
        code, out, err = run_cli([*argv, *bound], capsys)
        assert code == 2 and not out and len(err.strip().splitlines()) == 1, err
        assert "max_correction" in err and "x its size" in err
    code, out, _ = run_cli([*argv, "--max-correction", "0.5,1,0.5"], capsys)
    summary = json.loads(out)
    assert code == 0 and summary["model_change"]["size"] == pytest.approx(ARM_SCALE, rel=1e-6)
    assert summary["max_correction"] == [0.5, 1.0, 0.5]
    code, out, err = run_cli([*argv, "--max-correction", "0.05"], capsys)
    assert code == 2 and "must be SHIFT,TURN[,SIZE]" in err and "none" in err
    swapped = tmp_path / "swapped.npz"
    q = excitation_poses(arm, SAMPLES, rng=np.random.default_rng(9))
    np.savez(swapped, q=q[:, [0, 2, 1, 3]], measured=np.array([arm.pose12(x) for x in q]))
    argv = ["calibrate", "--urdf", nominal, "--frame", "tool", "--data", swapped]
    code, out, err = run_cli([*argv, "--max-correction", "none"], capsys)
    assert code == 1 and "FAILED: the fit leaves position residuals" in out + err


@pytest.mark.parametrize(
    ("bad", "words"),
    [
        ((1.0,), "got (1.0,)"),
        ((0.5, 1.0, 0.2, 9.0), "got (0.5, 1.0, 0.2, 9.0)"),
        ("0.5", "got '0.5'"),
        ((0.5, -1.0), "max_correction[1]"),
        ((0.5, 1.0, 0.0), "max_correction[2]"),
    ],
)
def test_a_bad_max_correction_is_named_with_what_it_takes(bad, words):
    from fpik_pin.calibration.plausible import check_max_correction

    with pytest.raises(fp.ParameterError) as e:
        check_max_correction(bad)
    text = str(e.value)
    assert "\n" not in text and "max_correction" in text and words in text
    if len(bad) not in (2, 3) or isinstance(bad, str):
        assert "(shift, turn[, size])" in text and "each > 0" in text
