"""The corrected URDF: calibration corrections written into joint ``<origin>`` elements.

Each chain joint's origin becomes origin · exp6(x_i); the fixed joint that carries the
end-effector frame's link (the tool) gets origin · exp6(x_t). A frame that no fixed joint
carries (a link moved by the last chain joint itself, e.g. so100's ``gripper``) has no origin
to take x_t: the document gets a new link ``<frame>_calibrated`` on a fixed joint
``<frame>_calibrated_joint`` from the frame's link, with origin exp6(x_t), and that is the
corrected model's end-effector frame (:func:`calibrated_frame`). Nothing is written into
``<calibration>`` tags (drivers ignore them). The document is edited in place with lxml, so
meshes, limits, inertias, mimic joints, transmissions, comments and everything else stay as
they were. Numbers are written with 17 significant digits and the rotation as URDF rpy
(R = Rz(yaw) Ry(pitch) Rx(roll)), so the file loads back to the corrected model to rounding.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from lxml import etree

from fpik_pin import checks
from fpik_pin.exceptions import ParameterError, URDFError
from fpik_pin.robot import Robot


def _document(robot: Robot) -> etree._Element:
    try:
        return etree.fromstring(
            robot.urdf_xml.encode("utf-8"), parser=etree.XMLParser(remove_comments=False)
        )
    except etree.XMLSyntaxError as exc:  # pragma: no cover - the robot was loaded from it
        raise URDFError(f"the URDF of {robot.name} cannot be parsed: {exc}") from exc


def _joints(root: etree._Element) -> dict[str, etree._Element]:
    return {j.get("name"): j for j in root.findall("joint")}


def _urdf_joint(joints: dict[str, etree._Element], name: str) -> etree._Element | None:
    if name in joints:
        return joints[name]
    # Robot renames a joint that shares its name with a link to "<name>_joint" (+ "_"s).
    base = name.rstrip("_").removesuffix("_joint")
    return joints.get(base)


def tool_joint(robot: Robot) -> str | None:
    """The fixed URDF joint whose child is the end-effector frame's link (None if none)."""
    root = _document(robot)
    links = {link.get("name") for link in root.findall("link")}
    joints = _joints(root)
    link = robot.frame if robot.frame in links else None
    if link is None and robot.frame in joints:
        if joints[robot.frame].get("type") == "fixed":
            return robot.frame
        return None
    chain = set(robot.joint_names)
    for name, joint in joints.items():
        child = joint.find("child")
        if child is not None and child.get("link") == link:
            if joint.get("type") == "fixed" and name not in chain:
                return name
            return None
    return None


#: What a frame added for the tool correction is called after: ``<frame>`` + this.
ADDED_FRAME_SUFFIX = "_calibrated"


def _frame_link(root: etree._Element, robot: Robot) -> str | None:
    """The URDF link whose frame is the end-effector frame (a link, or a moving joint's child)."""
    if robot.frame in {link.get("name") for link in root.findall("link")}:
        return robot.frame
    joint = _urdf_joint(_joints(root), robot.frame)
    child = joint.find("child") if joint is not None else None
    return child.get("link") if child is not None else None


def _added_names(root: etree._Element, robot: Robot) -> tuple[str, str]:
    """(link, joint) names of the frame a tool correction adds: unused in the document."""
    taken = {e.get("name") for e in root.iter("link", "joint")}
    link = f"{robot.frame}{ADDED_FRAME_SUFFIX}"
    while link in taken or f"{link}_joint" in taken:
        link += "_"
    return link, f"{link}_joint"


def calibrated_frame(robot: Robot, tool: bool = True) -> str:
    """The end-effector frame of the corrected URDF of ``robot``.

    Args:
        robot: The nominal model.
        tool: Whether the tool group was calibrated.

    Returns:
        ``robot.frame``, or the frame added for the tool correction when no fixed joint carries
        it (see the module).
    """
    if not tool or tool_joint(robot) is not None:
        return robot.frame
    return _added_names(_document(robot), robot)[0]


