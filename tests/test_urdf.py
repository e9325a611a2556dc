"""URDF text: reading, parsing and the checks made before Pinocchio sees it."""

from __future__ import annotations

import re

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.exceptions import URDFError
from fpik_pin.urdf import (
    check_tree,
    distinct_joint_names,
    mesh_locator,
    parse_urdf,
    read_urdf_text,
    with_mesh_names,
)
from tests.helpers import (
    FD_TOL,
    arm_with_meshes,
    chain_urdf,
    finite_difference_jacobian,
    mesh_names,
)

TWO_JOINTS = [("revolute", [0, 0, 0.3], [0, 0, 1]), ("revolute", [0, 0, 0.3], [0, 1, 0])]


def test_missing_empty_and_malformed_urdf(tmp_path):
    with pytest.raises(URDFError, match="does not exist"):
        fp.Robot.from_urdf(tmp_path / "nope.urdf")
    empty = tmp_path / "empty.urdf"
    empty.write_text("")
    with pytest.raises(URDFError, match="empty"):
        fp.Robot.from_urdf(empty)
    broken = tmp_path / "broken.urdf"
    broken.write_text(fp.paper_arms.arm_urdf_string("nominal")[:700])
    with pytest.raises(URDFError, match=r"broken\.urdf"):
        fp.Robot.from_urdf(broken)
    notxml = tmp_path / "notxml.urdf"
    notxml.write_text("this is not xml")
    with pytest.raises(URDFError, match=r"notxml\.urdf"):
        fp.Robot.from_urdf(notxml)


def test_read_urdf_text_names_a_directory(tmp_path):
    with pytest.raises(URDFError, match="is not a file"):
        read_urdf_text(tmp_path)
    latin = tmp_path / "latin.urdf"
    latin.write_bytes(b"<robot name='\xe9'/>")
    with pytest.raises(URDFError, match="cannot be read"):
        read_urdf_text(latin)


def test_parse_urdf_wants_a_robot_root():
    with pytest.raises(URDFError, match="root element <sdf>"):
        parse_urdf("<sdf/>", "<test>")


def test_check_tree_rejects_loops_duplicates_and_dangling_links():
    xml = chain_urdf(TWO_JOINTS, tool=[0, 0, 0.1])
    check_tree(parse_urdf(xml, "<ok>"), "<ok>")  # a clean chain passes
    cases = {
        "two links": xml.replace('link name="l2"', 'link name="l1"'),
        "kinematic loop": xml.replace('<child link="l2"/>', '<child link="l1"/>'),
        "does not exist": xml.replace('<parent link="l1"/>', '<parent link="l7"/>'),
    }
    for fragment, bad in cases.items():
        with pytest.raises(URDFError, match=fragment):
            check_tree(parse_urdf(bad, "<bad>"), "<bad>")


def test_distinct_joint_names_leaves_clean_text_alone():
    xml = chain_urdf(TWO_JOINTS, tool=[0, 0, 0.1])
    assert distinct_joint_names(xml, parse_urdf(xml, "<t>"), "<t>") is xml


def test_a_joint_named_like_a_link_is_renamed_not_rejected(rng):
    xml = chain_urdf(TWO_JOINTS, tool=[0, 0, 0.1]).replace('joint name="j2"', 'joint name="l1"')
    robot = fp.Robot.from_urdf_string(xml)
    assert robot.joint_names == ["j1", "l1_joint"]
    assert robot.frame == "tool" and "l1" in robot.frame_names
    q = robot.random_configuration(rng)
    np.testing.assert_allclose(
        robot.jacobian12(q), finite_difference_jacobian(robot, q), atol=FD_TOL, rtol=0
    )
    fp.Robot.from_urdf_string(xml, frame="l1")  # the link keeps its frame name


def test_mesh_names_written_elsewhere_still_find_their_files(tmp_path):
    path = arm_with_meshes(tmp_path)
    xml = path.read_text()
    (tmp_path / "out").mkdir()
    moved = mesh_names(with_mesh_names(xml, mesh_locator([tmp_path], tmp_path / "out")))
    assert moved["base"] == "../meshes/box.stl"  # relative stays relative
    assert moved["l1"] == str((tmp_path / "pkg" / "meshes" / "box.stl").resolve())
    assert moved["l2"] == "../gone.stl"  # a missing file: still the same place
    same = mesh_names(with_mesh_names(xml, mesh_locator([tmp_path], tmp_path)))
    assert same == mesh_names(xml)  # found the same from there: kept, package:// too
    anywhere = mesh_names(with_mesh_names(xml, mesh_locator([tmp_path])))
    assert anywhere["base"] == str((tmp_path / "meshes" / "box.stl").resolve())
    assert anywhere["l2"] == "gone.stl"
    assert with_mesh_names("<robot name='r'/>", mesh_locator([tmp_path])) == "<robot name='r'/>"


@pytest.mark.parametrize(
    ("body", "found"),
    [('<xacro:property name="L" value="0.3"/>', "<xacro:property>"),
     ('<link name="${prefix}base"/>', '"${prefix}base"')],
)  # fmt: skip
def test_xacro_is_refused_with_how_to_expand_it(body, found):
    xml = f'<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="r">{body}</robot>'
    with pytest.raises(URDFError, match=r"is xacro, not URDF \(" + re.escape(found)):
        parse_urdf(xml, "<x>")
