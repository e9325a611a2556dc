"""Pinocchio data with live result views, for the compiled loops that read results in place."""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin


class KinematicsBuffers:
    """One Pinocchio data of a robot, for compiled loops that read results in place.

    The fused loops of :mod:`fpik_pin.tracking` hand these arrays to the FPI kernel by
    address; the bound calls keep every Pinocchio call in this module. Their ``q`` is
    Pinocchio's own configuration (the fused loops run only on robots without continuous
    joints, where it equals fpik_pin's q). The arrays are the data's own memory (Eigen,
    column-major): they stay valid as long as this object lives.

    Attributes:
        J: Joint Jacobians in the world frame at its origin, (6, nv), filled by ``jacobians``.
        joint_R: Rotation (3, 3) of the frame's parent joint in the world, filled by both
            ``forward`` and ``jacobians``.
        joint_p: Position [m] (3,) of the frame's parent joint, filled likewise.
        offset: The frame's fixed placement in its parent joint, pose12 (12,): the frame's
            pose is the parent joint's placement composed with it.
    """

    def __init__(self, model: pin.Model, data: pin.Data, frame_id: int):
        self._model, self._data, self._fid = model, data, frame_id
        # Pinocchio hands one joint's J over as (6,): a (6, 1) view of the same memory.
        self.J = data.J.reshape(6, model.nv)
        joint = data.oMi[model.frames[frame_id].parentJoint]
        self.joint_R = joint.rotation
        self.joint_p = joint.translation
        self.offset = _frame_offset(model, frame_id)
        # Bound Pinocchio calls: partial objects cost no Python frame in the hot loops.
        #: forward(q): forward kinematics into the data.
        self.forward = functools.partial(pin.forwardKinematics, model, data)
        #: jacobians(q): forward kinematics and the joint Jacobians (J).
        self.jacobians = functools.partial(pin.computeJointJacobians, model, data)


def _frame_offset(model: pin.Model, frame_id: int) -> np.ndarray:
    """The frame's placement in its parent joint as pose12 (rotation row-major, then [m])."""
    placement = model.frames[frame_id].placement
    return np.concatenate((placement.rotation.reshape(9), placement.translation))


__all__ = ["KinematicsBuffers"]
