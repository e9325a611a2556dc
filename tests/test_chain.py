"""From URDF text to the chain model: default frame, locked branches, unsupported joints."""

from __future__ import annotations

import pytest
from lxml import etree

import fpik_pin as fp
from fpik_pin.catalog import example_robot_data_urdf
from fpik_pin.chain import build_chain
from fpik_pin.exceptions import FrameNotFoundError, UnsupportedJointError
from tests.helpers import chain_urdf

TWO_JOINTS = [("revolute", [0, 0, 0.3], [0, 0, 1]), ("revolute", [0, 0, 0.3], [0, 1, 0])]


def test_default_frame_is_chain_tip_before_fingers():
    robot = fp.Robot.from_urdf(example_robot_data_urdf("panda")[0])
    assert robot.frame == "panda_hand_tcp"
    assert robot.nq == 7  # the fingers are locked
    robot = fp.Robot.from_urdf(example_robot_data_urdf("ur5")[0])
    assert robot.frame == "tool0"


def test_mimic_on_chain_is_rejected_off_chain_is_locked():
    chain = [("revolute", [0, 0, 0.3], [0, 0, 1]), ("revolute", [0, 0, 0.3], [0, 1, 0])]
    with pytest.raises(UnsupportedJointError, match='mimic joint on the chain to "tool"'):
        fp.Robot.from_urdf_string(chain_urdf(chain, tool=[0, 0, 0.1], mimic={1: 0}))
    # Frame on the first link: the mimic joint is off the chain and gets locked.
    robot = fp.Robot.from_urdf_string(chain_urdf(chain, tool=[0, 0, 0.1], mimic={1: 0}), frame="l1")
    assert robot.nq == 1


@pytest.mark.parametrize("jtype", ["floating", "planar"])
def test_floating_and_planar_joints_are_rejected(jtype):
    chain = [(jtype, [0, 0, 0], [0, 0, 1]), ("revolute", [0, 0, 0.3], [0, 1, 0])]
    with pytest.raises(UnsupportedJointError, match=r'supported: revolute.*make it type="fixed"'):
        fp.Robot.from_urdf_string(chain_urdf(chain, tool=[0, 0, 0.1]))


def test_no_movable_joint_is_rejected():
    with pytest.raises(UnsupportedJointError, match="no movable joint"):
        fp.Robot.from_urdf_string(chain_urdf([], tool=[0, 0, 0.1]))


def test_build_chain_reports_the_frame_and_whether_it_was_chosen():
    xml = chain_urdf(TWO_JOINTS, tool=[0, 0, 0.1], name="two")
    tip = build_chain(xml, None, "<test>")
    assert (tip.frame, tip.frame_was_default, tip.name) == ("tool", True, "two")
    assert tip.model.nv == 2 and tip.full_model.nv == 2
    first = build_chain(xml, "l1", "<test>")
    assert (first.frame, first.frame_was_default) == ("l1", False)
    assert first.model.nv == 1 and first.full_model.nv == 2  # j2 does not move l1: locked
    with pytest.raises(FrameNotFoundError, match=r'"l9" not found; frames: .*tool'):
        build_chain(xml, "l9", "<test>")


def test_a_frame_on_the_base_is_rejected():
    with pytest.raises(UnsupportedJointError, match="not moved by any joint"):
        fp.Robot.from_urdf_string(chain_urdf(TWO_JOINTS, tool=[0, 0, 0.1]), frame="base")


@pytest.mark.parametrize("waist", [False, True])
def test_two_arms_need_a_frame_and_the_error_names_their_tips(waist):
    root = etree.fromstring(chain_urdf(TWO_JOINTS, tool=[0, 0, 0.1]).encode())
    for element in list(root):  # a second copy of the arm on the same base: l1 -> r_l1 ...
        if element.tag in ("link", "joint") and element.get("name") != "base":
            copy = etree.fromstring(etree.tostring(element))
            for node in copy.iter():
                for key in ("name", "link"):
                    if node.get(key) and node.get(key) != "base":
                        node.set(key, "r_" + node.get(key))
            root.append(copy)
    where = "at its root"
    if waist:  # one joint below both arms: its chain alone (1 joint) was the silent default
        root.append(etree.fromstring('<link name="world"/>'))
        root.append(etree.fromstring(
            '<joint name="waist" type="revolute"><parent link="world"/><child link="base"/>'
            '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        ))  # fmt: skip
        where = 'after joint "waist"'
    xml = etree.tostring(root, encoding="unicode")
    with pytest.raises(UnsupportedJointError, match=f"{where} into 2 arms.*tool, r_tool"):
        build_chain(xml, None, "<test>")
    right = build_chain(xml, "r_tool", "<test>")
    assert right.model.nv == 2 + waist and right.full_model.nv == 4 + waist


def test_one_arm_beside_a_one_joint_branch_at_the_base_is_the_chain():
    root = etree.fromstring(chain_urdf(TWO_JOINTS, tool=[0, 0, 0.1]).encode())
    root.append(etree.fromstring('<link name="camera"/>'))
    root.append(etree.fromstring(
        '<joint name="pan" type="continuous"><parent link="base"/><child link="camera"/>'
        '<axis xyz="0 0 1"/></joint>'
    ))  # fmt: skip
    chain = build_chain(etree.tostring(root, encoding="unicode"), None, "<test>")
    assert chain.frame == "tool" and chain.model.nv == 2  # the pan joint is locked