def _origin(joint: etree._Element) -> pin.SE3:
    element = joint.find("origin")
    if element is None:
        return pin.SE3.Identity()
    xyz = [float(v) for v in (element.get("xyz") or "0 0 0").split()]
    rpy = [float(v) for v in (element.get("rpy") or "0 0 0").split()]
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))


def _set_origin(joint: etree._Element, placement: pin.SE3) -> None:
    element = joint.find("origin")
    if element is None:
        element = etree.Element("origin")
        joint.insert(0, element)
        element.tail = joint.text
    rpy = pin.rpy.matrixToRpy(placement.rotation)
    element.set("xyz", " ".join(repr(float(v)) for v in placement.translation))
    element.set("rpy", " ".join(repr(float(v)) for v in rpy))


def _add_tool_frame(root: etree._Element, robot: Robot, placement: pin.SE3) -> None:
    parent = _frame_link(root, robot)
    if parent is None:
        raise ParameterError(
            f'frame "{robot.frame}" of {robot.name} is neither a link of its URDF nor carried by '
            "a joint, so a tool correction has nowhere to go (calibrate without the tool group)"
        )
    link_name, joint_name = _added_names(root, robot)
    joints = root.findall("joint")
    last = joints[-1] if joints else root[-1]
    spaces = (last.tail or "\n  ").rsplit("\n", 1)[-1]
    indent, inner = "\n" + spaces, "\n" + spaces + "  "
    link = etree.Element("link", name=link_name)
    joint = etree.Element("joint", name=joint_name, type="fixed")
    joint.text = inner
    etree.SubElement(joint, "origin").tail = inner
    etree.SubElement(joint, "parent", link=parent).tail = inner
    etree.SubElement(joint, "child", link=link_name).tail = indent
    _set_origin(joint, placement)
    link.tail, joint.tail = indent, last.tail
    last.tail = "\n" + indent
    last.addnext(link)
    link.addnext(joint)


def _twists(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    return checks.finite_array(name, value, shape, what="twists [m, rad]")


def corrected_urdf(
    robot: Robot,
    joint_corrections: np.ndarray,
    tool_correction: np.ndarray | None = None,
    *,
    comment: str = "",
) -> str:
    """The URDF text of ``robot`` with the corrections written into its joint origins.

    Args:
        robot: The nominal model (its ``urdf_xml`` is edited).
        joint_corrections: (nq, 6) twists [m, rad], base to tip (see
            :mod:`fpik_pin.calibration.parameters`).
        tool_correction: (6,) twist of the end-effector frame, or None (the tool group was
            not calibrated). Given, and no fixed joint carries the frame, the frame
            :func:`calibrated_frame` names is added (also for a zero twist: the corrected
            frame's name does not depend on the values).
        comment: A comment put first in the document (e.g. where the calibration came from).

    Raises:
        ParameterError: Corrections of the wrong shape or non-finite, or a tool correction for
            a frame that is no link of the URDF and no moving joint's child.
        URDFError: A chain joint that the URDF text does not have.
    """
    checks.robot("robot", robot)
    corrections = _twists("joint_corrections", joint_corrections, (robot.nq, 6))
    tool = None if tool_correction is None else _twists("tool_correction", tool_correction, (6,))
    root = _document(robot)
    joints = _joints(root)
    for i, name in enumerate(robot.joint_names):
        x = corrections[i]
        if not np.any(x):
            continue
        joint = _urdf_joint(joints, name)
        if joint is None:
            raise URDFError(f'joint "{name}" of {robot.name} is not in its URDF text')
        _set_origin(joint, _origin(joint) * pin.exp6(x))
    if tool is not None:
        name = tool_joint(robot)
        if name is not None:
            if np.any(tool):
                joint = joints[name]
                _set_origin(joint, _origin(joint) * pin.exp6(tool))
        else:
            _add_tool_frame(root, robot, pin.exp6(tool))
    if comment:
        node = etree.Comment(f" {comment} ")
        node.tail = "\n"
        root.insert(0, node)
    text = etree.tostring(root, encoding="unicode")
    return '<?xml version="1.0" encoding="utf-8"?>\n' + text + "\n"


__all__ = ["ADDED_FRAME_SUFFIX", "calibrated_frame", "corrected_urdf", "tool_joint"]
