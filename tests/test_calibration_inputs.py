"""Calibration's bad inputs: one-line errors of the package's own kinds, through the public seams.

fp.calibrate, fp.excitation_poses, CalibrationResult.load and ``fpik calibrate`` refuse what
is not a valid value (a number given as text or as a bool, NaN, out of range), naming the
parameter and what would be valid.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.calibration import (
    CalibrationResult,
    CalibrationWarning,
    corrected_urdf,
    excitation_poses,
)
from fpik_pin.perturb import perturbed_twin
from tests.helpers import assert_bad_input, chain_urdf, run_cli

#: Samples of the small arm's calibrations (its 4n + 6 = 22 base parameters need >= 4 poses).
SAMPLES = 12


def _arm_text(tool=(0.05, 0.02, 0.1)) -> str:
    joints = [
        ("revolute", np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.0, 1.0])),
        ("revolute", np.array([0.0, 0.0, 0.2]), np.array([0.0, 1.0, 0.0])),
        ("revolute", np.array([0.3, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])),
        ("revolute", np.array([0.25, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])),
    ]
    return chain_urdf(joints, tool=None if tool is None else np.array(tool))


@pytest.fixture(scope="module")
def arm() -> fp.Robot:
    return fp.Robot.from_urdf_string(_arm_text(), frame="tool")


@pytest.fixture(scope="module")
def data(arm):
    exact, _ = perturbed_twin(arm, np.random.default_rng(5))
    q = excitation_poses(arm, SAMPLES, rng=np.random.default_rng(6))
    return q, np.array([exact.pose12(qk) for qk in q])


def _message(excinfo) -> str:
    text = str(excinfo.value)
    assert text and "\n" not in text
    return text


#: Not a noise std: text, bools, containers, None, non-finite, below SIGMA_MIN.
BAD_SIGMAS = ["1e-4", True, np.True_, None, [1e-4], complex(1e-4, 0), np.nan, np.inf, -1e-4, 0.0]
BAD_SIGMAS += [1e300]  # above ModelPlant's bounds (1000 m, π rad)


@pytest.mark.parametrize("name", ["sigma_position", "sigma_rotation"])
@pytest.mark.parametrize("value", BAD_SIGMAS, ids=repr)
def test_a_noise_std_that_is_not_a_positive_number_is_refused(arm, data, name, value):
    with pytest.raises(fp.ParameterError) as e:
        fp.calibrate(arm, *data, **{name: value})
    assert _message(e).startswith(f"{name} must be a finite number >= 1e-15 and <= ")
    with pytest.raises(fp.ParameterError, match=f"^{name} must be a finite number >= 1e-15"):
        excitation_poses(arm, 3, "d-optimal", **{name: value})


@pytest.mark.parametrize("value", ["0.2", True, np.nan, -0.1, 1.0, [0.2]], ids=repr)
def test_a_holdout_that_is_not_a_fraction_is_refused(arm, data, value):
    with pytest.raises(fp.ParameterError) as e:
        fp.calibrate(arm, *data, holdout=value)
    assert _message(e).startswith("holdout must be a finite number >= 0 and < 1, got ")


@pytest.mark.parametrize("value", ["poses", ["pose"], 12, True], ids=repr)
def test_an_unknown_measure_is_refused_with_the_valid_ones(arm, data, value):
    with pytest.raises(fp.ParameterError) as e:
        fp.calibrate(arm, *data, measure=value)
    assert _message(e).endswith("is not one of: pose, position")
    with pytest.raises(fp.ParameterError, match="is not one of: pose, position"):
        excitation_poses(arm, 3, "d-optimal", measure=value)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"n": True}, "n must be a whole number >= 1"),
        ({"n": 3.0}, "n must be a whole number >= 1"),
        ({"n": "3"}, "n must be a whole number >= 1"),
        ({"starts": True}, "starts must be a whole number >= 1"),
        ({"starts": 0}, "starts must be a whole number >= 1"),
        ({"candidates": 100.0}, "candidates must be a whole number >= 3"),
        ({"candidates": 2}, "candidates must be a whole number >= 3"),
        ({"method": "sobol"}, "method 'sobol' is not one of: random, d-optimal, i-optimal"),
        ({"method": None}, "is not one of: random, d-optimal, i-optimal"),
        ({"rng": 3}, "rng must be a numpy.random.Generator"),
    ],
    ids=lambda v: repr(v) if isinstance(v, dict) else "",
)
def test_excitation_options_are_checked_like_every_other_parameter(arm, kwargs, words):
    options = {"n": 3, "method": "d-optimal", **kwargs}
    with pytest.raises(fp.ParameterError) as e:
        excitation_poses(arm, **options)
    assert words in _message(e)


@pytest.mark.parametrize("key", ["sigma_position", "sigma_rotation"])
@pytest.mark.parametrize("value", [None, 0.0, -1.0, 1e-300])
def test_a_result_file_with_an_impossible_noise_std_is_refused(arm, data, tmp_path, key, value):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        result = fp.calibrate(arm, *data)
    path = result.save(tmp_path / "cal.json")
    d = json.loads(path.read_text())
    d[key] = value
    path.write_text(json.dumps(d))
    with pytest.raises(fp.ResultFileError) as e:
        CalibrationResult.load(path)
    assert f"{key} must be a finite number >= 1e-15" in _message(e)


@pytest.fixture(scope="module")
def arm_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("arm") / "arm.urdf"
    path.write_text(_arm_text())
    return path


@pytest.mark.parametrize(
    "option, value, words",
    [
        ("--holdout", "nan", ("--holdout", "'nan'")),
        ("--holdout", "1.5", ("--holdout", "< 1")),
        ("--holdout", "abc", ("--holdout", "not a number")),
        ("--sigma-position", "1e-300", ("--sigma-position", ">= 1e-15")),
        ("--sigma-rotation", "0", ("--sigma-rotation", ">= 1e-15")),
        ("--noise-position", "1e-20", ("--noise-position", "--sigma-position")),
    ],
)
def test_cli_refuses_bad_identification_options_naming_the_flag(
    arm_file, capsys, option, value, words
):
    argv = ["calibrate", "--urdf", arm_file, "--frame", "tool", "--perturb-seed", "0"]
    assert_bad_input([*argv, "--excite", SAMPLES, option, value], capsys, *words)


# ------------------------------------------------------------------ data files
def _write_csv(path, q, X, fmt="%.17g", prefix=""):
    rows = [",".join(fmt % v for v in row) for row in np.hstack([q, X])]
    path.write_text(prefix + "\n".join(rows) + "\n", encoding="utf-8")
    return path


def _quiet_results(robot, sources, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        return fp.calibrate_results(robot, sources, **kwargs)


def test_a_byte_order_mark_is_not_taken_for_a_header(arm, data, tmp_path):
    path = _write_csv(tmp_path / "bom.csv", *data, prefix="\ufeff")
    assert len(_quiet_results(arm, path).train_index) == SAMPLES  # the first row was dropped


@pytest.mark.parametrize(
    "cell, where",
    [("x0.5", "line 1, column 2: 'x0.5'"), ("1_0", "line 1, column 2: '1_0'")],
)
def test_a_bad_cell_in_the_first_row_is_named_not_taken_for_a_header(
    arm, data, tmp_path, cell, where
):
    path = _write_csv(tmp_path / "typo.csv", *data)
    lines = path.read_text().splitlines()
    cells = lines[0].split(",")
    cells[1] = cell
    path.write_text("\n".join([",".join(cells), *lines[1:]]) + "\n")
    with pytest.raises(fp.ResultFileError) as e:
        fp.calibrate_results(arm, path)
    assert where in _message(e)
    path.write_text("q1,q2,q3,q4,r11,r12,r13,r21,r22,r23,r31,r32,r33,x,y,z\n" + "\n".join(lines))
    assert len(_quiet_results(arm, path).train_index) == SAMPLES  # a real header is skipped


#: What rotations rounded to d decimals leave in the position residuals [m] (0.5e-d per entry
#: over lever arms below 1 m, and the positions' own rounding).
ROUNDING_RESIDUAL = {4: 2e-4, 6: 2e-6}


@pytest.mark.parametrize("decimals", sorted(ROUNDING_RESIDUAL))
def test_rounded_rotations_are_taken_as_the_nearest_rotation(arm, data, tmp_path, decimals):
    path = _write_csv(tmp_path / "rounded.csv", *data, fmt=f"%.{decimals}f")
    result = _quiet_results(arm, path)
    assert result.identifiable
    assert result.after.summary()["position_max"] <= ROUNDING_RESIDUAL[decimals]


@pytest.mark.parametrize("scale", [1.01, -1.0])  # stretched beyond rounding; a reflection
def test_a_matrix_that_is_no_rounded_rotation_is_refused(arm, data, scale):
    q, X = data
    bad = X.copy()
    bad[2, :9] *= scale
    with pytest.raises(fp.PoseError) as e:
        fp.calibrate(arm, q, bad)
    assert _message(e).startswith("measured row 2: the rotation entries are not a rotation")


def test_pose_pairs_in_an_npz_calibrate_as_the_arrays_do(arm, data, tmp_path):
    path = tmp_path / "pairs.npz"
    np.savez(path, q=data[0], measured=data[1])
    from_file = _quiet_results(arm, path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        direct = fp.calibrate(arm, *data)
    assert np.array_equal(from_file.joint_corrections, direct.joint_corrections)
    positions = tmp_path / "positions.npz"
    np.savez(positions, q=data[0], measured=data[1][:, 9:])
    assert _quiet_results(arm, [path, positions]).measure == "position"


@pytest.mark.parametrize(
    "arrays, words",
    [
        ({"a": np.zeros((3, 4))}, "holds arrays a: neither a tracking result"),
        ({"q": np.zeros((3, 5)), "measured": np.zeros((3, 12))}, "q has shape (3, 5)"),
        ({"q": np.zeros((3, 4)), "measured": np.zeros((2, 12))}, "measured has shape (2, 12)"),
        ({"q": np.zeros((3, 4)), "measured": np.zeros((3, 7))}, "expected (3, 12) pose12 rows"),
    ],
)
def test_an_npz_that_is_neither_a_result_nor_pose_pairs_is_named(arm, tmp_path, arrays, words):
    path = tmp_path / "other.npz"
    np.savez(path, **arrays)
    with pytest.raises(fp.ResultFileError) as e:
        fp.calibrate_results(arm, path)
    assert words in _message(e)


def test_joint_values_outside_the_limits_are_reported(arm, data):
    q, X = data
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        # arm's limits: ±2 rad; fitted, degrees need corrections beyond max_correction
        degrees = fp.calibrate(arm, np.degrees(q), X, max_correction=None)
        radians = fp.calibrate(arm, q, X)
    assert f"{SAMPLES} of {SAMPLES} samples have joint values outside" in degrees.warnings[0]
    assert not any("limits" in w for w in radians.warnings)


def test_cli_reads_pose_pairs_and_names_a_bad_csv_cell(arm_file, data, tmp_path, capsys):
    pairs = tmp_path / "pairs.npz"
    np.savez(pairs, q=data[0], measured=data[1])
    argv = ["calibrate", "--urdf", arm_file, "--frame", "tool", "--json", "--data"]
    code, stdout, err = run_cli([*argv, pairs], capsys)
    assert code in (0, 1) and json.loads(stdout)["samples"] == SAMPLES, err
    bad = _write_csv(tmp_path / "bad.csv", *data)
    bad.write_text(bad.read_text().replace(",", ";", 1))
    assert_bad_input([*argv, bad], capsys, "line 1, column 1", "bad.csv")


# ------------------------------------------------------------------ degenerate data, seams
def test_no_samples_are_named_as_such(arm):
    with pytest.raises(fp.PoseError) as e:
        fp.calibrate(arm, np.zeros((0, arm.nq)), np.zeros((0, 12)))
    assert _message(e) == "no samples: q and measured have 0 rows"  # it blamed the holdout


@pytest.mark.parametrize("reading", ["constant", "zeros"])
def test_readings_that_do_not_follow_the_arm_are_refused(arm, data, reading):
    q, X = data
    frozen = np.tile(
        X[0] if reading == "constant" else np.r_[np.eye(3).ravel(), 0, 0, 0], (len(q), 1)
    )
    with pytest.raises(fp.PoseError) as e:
        fp.calibrate(arm, q, frozen)  # it fitted them, to an arm folded onto one point
    assert "the measured positions hardly move" in _message(e)


@pytest.mark.parametrize("tol", [1e-16, 0.0, 2.0])
def test_a_rank_tolerance_below_rounding_is_refused(arm, data, tol):
    with pytest.raises(fp.ParameterError) as e:
        fp.calibrate(arm, *data, rank_tol=tol)  # 1e-16 counted rounding as rank, or crashed
    assert _message(e).startswith("rank_tol must be a finite number >= 1e-12 and <= 1")


@pytest.fixture(scope="module")
def result(arm, data) -> CalibrationResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        return fp.calibrate(arm, *data)


def test_predictions_and_errors_take_one_q_or_rows_of_the_calibrated_arm(arm, data, result):
    q = data[0]
    assert np.array_equal(result.predict(q[0]), result.predict(q[:1]))
    assert result.error_against(arm, q[0])["position_rms"] >= 0.0


@pytest.mark.parametrize(
    "call, kind, words",
    [
        (lambda r, a, q: r.error_against("arm", q), fp.ParameterError, "exact must be a"),
        (lambda r, a, q: r.predict(q, robot="arm"), fp.ParameterError, "robot must be a"),
        (lambda r, a, q: r.error_against(a, q[:0]), fp.ConfigurationError, "N >= 1"),
        (lambda r, a, q: r.error_against(a, q[:, :2]), fp.ConfigurationError, "(N, 4)"),
        (lambda r, a, q: r.predict("abc"), fp.ConfigurationError, "q must hold real numbers"),
        (
            lambda r, a, q: r.error_against(fp.load_robot("ur5"), q),
            fp.ConfigurationError,
            "the calibration is of j1, j2, j3, j4",
        ),
    ],
    ids=["exact-text", "robot-text", "no-q", "short-q", "q-text", "other-arm"],
)
def test_result_seams_refuse_what_is_not_the_calibrated_arm(arm, data, result, call, kind, words):
    with pytest.raises(kind) as e:
        call(result, arm, data[0])  # AttributeError, IndexError before
    assert words in _message(e)


@pytest.mark.parametrize(
    "joints, tool, words",
    [
        (
            np.zeros((3, 6)),
            None,
            "joint_corrections must be finite twists [m, rad] of shape (4, 6)",
        ),
        (np.full((4, 6), np.nan), None, "joint_corrections must be finite twists"),
        ("abc", None, "joint_corrections must hold real numbers"),
        (
            np.zeros((4, 6)),
            np.zeros(3),
            "tool_correction must be finite twists [m, rad] of shape (6,)",
        ),
    ],
    ids=["short", "nan", "text", "tool-short"],
)
def test_corrected_urdf_refuses_corrections_of_another_shape(arm, joints, tool, words):
    with pytest.raises(fp.ParameterError) as e:
        corrected_urdf(arm, joints, tool)  # NaN went into the file, the others crashed
    assert words in _message(e)
