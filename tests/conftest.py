"""Shared fixtures: seeded randomness, named tolerances, small URDFs written with yourdfpy."""

from __future__ import annotations

import io

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from lxml import etree

import fpik_pin as fp

#: Finite-difference step for Jacobian checks [rad or m].
FD_STEP = 1e-6
#: Max entry difference allowed between an analytic and a central-difference Jacobian.
FD_TOL = 1e-7
#: Agreement of two independent FK implementations of the same chain.
FK_TOL = 1e-12


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def nominal() -> fp.Robot:
    return fp.paper_arm("nominal")


@pytest.fixture(scope="session")
def exact() -> fp.Robot:
    return fp.paper_arm("exact")


def finite_difference_jacobian(robot: fp.Robot, q: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    cols = [(robot.pose12(q + h * e) - robot.pose12(q - h * e)) / (2 * h) for e in np.eye(robot.nq)]
    return np.array(cols).T


def chain_urdf(
    joints: list[tuple[str, np.ndarray, np.ndarray]],
    *,
    tool: np.ndarray | None = None,
    mimic: dict[int, int] | None = None,
    name: str = "test_chain",
) -> str:
    """URDF text of a serial chain: joints are (type, origin xyz, axis)."""
    links = [yourdfpy.Link(name="base")]
    ujoints = []
    parent = "base"
    for i, (jtype, xyz, axis) in enumerate(joints):
        child = f"l{i + 1}"
        links.append(yourdfpy.Link(name=child))
        limit = None
        if jtype in ("revolute", "prismatic"):
            limit = yourdfpy.Limit(effort=1.0, velocity=1.0, lower=-2.0, upper=2.0)
        m = None
        if mimic and i in mimic:
            m = yourdfpy.Mimic(joint=f"j{mimic[i] + 1}", multiplier=1.0, offset=0.0)
        ujoints.append(
            yourdfpy.Joint(
                name=f"j{i + 1}",
                type=jtype,
                parent=parent,
                child=child,
                origin=pin.SE3(np.eye(3), np.asarray(xyz, float)).homogeneous,
                axis=np.asarray(axis, float) / np.linalg.norm(axis),
                limit=limit,
                mimic=m,
            )
        )
        parent = child
    if tool is not None:
        links.append(yourdfpy.Link(name="tool"))
        ujoints.append(
            yourdfpy.Joint(
                name="tool_joint",
                type="fixed",
                parent=parent,
                child="tool",
                origin=pin.SE3(np.eye(3), np.asarray(tool, float)).homogeneous,
            )
        )
    urdf = yourdfpy.URDF(
        robot=yourdfpy.Robot(name=name, links=links, joints=ujoints),
        build_scene_graph=False,
        load_meshes=False,
    )
    tree = urdf.write_xml()
    # yourdfpy (0.0.60) does not write <mimic>; add it to the tree it produced.
    for joint in ujoints:
        if joint.mimic is not None:
            element = tree.getroot().find(f"joint[@name='{joint.name}']")
            etree.SubElement(element, "mimic", joint=joint.mimic.joint, multiplier="1", offset="0")
    buf = io.BytesIO()
    tree.write(buf, pretty_print=True)
    return buf.getvalue().decode()
