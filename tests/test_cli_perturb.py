"""``fpik perturb``: exact twins from the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import fpik_pin as fp
from tests.helpers import NOMINAL, assert_bad_input, run_cli


def test_perturb_a_urdf_file(tmp_path, capsys):
    out = tmp_path / "exact.urdf"
    code, stdout, _ = run_cli(["perturb", NOMINAL, "-o", out, "--seed", "7", "--json"], capsys)
    assert code == 0
    report = json.loads(stdout)
    assert report["frame"] == "tool" and len(report["joints"]) == 8
    assert report["params"] == {
        "axis_deg": 5.0,
        "offset_mm": 5.0,
        "length_pct": 10.0,
        "tool_mm": 10.0,
    }
    twin = fp.Robot.from_urdf(out, frame="tool")
    assert report["default_frame"] == "tool"  # the chain tip: no note needed
    nominal = fp.paper_arm("nominal")
    assert twin.joint_names == nominal.joint_names
    q = np.full(8, 0.2)
    assert np.linalg.norm(twin.pose12(q)[9:] - nominal.pose12(q)[9:]) > 1e-3
    code, _, _ = run_cli(
        ["perturb", NOMINAL, "-o", tmp_path / "b.urdf", "--seed", "7", "--json"], capsys
    )
    assert code == 0 and (tmp_path / "b.urdf").read_text() == out.read_text()
    assert not list(tmp_path.glob("*.tmp"))


def test_perturb_panda_keeps_mimic_and_prints_the_changes(tmp_path, capsys):
    out = tmp_path / "panda_exact.urdf"
    code, stdout, _ = run_cli(
        [
            "perturb",
            "--robot",
            "panda",
            "-o",
            out,
            "--axis-deg",
            "1",
            "--length-pct",
            "2",
            "--offset-mm",
            "1",
            "--tool-mm",
            "3",
        ],
        capsys,
    )
    assert code == 0
    assert "panda_joint4" in stdout and "tilt [deg]" in stdout and "wrote" in stdout
    root = etree.parse(str(out)).getroot()
    mimic = root.find("joint[@name='panda_finger_joint2']/mimic")
    assert mimic is not None and mimic.get("joint") == "panda_finger_joint1"
    twin = fp.Robot.from_urdf(out, frame="panda_hand")
    assert twin.nq == 7
    # The file's own chain tip lies past the frame perturbed: the run says which --frame to give.
    assert fp.Robot.from_urdf(out).frame == "panda_hand_tcp"
    assert stdout.strip().splitlines()[-1] == (
        f'note: {out} loads with frame "panda_hand_tcp" by default; give --frame panda_hand '
        "(frame= in Python) for the frame perturbed here"
    )
    code, stdout, _ = run_cli(["perturb", "--robot", "panda", "-o", out, "--json"], capsys)
    assert json.loads(stdout)["default_frame"] == "panda_hand_tcp"
    code, stdout, _ = run_cli(["perturb", "--robot", "panda", "-o", out, "--quiet"], capsys)
    assert code == 0 and stdout == ""


def test_perturb_bad_inputs(tmp_path, capsys):
    cases = [
        (["perturb", tmp_path / "missing.urdf", "-o", tmp_path / "x.urdf"], "does not exist"),
        (["perturb", NOMINAL, "-o", tmp_path / "new" / "x.urdf", "--axis-deg", "120"], "axis_deg"),
        (["perturb", NOMINAL, "-o", tmp_path / "x.urdf", "--tool-mm", "-1"], ">= 0"),
        (["perturb", NOMINAL, "-o", tmp_path / "x.urdf", "--frame", "hand"], "hand"),
        (["perturb", "-o", tmp_path / "x.urdf"], "NOMINAL.urdf"),
        (["perturb", NOMINAL, "--robot", "panda", "-o", tmp_path / "x.urdf"], "one of them"),
        (["perturb", "--robot", "r2d2", "-o", tmp_path / "x.urdf"], "r2d2"),
        (["perturb", NOMINAL], "-o"),
    ]
    for argv, word in cases:
        assert_bad_input(argv, capsys, word)
    assert not (tmp_path / "x.urdf").exists()
    assert not (tmp_path / "new").exists()  # a failed run creates no directory either


def test_perturb_creates_the_output_directory(tmp_path, capsys):
    """The rule of every fpik output: missing parent directories are created."""
    out = tmp_path / "twins" / "x.urdf"
    code, _, _ = run_cli(["perturb", NOMINAL, "-o", out, "--quiet"], capsys)
    assert code == 0 and fp.Robot.from_urdf(out).nq == 8


def test_perturb_takes_urdf_as_track_and_calibrate_do(tmp_path, capsys):
    out = tmp_path / "twin.urdf"
    code, _, err = run_cli(["perturb", "--urdf", NOMINAL, "-o", out, "--seed", "7"], capsys)
    assert code == 0, err
    code, _, _ = run_cli(["perturb", NOMINAL, "-o", tmp_path / "b.urdf", "--seed", "7"], capsys)
    assert code == 0 and (tmp_path / "b.urdf").read_text() == out.read_text()
    assert_bad_input(["perturb", NOMINAL, "--urdf", NOMINAL, "-o", out], capsys, "one of them")


def test_perturb_never_writes_the_twin_over_its_nominal_urdf(tmp_path, capsys):
    nominal = tmp_path / "arm.urdf"
    nominal.write_text(Path(NOMINAL).read_text())
    before = nominal.read_bytes()
    (tmp_path / "sub").mkdir()
    for out in (nominal, tmp_path / "sub" / ".." / "arm.urdf"):
        assert_bad_input(["perturb", nominal, "-o", out], capsys, "arm.urdf", "nominal")
    assert nominal.read_bytes() == before


def test_a_tool_shift_for_a_frame_on_a_moving_joint_is_refused(tmp_path, capsys):
    out = tmp_path / "so100.urdf"
    assert_bad_input(
        ["perturb", "--robot", "so100", "-o", out, "--tool-mm", "5"], capsys, "tool_mm 5"
    )
    assert run_cli(["perturb", "--robot", "so100", "-o", out, "--quiet"], capsys)[0] == 0
    argv = ["calibrate", "--robot", "so100", "--perturb-seed", "0", "--excite", "20", "--quiet"]
    assert_bad_input([*argv, "--tool-mm", "5"], capsys, "no fixed joint carries frame 'gripper'")


@pytest.mark.parametrize("name", ["paper", "paper:nominal"])
def test_the_paper_arm_is_refused_with_a_way_that_needs_no_repository(tmp_path, capsys, name):
    """The message named only robots/8dof_nominal.urdf, which a pip-installed package lacks."""
    code, _, err = run_cli(["perturb", "--robot", name, "-o", tmp_path / "x.urdf"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "write_arm_urdfs(DIR)" in err and "paper:exact" in err
    from fpik_pin.paper_arms import write_arm_urdfs

    nominal, _ = write_arm_urdfs(tmp_path)  # the way it names works from an installed package
    code, _, err = run_cli(["perturb", nominal, "-o", tmp_path / "x.urdf", "--quiet"], capsys)
    assert code == 0, err
