"""The corrected URDF: calibration corrections written into joint ``<origin>`` elements.

Each chain joint's origin becomes origin · exp6(x_i); the fixed joint that carries the
end-effector frame's link (the tool) gets origin · exp6(x_t). Nothing is written into
``<calibration>`` tags (drivers ignore them). The document is edited in place with lxml, so
meshes, limits, inertias, mimic joints, transmissions, comments and everything else stay as
they were. Numbers are written with 17 significant digits and the rotation as URDF rpy
(R = Rz(yaw) Ry(pitch) Rx(roll)), so the file loads back to the corrected model to rounding.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from lxml import etree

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
        tool_correction: (6,) twist of the end-effector frame, or None.
        comment: A comment put first in the document (e.g. where the calibration came from).

    Raises:
        ParameterError: A non-zero tool correction but no fixed joint carries the frame.
        URDFError: A chain joint that the URDF text does not have.
    """
    root = _document(robot)
    joints = _joints(root)
    for i, name in enumerate(robot.joint_names):
        x = np.asarray(joint_corrections[i], dtype=float)
        if not np.any(x):
            continue
        joint = _urdf_joint(joints, name)
        if joint is None:
            raise URDFError(f'joint "{name}" of {robot.name} is not in its URDF text')
        _set_origin(joint, _origin(joint) * pin.exp6(x))
    if tool_correction is not None and np.any(tool_correction):
        name = tool_joint(robot)
        if name is None:
            raise ParameterError(
                f'frame "{robot.frame}" of {robot.name} is not carried by a fixed joint; a tool '
                "correction has nowhere to go (calibrate without the tool group)"
            )
        joint = joints[name]
        _set_origin(joint, _origin(joint) * pin.exp6(np.asarray(tool_correction, dtype=float)))
    if comment:
        node = etree.Comment(f" {comment} ")
        node.tail = "\n"
        root.insert(0, node)
    text = etree.tostring(root, encoding="unicode")
    return '<?xml version="1.0" encoding="utf-8"?>\n' + text + "\n"


__all__ = ["corrected_urdf", "tool_joint"]
