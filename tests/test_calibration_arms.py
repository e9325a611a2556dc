"""Calibration of arms as they come: frames on a moving joint, tool points near the last axis.

Through fp.calibrate, CalibrationResult and ``fpik calibrate``: noise-free data from a known
exact arm must give back that arm at unseen poses, whatever the arm's frame choice.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.calibration import CalibrationResult, excitation_poses
from fpik_pin.perturb import perturbed_twin
from tests.helpers import chain_urdf, quiet_calibrate, run_cli

#: Noise-free identification: the model error at unseen q [m] and [rad].
RECOVERY_TOL = 1e-12
#: Unseen test poses of each comparison.
TEST_POSES = 100
#: Perturbation seeds of the position-only recovery (each a different exact arm).
SEEDS = range(6)


def _test_q(robot: fp.Robot, seed: int = 99) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([robot.random_configuration(rng) for _ in range(TEST_POSES)])


def _chain(tool=None, extra: str = "") -> str:
    joints = [
        ("revolute", np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.0, 1.0])),
        ("revolute", np.array([0.0, 0.0, 0.2]), np.array([0.0, 1.0, 0.0])),
        ("revolute", np.array([0.3, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])),
        ("revolute", np.array([0.25, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])),
    ]
    text = chain_urdf(joints, tool=None if tool is None else np.array(tool))
    return text.replace("</robot>", extra + "</robot>")


def _exact_with_tool(nominal: fp.Robot, tool) -> fp.Robot:
    """The nominal arm's twin whose measured frame sits at ``tool`` [m] on the last link."""
    exact, _ = perturbed_twin(nominal, np.random.default_rng(3))
    text = exact.urdf_xml.replace(
        "</robot>",
        '<link name="marker"/><joint name="marker_joint" type="fixed"><parent link="l4"/>'
        f'<child link="marker"/><origin xyz="{tool[0]} {tool[1]} {tool[2]}" rpy="0.1 -0.2 0.3"/>'
        "</joint></robot>",
    )
    return fp.Robot.from_urdf_string(text, frame="marker")


@pytest.mark.parametrize("measure", ["pose", "position"])
def test_a_frame_on_the_last_moving_joint_takes_a_tool_correction_as_a_new_frame(measure, tmp_path):
    nominal = fp.Robot.from_urdf_string(_chain(), frame="l4")  # the last joint's own link
    exact = _exact_with_tool(nominal, (0.03, -0.02, 0.05))
    q = excitation_poses(nominal, 30, rng=np.random.default_rng(4), measure=measure)
    X = np.array([exact.pose12(qk) for qk in q])
    result = quiet_calibrate(nominal, q, X if measure == "pose" else X[:, 9:])
    assert result.identifiable
    assert result.frame == "l4_calibrated"
    calibrated = result.robot()
    assert calibrated.frame == "l4_calibrated" and calibrated.joint_names == nominal.joint_names
    errors = result.error_against(exact, _test_q(nominal))
    assert errors["position_max"] <= RECOVERY_TOL
    if measure == "pose":
        assert errors["orientation_max"] <= RECOVERY_TOL
    # The file is the model: loaded with its new frame it predicts what the result does.
    loaded = CalibrationResult.load(result.save(tmp_path / "cal.json"))
    assert loaded.frame == "l4_calibrated"
    again = fp.Robot.from_urdf_string(loaded.urdf(), frame=loaded.frame)
    qt = _test_q(nominal, seed=7)
    gap = [np.abs(again.pose12(k) - calibrated.pose12(k)).max() for k in qt]
    assert max(gap) <= RECOVERY_TOL


def test_the_added_frame_takes_a_name_the_urdf_does_not_have():
    taken = '<link name="l4_calibrated"/><joint name="x" type="fixed"><parent link="l4"/>' + (
        '<child link="l4_calibrated"/></joint>'
    )
    nominal = fp.Robot.from_urdf_string(_chain(extra=taken), frame="l4")
    exact = _exact_with_tool(fp.Robot.from_urdf_string(_chain(), frame="l4"), (0.0, 0.01, 0.0))
    q = excitation_poses(nominal, 20, rng=np.random.default_rng(5))
    result = quiet_calibrate(nominal, q, np.array([exact.pose12(qk) for qk in q]))
    assert result.frame == "l4_calibrated_"
    assert result.robot().frame == "l4_calibrated_"
    assert result.error_against(exact, _test_q(nominal))["position_max"] <= RECOVERY_TOL


def test_a_frame_carried_by_a_fixed_joint_keeps_its_name():
    nominal = fp.Robot.from_urdf_string(_chain(tool=(0.1, 0.0, 0.05)), frame="tool")
    exact, _ = perturbed_twin(nominal, np.random.default_rng(6))
    q = excitation_poses(nominal, 20, rng=np.random.default_rng(6))
    result = quiet_calibrate(nominal, q, np.array([exact.pose12(qk) for qk in q]))
    assert result.frame == "tool" and "tool_calibrated" not in result.urdf()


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
    result = quiet_calibrate(bravo, q, X)
    assert result.identifiable and result.converged
    assert result.after.summary()["position_max"] <= RECOVERY_TOL
    assert result.error_against(exact, _test_q(bravo))["position_max"] <= RECOVERY_TOL


def test_cli_calibrates_so100_with_the_default_groups(tmp_path, capsys):
    out = tmp_path / "so100_calibrated.urdf"
    argv = ["calibrate", "--robot", "so100", "--excite", "30", "--perturb-seed", "0"]
    code, stdout, err = run_cli([*argv, "-o", out, "--json"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["frame"] == "gripper_calibrated" and summary["identifiable"]
    assert summary["against_exact"]["position_max"] <= RECOVERY_TOL
    robot = fp.Robot.from_urdf(out, frame=summary["frame"])
    assert robot.nq == 5
    code, stdout, err = run_cli([*argv, "-o", out], capsys)
    assert code == 0 and f"fpik track --urdf {out} --frame gripper_calibrated" in stdout, err
