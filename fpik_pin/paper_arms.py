"""The paper's redundant 8-DoF arm: its tables as data, a URDF generator, and ``paper_arm()``.

The chain is eq. (3.12): ``[r; 1] = H1(q1) ... H8(q8) [r_tool; 1]`` with
``H_i(q_i) = [[O(e_i, q_i), r_i], [0, 1]]``. In URDF terms joint i is revolute, its origin is
the translation r_i (no rotation) and its axis is e_i; a fixed joint puts the frame ``tool`` at
r_tool on the last link. At q = 0 every link frame is aligned with the workshop frame, so the
tables' columns are both local and world vectors.

Nominal ("canonical") model: axes Ĕ (3.13), shifts Ř (3.14) with Ľ = (1.0, 1.5, 2.0) m, tool
(2.5, 2.5, 2.5) m. Exact model: axes e_i = O1(φ1) O2(φ2) O3(φ3) ĕ_i with Table 1's angles
(listed there as "2 × value"), shifts R (3.15) with L = (1.2, 1.8, 2.2) m, tool (2.6, 2.4, 2.3) m.

The paper gives no joint limits; the URDFs use revolute joints with wide limits
(±:data:`JOINT_LIMIT` rad) rather than ``continuous`` joints, which Pinocchio would store as
two numbers each.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin
import yourdfpy

from fpik_pin import atomic
from fpik_pin.exceptions import ParameterError
from fpik_pin.robot import Robot

Variant = Literal["nominal", "exact"]
VARIANTS: tuple[str, ...] = ("nominal", "exact")

_S2 = 1.0 / np.sqrt(2.0)
_S3 = 1.0 / np.sqrt(3.0)

#: Ĕ (3.13): nominal joint axes, one column per joint.
E_NOMINAL = np.array(
    [
        [0.0, 0.0, 0.0, _S2, _S2, 0.0, _S3, _S3],
        [0.0, 1.0, 1.0, 0.0, 0.0, 1.0, _S3, -_S3],
        [1.0, 0.0, 0.0, -_S2, _S2, 0.0, _S3, _S3],
    ]
)

#: Ľ1, Ľ2, Ľ3 [m] of (3.14) and L1, L2, L3 [m] of (3.15).
LENGTHS_NOMINAL = (1.0, 1.5, 2.0)
LENGTHS_EXACT = (1.2, 1.8, 2.2)

#: Table 1: rotation angles [rad] (φ1 about X1, φ2 about X2, φ3 about X3) per joint axis,
#: already doubled ("2 × 0.10" is stored as 0.20).
TABLE1_ANGLES = 2.0 * np.array(
    [
        [0.10, 0.09, 0.08],
        [0.02, 0.02, 0.00],
        [0.02, 0.03, 0.07],
        [0.08, 0.06, 0.04],
        [0.05, 0.01, 0.07],
        [0.03, 0.01, 0.06],
        [0.06, 0.06, 0.08],
        [0.04, 0.01, 0.10],
    ]
)

#: Tool vectors r̃ [m] in the last link's frame.
TOOL_NOMINAL = np.array([2.5, 2.5, 2.5])
TOOL_EXACT = np.array([2.6, 2.4, 2.3])

#: The URDFs' joint limits [rad]: the paper has none.
JOINT_LIMIT = 100.0

ROBOTS_DIR = Path(__file__).resolve().parent.parent / "robots"


def shift_matrix(lengths: tuple[float, float, float]) -> np.ndarray:
    """The shift matrix of (3.14) / (3.15) for the given (L1, L2, L3) [m], shape (3, 8)."""
    L1, L2, L3 = lengths
    return np.array(
        [
            [0.0, L1, L1, L1, L3, L3, L1, L3],
            [0.0, 0.0, 0.0, 0.0, 0.0, L3, -L2, L2],
            [L1, 0.0, 0.0, L2, L3, 0.0, L3, -L1],
        ]
    )


def exact_axes() -> np.ndarray:
    """The exact axes e_i = O1(φ1) O2(φ2) O3(φ3) ĕ_i (Table 1), shape (3, 8), unit columns."""
    cols = []
    for i in range(8):
        phi1, phi2, phi3 = TABLE1_ANGLES[i]
        rot = (
            pin.exp3(np.array([phi1, 0.0, 0.0]))
            @ pin.exp3(np.array([0.0, phi2, 0.0]))
            @ pin.exp3(np.array([0.0, 0.0, phi3]))
        )
        axis = rot @ E_NOMINAL[:, i]
        cols.append(axis / np.linalg.norm(axis))
    return np.array(cols).T


def arm_tables(variant: Variant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (axes, shifts, tool) of one variant: shapes (3, 8), (3, 8), (3,).

    Raises:
        ParameterError: ``variant`` is neither "nominal" nor "exact".
    """
    if variant == "nominal":
        return E_NOMINAL.copy(), shift_matrix(LENGTHS_NOMINAL), TOOL_NOMINAL.copy()
    if variant == "exact":
        return exact_axes(), shift_matrix(LENGTHS_EXACT), TOOL_EXACT.copy()
    raise ParameterError(f'paper arm variant "{variant}" unknown; variants: nominal, exact')


