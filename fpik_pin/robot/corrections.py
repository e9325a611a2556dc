"""Kinematics of a chain whose joint placements and frame carry corrections (calibration).

For :mod:`fpik_pin.calibration`. A correction x (6,) in Pinocchio's Motion order (linear [m], then
angular [rad]) acts on the right: joint i's placement in its parent becomes M_i exp6(x_i),
before the joint's own motion; the frame's placement in its parent joint becomes
M_f exp6(x_f).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from fpik_pin.exceptions import ConfigurationError
from fpik_pin.robot.model import Robot


def joint_motion_subspaces(robot: Robot) -> np.ndarray:
    """Each chain joint's motion direction in its own frame, shape (nq, 6).

    Row i is the unit twist (linear, angular) joint i moves along: (0, axis) for a revolute or
    continuous joint, (axis, 0) for a prismatic one. It is the same before and after the
    joint's motion.
    """
    model = robot.model
    data = model.createData()
    q = pin.neutral(model)
    out = np.zeros((robot.nq, 6))
    for jid in range(1, model.njoints):
        J = pin.computeJointJacobian(model, data, q, jid).reshape(6, model.nv)  # LOCAL, of jid
        # (one joint: Pinocchio gives a 1-D array)
        out[jid - 1] = J[:, model.joints[jid].idx_v]
    return out


def _corrected_model(
    robot: Robot, joint_corrections: np.ndarray | None, frame_correction: np.ndarray | None
) -> pin.Model:
    model = pin.Model(robot.model)
    if joint_corrections is not None:
        for jid in range(1, model.njoints):
            x = np.asarray(joint_corrections[jid - 1], dtype=float)
            if np.any(x):
                model.jointPlacements[jid] = model.jointPlacements[jid] * pin.exp6(x)
    if frame_correction is not None and np.any(frame_correction):
        frame = model.frames[robot._fid]
        frame.placement = frame.placement * pin.exp6(np.asarray(frame_correction, dtype=float))
        model.frames[robot._fid] = frame
    return model


def corrected_robot(
    robot: Robot,
    joint_corrections: np.ndarray | None = None,
    frame_correction: np.ndarray | None = None,
) -> Robot:
    """``robot`` with corrected joint placements and frame placement (see the block comment).

    Args:
        robot: The model to correct (its URDF text is kept as is: the result is for
            kinematics; write a corrected URDF to visualize it).
        joint_corrections: (nq, 6) twists [m, rad], one per chain joint, base to tip.
        frame_correction: (6,) twist [m, rad] of the end-effector frame.

    Returns:
        A new Robot, same joints and frame.
    """
    model = _corrected_model(robot, joint_corrections, frame_correction)
    out = Robot(
        model,
        robot.frame,
        name=robot.name,
        source=f"corrected:{robot.source}",
        urdf_xml=robot.urdf_xml,
        package_dirs=robot.package_dirs,
        locked_joints=robot.locked_joints,
    )
    return out


def chain_placements(
    robot: Robot,
    q: np.ndarray,
    joint_corrections: np.ndarray | None = None,
    frame_correction: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """World placements where each correction acts, for many configurations at once.

    The placements come from Pinocchio's model (joint placements, frame placement, motion
    subspaces); the product along the chain is done in numpy for all configurations at once
    (a per-configuration Pinocchio call with its Python overhead cost 50x more). Tests
    compare it with Pinocchio's forward kinematics.

    Args:
        robot: The chain.
        q: Joint coordinates, shape (N, nq).
        joint_corrections: (nq, 6) or None; see :func:`corrected_robot`.
        frame_correction: (6,) or None.

    Returns:
        (A, T): A (N, nq, 4, 4), the world placement of joint i's frame after its corrected
        placement and before its motion (oMi[parent] M_i exp6(x_i)); T (N, 4, 4), the
        corrected end-effector frame's world placement.
    """
    model = _corrected_model(robot, joint_corrections, frame_correction)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != robot.nq or not np.isfinite(q).all():
        raise ConfigurationError(f"q must be finite, of shape (N, {robot.nq}); got {q.shape}")
    n = robot.nq
    subspaces = joint_motion_subspaces(robot)
    N = len(q)
    A = np.empty((N, n, 4, 4))
    H = np.broadcast_to(np.eye(4), (N, 4, 4))
    for i in range(n):
        jid = i + 1
        if model.parents[jid] != jid - 1:  # pragma: no cover - chain models are serial
            raise ConfigurationError(f"{robot.name} is not a serial chain")
        A[:, i] = H @ model.jointPlacements[jid].homogeneous
        v, w = subspaces[i, :3], subspaces[i, 3:]
        X = np.broadcast_to(np.eye(4), (N, 4, 4)).copy()
        if np.any(w):  # revolute: rotation about w through the joint origin (Rodrigues)
            K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
            s, c = np.sin(q[:, i]), np.cos(q[:, i])
            X[:, :3, :3] += s[:, None, None] * K + (1.0 - c)[:, None, None] * (K @ K)
        else:  # prismatic: translation along v
            X[:, :3, 3] = q[:, i, None] * v
        H = A[:, i] @ X
    T = H @ model.frames[robot._fid].placement.homogeneous
    return A, T


def generalized_gravity(robot: Robot, q: np.ndarray) -> np.ndarray:
    """The joint torques [N m or N] that hold the chain still against gravity at q, (nq,).

    Pinocchio's generalized gravity of the chain model (links off the chain, e.g. fingers,
    locked at their neutral position, count with their masses); gravity is -9.81 m/s² along
    the base frame's z.
    """
    data = robot.model.createData()
    return pin.computeGeneralizedGravity(robot.model, data, robot._to_pin(robot.check_q(q))).copy()


__all__ = ["chain_placements", "corrected_robot", "generalized_gravity", "joint_motion_subspaces"]
