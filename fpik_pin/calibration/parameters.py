"""The calibration model: what can be corrected and how the measured pose depends on it.

A parameter is one direction of one correction twist (Pinocchio's Motion order: linear [m],
then angular [rad]):

* ``placements``: each chain joint's placement in its parent gets exp6(x_i), x_i in R^6, acting
  before the joint's motion (``<joint>.tx`` ... ``<joint>.rz``, in the joint's frame);
* ``offsets``: a joint zero offset, x_i along the joint's own motion (``<joint>.offset``);
  a special case of a placement correction (it commutes with the joint's motion);
* ``tool``: the end-effector frame's placement in its parent joint gets exp6(x_t)
  (``tool.tx`` ... ``tool.rz``, in the frame's own axes);
* ``base``: the sensor measures B T(q), B = exp6(x_b), the robot base in the sensor's frame
  (``base.tx`` ... ``base.rz``): registration of e.g. a motion-capture system.

The prediction's derivative is exact: a change δ of a parameter moves the measured frame by
the twist Ad(T⁻¹ A_i) Jexp6(x_i) d δ, with A_i where the correction acts (see
:func:`fpik_pin.robot.chain_placements`) and Jexp6 the right Jacobian of exp6.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from fpik_pin import checks
from fpik_pin.exceptions import ParameterError
from fpik_pin.robot import Robot, chain_placements, joint_motion_subspaces

#: The parameter groups :func:`fpik_pin.calibrate` accepts.
GROUPS = ("placements", "offsets", "tool", "base")
#: Default groups: everything a URDF's kinematics can express, without base registration.
DEFAULT_GROUPS = ("placements", "tool")
#: Names of a twist's six components: translation [m], rotation [rad].
COMPONENTS = ("tx", "ty", "tz", "rx", "ry", "rz")


@dataclass(frozen=True)
class ParameterSpec:
    """One calibration parameter.

    Attributes:
        name: E.g. ``panda_joint3.ry``, ``tool.tz``, ``base.rx``, ``joint2.offset``.
        group: One of :data:`GROUPS`.
        joint: Chain index of the joint it corrects (0-based), -1 for tool and base.
        direction: Unit twist (6,) the parameter scales, in the corrected frame.
        unit: ``"m"`` or ``"rad"``.
    """

    name: str
    group: str
    joint: int
    direction: tuple[float, ...]
    unit: str


def check_groups(groups: Iterable[str] | str) -> tuple[str, ...]:
    """Validates a parameter set (a comma string or names).

    Raises:
        ParameterError: Unknown or no group.
    """
    if isinstance(groups, str):
        groups = [g.strip() for g in groups.split(",") if g.strip()]
    if not isinstance(groups, (list, tuple, set, frozenset)) or not all(
        isinstance(g, str) for g in groups
    ):
        shown = " ".join(repr(groups).split())[:60]
        raise ParameterError(f"params must be group names or a comma string, got {shown}")
    out = tuple(dict.fromkeys(groups))
    unknown = [g for g in out if g not in GROUPS]
    if unknown or not out:
        s = "s" if len(unknown) > 1 else ""
        what = (
            f"unknown parameter group{s} {', '.join(map(repr, unknown))}"
            if unknown
            else "no parameters asked"
        )
        raise ParameterError(f"{what}; groups: {', '.join(GROUPS)}")
    return out


def check_prior(value: Any) -> tuple[float, float] | None:
    """Validates ``prior``: None or (shift std [m], turn std [rad]), two numbers > 0.

    Raises:
        ParameterError: Anything else.
    """
    if value is None:
        return None
    return checks.positive_pair("prior", value, "None or (shift [m], turn [rad]) stds")


class Parameterization:
    """The parameters of a robot for a set of groups, and the model they define.

    Args:
        robot: The nominal model.
        groups: Which of :data:`GROUPS` to include.
    """

    def __init__(self, robot: Robot, groups: Iterable[str] | str = DEFAULT_GROUPS):
        self.robot = robot
        self.groups = check_groups(groups)
        self.motion = joint_motion_subspaces(robot)
        specs: list[ParameterSpec] = []
        eye = np.eye(6)
        units = ("m",) * 3 + ("rad",) * 3
        if "base" in self.groups:
            specs += [
                ParameterSpec(f"base.{c}", "base", -1, tuple(eye[k]), units[k])
                for k, c in enumerate(COMPONENTS)
            ]
        for i, joint in enumerate(robot.joint_names):
            if "placements" in self.groups:
                specs += [
                    ParameterSpec(f"{joint}.{c}", "placements", i, tuple(eye[k]), units[k])
                    for k, c in enumerate(COMPONENTS)
                ]
            if "offsets" in self.groups:
                unit = "m" if robot.joint_types[i] == "prismatic" else "rad"
                specs.append(
                    ParameterSpec(f"{joint}.offset", "offsets", i, tuple(self.motion[i]), unit)
                )
        if "tool" in self.groups:
            specs += [
                ParameterSpec(f"tool.{c}", "tool", -1, tuple(eye[k]), units[k])
                for k, c in enumerate(COMPONENTS)
            ]
        self.specs = specs
        self.names = [s.name for s in specs]
        self._D = np.array([s.direction for s in specs]).reshape(-1, 6)  # (P, 6)
        self._group = np.array([s.group for s in specs])
        self._joint = np.array([s.joint for s in specs], dtype=int)

    def __len__(self) -> int:
        return len(self.specs)

    def priority(self) -> list[list[int]]:
        """Column groups in the order the base-parameter selection prefers them.

        Base first (it absorbs what is redundant between the sensor and the first joint),
        then the joints from base to tip (each keeps its own zero offset), then the tool.
        """
        out = []
        if "base" in self.groups:
            out.append([k for k, s in enumerate(self.specs) if s.group == "base"])
        for i in range(self.robot.nq):
            cols = [k for k, s in enumerate(self.specs) if s.joint == i]
            if cols:
                out.append(cols)
        if "tool" in self.groups:
            out.append([k for k, s in enumerate(self.specs) if s.group == "tool"])
        return out

    def prior_weights(self, prior: tuple[float, float] | None) -> np.ndarray | None:
        """Inverse prior stds per parameter (P,) from (shift std [m], turn std [rad]).

        Every parameter in m gets the first, every one in rad the second; the base
        registration none (0: the sensor's frame may be anywhere). None gives None.
        """
        if prior is None:
            return None
        shift, turn = prior
        return np.array([
            0.0 if spec.group == "base" else 1.0 / (shift if spec.unit == "m" else turn)
            for spec in self.specs
        ])  # fmt: skip

    def corrections(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(joint twists (nq, 6), tool twist (6,), base twist (6,)) of parameters p."""
        p = np.asarray(p, dtype=float)
        joints = np.zeros((self.robot.nq, 6))
        on_joint = self._joint >= 0
        np.add.at(joints, self._joint[on_joint], p[on_joint, None] * self._D[on_joint])
        tool = (p[:, None] * self._D)[self._group == "tool"].sum(axis=0)
        base = (p[:, None] * self._D)[self._group == "base"].sum(axis=0)
        return joints, tool, base

    def predict(self, p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measured frame's rotations (N, 3, 3) and positions (N, 3) [m] at q (N, nq)."""
        joints, tool, base = self.corrections(p)
        _, T = chain_placements(self.robot, q, joints, tool)
        return _apply_base(base, T[:, :3, :3], T[:, :3, 3])

    def predict_with_jacobian(
        self, p: np.ndarray, q: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The prediction and its derivative.

        Returns:
            (R (N, 3, 3), pos (N, 3), D (N, 6, P)): D[k, :3, j] is d pos / d p_j [m per unit],
            D[k, 3:, j] the rotation's change as a world-frame angle vector (R ← exp(δθ) R).
        """
        joints, tool, base = self.corrections(p)
        A, T = chain_placements(self.robot, q, joints, tool)
        RT, pT = T[:, :3, :3], T[:, :3, 3]
        N, P = len(q), len(self)
        D = np.zeros((N, 6, P))
        targets = [("base", -1, base), ("tool", -1, tool)]
        targets += [("joint", i, joints[i]) for i in range(self.robot.nq)]
        for kind, i, x in targets:
            if kind == "joint":
                cols = np.flatnonzero(self._joint == i)
            else:
                cols = np.flatnonzero(self._group == kind)
            if not len(cols):
                continue
            V = _right_jacobian(x) @ self._D[cols].T  # (6, m) local twists
            if kind == "tool":
                D[:, :3, cols] = RT @ V[:3]
                D[:, 3:, cols] = RT @ V[3:]
                continue
            if kind == "base":
                w = np.broadcast_to(V[3:], (N, 3, len(cols)))
                lin = V[:3] + np.cross(w, pT[:, :, None], axis=1)
            else:
                RA, pA = A[:, i, :3, :3], A[:, i, :3, 3]
                w = RA @ V[3:]
                lin = RA @ V[:3] + np.cross(w, (pT - pA)[:, :, None], axis=1)
            D[:, :3, cols] = lin
            D[:, 3:, cols] = w
        RB = pin.exp3(base[3:]) if np.any(base) else None
        R, pos = _apply_base(base, RT, pT)
        if RB is not None:
            D[:, :3] = np.einsum("ij,njk->nik", RB, D[:, :3])
            D[:, 3:] = np.einsum("ij,njk->nik", RB, D[:, 3:])
        return R, pos, D


def _right_jacobian(x: np.ndarray) -> np.ndarray:
    """Jexp6(x): exp6(x + δ) = exp6(x) exp6(Jexp6(x) δ) to first order."""
    if not np.any(x):
        return np.eye(6)
    return pin.Jexp6(pin.Motion(np.asarray(x, dtype=float)))


def _apply_base(base: np.ndarray, R: np.ndarray, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if not np.any(base):
        return R, pos
    B = pin.exp6(pin.Motion(base))
    return (
        np.einsum("ij,njk->nik", B.rotation, R),
        pos @ B.rotation.T + B.translation,
    )


__all__ = [
    "COMPONENTS",
    "DEFAULT_GROUPS",
    "GROUPS",
    "ParameterSpec",
    "Parameterization",
    "check_groups",
    "check_prior",
]