def _translation(xyz: np.ndarray) -> np.ndarray:
    return pin.SE3(np.eye(3), np.asarray(xyz, dtype=float)).homogeneous


def arm_urdf(variant: Variant) -> yourdfpy.URDF:
    """The paper arm as a yourdfpy URDF object (no geometry: the paper has none)."""
    axes, shifts, tool = arm_tables(variant)
    links = [yourdfpy.Link(name="base_link")]
    joints = []
    parent = "base_link"
    for i in range(8):
        child = f"link{i + 1}"
        links.append(yourdfpy.Link(name=child))
        joints.append(
            yourdfpy.Joint(
                name=f"joint{i + 1}",
                type="revolute",
                parent=parent,
                child=child,
                origin=_translation(shifts[:, i]),
                axis=axes[:, i].copy(),
                limit=yourdfpy.Limit(
                    effort=100.0, velocity=10.0, lower=-JOINT_LIMIT, upper=JOINT_LIMIT
                ),
            )
        )
        parent = child
    links.append(yourdfpy.Link(name="tool"))
    joints.append(
        yourdfpy.Joint(
            name="tool_joint",
            type="fixed",
            parent=parent,
            child="tool",
            origin=_translation(tool),
        )
    )
    robot = yourdfpy.Robot(name=f"fpik_paper_8dof_{variant}", links=links, joints=joints)
    return yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)


def arm_urdf_string(variant: Variant) -> str:
    """The paper arm's URDF text, exactly as committed in ``robots/8dof_<variant>.urdf``."""
    buffer = io.BytesIO()
    # write_xml returns an lxml tree; serialize it ourselves for a stable byte layout.
    tree = arm_urdf(variant).write_xml()
    tree.write(buffer, xml_declaration=True, pretty_print=True, encoding="utf-8")
    return buffer.getvalue().decode("utf-8")


def write_arm_urdfs(directory: str | Path = ROBOTS_DIR) -> list[Path]:
    """Writes ``8dof_nominal.urdf`` and ``8dof_exact.urdf`` into ``directory``, both or neither.

    Returns:
        The written paths.

    Raises:
        OutputError: A file cannot be written (nothing is changed then).
    """
    directory = Path(directory)
    paths = [directory / f"8dof_{variant}.urdf" for variant in VARIANTS]
    with atomic.file_set(paths) as tmps:
        for variant, tmp in zip(VARIANTS, tmps, strict=True):
            atomic.write_text(tmp, arm_urdf_string(variant))
    return paths


def paper_arm(variant: Variant = "nominal", frame: str = "tool") -> Robot:
    """The paper's 8-DoF arm as a :class:`Robot`, by default with end-effector frame ``tool``.

    Args:
        variant: ``"nominal"`` (the model the solver knows) or ``"exact"`` (the real arm).
        frame: The end-effector frame (``tool``, the paper's; or a link such as ``link5``).

    Returns:
        The robot, built from the same URDF text as ``robots/8dof_<variant>.urdf``, with
        ``source == "paper:<variant>"``.

    Raises:
        ParameterError: ``variant`` is neither "nominal" nor "exact".
        FrameNotFoundError: ``frame`` is not a frame of the arm (the message lists them).
    """
    xml = arm_urdf_string(variant)
    robot = Robot.from_urdf_string(xml, frame=frame, source=f"paper:{variant}")
    robot.name = f"paper_{variant}"
    return robot


__all__ = [
    "E_NOMINAL",
    "JOINT_LIMIT",
    "LENGTHS_EXACT",
    "LENGTHS_NOMINAL",
    "TABLE1_ANGLES",
    "TOOL_EXACT",
    "TOOL_NOMINAL",
    "arm_tables",
    "arm_urdf",
    "arm_urdf_string",
    "exact_axes",
    "paper_arm",
    "shift_matrix",
    "write_arm_urdfs",
]
