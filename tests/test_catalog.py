"""The robot catalog: one resolver from a name, a result's source or a path to a Robot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.catalog import EXAMPLE_ARMS, load_robot, robot_names
from fpik_pin.cli import main
from fpik_pin.exceptions import FrameNotFoundError, RobotNotFoundError, URDFError
from fpik_pin.paper_arms import arm_urdf_string
from fpik_pin.perturb import perturbed_twin

#: Two loads of the same model must agree this closely.
SAME_MODEL_TOL = 1e-12


def _same_kinematics(a: fp.Robot, b: fp.Robot, rng: np.random.Generator) -> None:
    assert (a.nq, a.frame, a.joint_names) == (b.nq, b.frame, b.joint_names)
    for _ in range(3):
        q = a.random_configuration(rng)
        np.testing.assert_allclose(a.pose12(q), b.pose12(q), rtol=0, atol=SAME_MODEL_TOL)


@pytest.fixture
def urdf_file(tmp_path) -> Path:
    path = tmp_path / "arm.urdf"
    path.write_text(arm_urdf_string("exact"))
    return path


def test_names_and_their_sources(rng):
    paper = load_robot("paper")
    assert paper.source == "paper:nominal" and paper.frame == "tool"
    _same_kinematics(paper, fp.paper_arm("nominal"), rng)
    assert load_robot("paper:exact").source == "paper:exact"
    panda = load_robot("panda")
    assert panda.source == "example-robot-data:panda" and panda.frame == EXAMPLE_ARMS["panda"].frame
    _same_kinematics(panda, fp.Robot.from_example_robot_data("panda"), rng)


@pytest.mark.parametrize("spec", ["paper", "paper:exact", "ur5", "example-robot-data:kinova"])
def test_a_robot_loads_again_from_its_source(spec, rng):
    robot = load_robot(spec)
    _same_kinematics(load_robot(robot.source, robot.frame), robot, rng)


def test_urdf_paths_as_strings_and_path_objects(urdf_file, rng, monkeypatch):
    by_path = load_robot(urdf_file, "tool")
    assert by_path.source == str(urdf_file)
    _same_kinematics(load_robot(by_path.source, by_path.frame), by_path, rng)
    _same_kinematics(by_path, fp.paper_arm("exact"), rng)
    monkeypatch.chdir(urdf_file.parent)
    assert load_robot("arm.urdf").nq == 8  # a bare file name is a path too
    with pytest.raises(URDFError, match="does not exist"):
        load_robot("missing.urdf")
    with pytest.raises(URDFError, match="does not exist"):
        load_robot(urdf_file.parent / "missing")


def test_frames_are_honoured_for_every_kind(urdf_file):
    assert load_robot("paper", "link5").frame == "link5"
    assert load_robot("paper:exact", "link5").nq == 5
    assert load_robot("panda", "panda_link8").frame == "panda_link8"
    assert load_robot(urdf_file, "link3").nq == 3
    for spec in ("paper", "panda", urdf_file):
        with pytest.raises(FrameNotFoundError, match='"nope" not found; frames: '):
            load_robot(spec, "nope")


@pytest.mark.parametrize("spec", ["pandaa", "paper:calibrated", "nominal", "<string>", 3])
def test_unknown_specs_list_what_is_valid(spec):
    with pytest.raises(RobotNotFoundError) as info:
        load_robot(spec)
    message = str(info.value)
    for name in ("paper", "paper:exact", "panda", "so101"):
        assert name in info.value.valid
    assert "paper:exact" in message and "URDF file" in message


def test_robots_that_exist_only_in_memory_say_so(rng):
    twin, _ = perturbed_twin(
        load_robot("panda"), rng, label=":seed1", axis_deg=1, offset_mm=1, length_pct=1, tool_mm=1
    )
    locked = load_robot("panda").with_locked_joints({"panda_joint7": 0.0})
    for robot in (twin, locked):
        with pytest.raises(RobotNotFoundError, match="cannot be rebuilt by name"):
            load_robot(robot.source)


def test_robot_names_cover_the_paper_and_every_example_arm():
    names = robot_names()
    assert names[:3] == ["paper", "paper:nominal", "paper:exact"]
    assert names[3:] == list(EXAMPLE_ARMS)


def test_unknown_example_robot_lists_arms():
    with pytest.raises(RobotNotFoundError, match="panda"):
        fp.Robot.from_example_robot_data("pandaa")
    with pytest.raises(RobotNotFoundError):
        fp.Robot.from_example_robot_data("solo12")  # a quadruped, not an arm


def test_so100_loads_with_its_gripper_frame():
    robot = fp.Robot.from_example_robot_data("so100")
    assert robot.frame == "gripper" and robot.nq == 5


@pytest.mark.parametrize(
    "argv",
    [
        ["solve", "--robot", "pandaa", "--position", "0.3,0,0.5", "--quat", "1,0,0,0"],
        ["track", "--robot", "pandaa", "--trajectory", "line:0,0,0.1", "--out", "run"],
        ["perturb", "--robot", "pandaa", "-o", "x.urdf"],
        ["view", "result.npz", "--robot", "pandaa"],
    ],
    ids=lambda argv: argv[0],
)
def test_every_command_resolves_robots_through_the_catalog(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if argv[0] == "view":
        nominal = fp.paper_arm()
        q0 = np.zeros(nominal.nq)
        result = fp.track(nominal, fp.ModelPlant(nominal), nominal.pose12(q0)[None, :], q0)
        result.save(tmp_path / "result.npz")
    assert main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert 'Robot "pandaa" not available' in err and "paper:exact" in err


def test_urdf_text_given_as_a_spec_says_how_to_load_it():
    xml = '<?xml version="1.0"?>\n<robot name="r">\n  <link name="base"/>\n</robot>\n'
    with pytest.raises(fp.RobotNotFoundError, match=r"URDF text.*from_urdf_string") as info:
        fp.load_robot(xml)
    assert "\n" not in str(info.value)  # one line, not the document


def test_each_ur_name_loads_its_own_arm(rng):
    # example-robot-data 5.0's table maps "ur3" to the UR5 loader; the name must give a UR3.
    ur3, ur3_limited, ur5 = (load_robot(n) for n in ("ur3", "ur3_limited", "ur5"))
    q = rng.uniform(ur3_limited.lower, ur3_limited.upper)
    assert np.allclose(ur3.pose12(q), ur3_limited.pose12(q), atol=SAME_MODEL_TOL)
    reach = [np.linalg.norm(r.pose12(np.zeros(6))[9:]) for r in (ur3, ur5)]
    assert reach[1] - reach[0] > 0.3  # UR5 against UR3 at the zero pose [m]
    assert load_robot(ur3.source).pose12(q) == pytest.approx(ur3.pose12(q), abs=SAME_MODEL_TOL)
