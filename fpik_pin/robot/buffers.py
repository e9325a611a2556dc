"""Pinocchio data with live result views, for the compiled loops that read results in place."""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin

from fpik_pin.chain import CONTINUOUS


class KinematicsBuffers:
    """One Pinocchio data of a robot, for compiled loops that read results in place.

    The fused loops of :mod:`fpik_pin.tracking` hand these arrays to the kernels by address;
    the bound calls keep every Pinocchio call in this module. The calls take Pinocchio's own
    configuration: on a robot without continuous joints that is fpik_pin's q itself; on one
    with them, :attr:`q` filled by a kernel through :attr:`q_map` (a continuous joint's angle
    as its cos and sin). The arrays are the data's own memory (Eigen, column-major), or this
    object's: they stay valid as long as this object lives.

    Attributes:
        J: Joint Jacobians in the world frame at its origin, (6, nv), filled by ``jacobians``.
        joint_R: Rotation (3, 3) of the frame's parent joint in the world, filled by both
            ``forward`` and ``jacobians``.
        joint_p: Position [m] (3,) of the frame's parent joint, filled likewise.
        offset: The frame's fixed placement in its parent joint, pose12 (12,): the frame's
            pose is the parent joint's placement composed with it.
        q: Pinocchio's configuration, (model.nq,), the neutral one until a caller fills it.
        q_map: Where each of fpik_pin's joint coordinates goes in :attr:`q`, int64 (nv,):
            index i for a revolute or prismatic joint (q[i] = angle or length), -1 - i for a
            continuous one (q[i], q[i + 1] = cos, sin of the angle [rad]).
        continuous: Whether a joint is continuous (then :attr:`q` is not fpik_pin's q).
    """

    def __init__(self, model: pin.Model, data: pin.Data, frame_id: int):
        self._model, self._data, self._fid = model, data, frame_id
        # Pinocchio hands one joint's J over as (6,): a (6, 1) view of the same memory.
        self.J = data.J.reshape(6, model.nv)
        joint = data.oMi[model.frames[frame_id].parentJoint]
        self.joint_R = joint.rotation
        self.joint_p = joint.translation
        self.offset = _frame_offset(model, frame_id)
        self.q = np.ascontiguousarray(pin.neutral(model), dtype=np.float64)
        self.q_map = configuration_map(model)
        self.continuous = bool(np.any(self.q_map < 0))
        # Bound Pinocchio calls: partial objects cost no Python frame in the hot loops.
        #: forward(q): forward kinematics into the data.
        self.forward = functools.partial(pin.forwardKinematics, model, data)
        #: jacobians(q): forward kinematics and the joint Jacobians (J).
        self.jacobians = functools.partial(pin.computeJointJacobians, model, data)


def configuration_map(model: pin.Model) -> np.ndarray:
    """Where each velocity coordinate's joint sits in Pinocchio's q (see ``q_map`` above)."""
    out = np.empty(model.nv, dtype=np.int64)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nv == 0:
            continue
        iq = joint.idx_q
        out[joint.idx_v] = -1 - iq if joint.shortname() in CONTINUOUS else iq
    return out


def _frame_offset(model: pin.Model, frame_id: int) -> np.ndarray:
    """The frame's placement in its parent joint as pose12 (rotation row-major, then [m])."""
    placement = model.frames[frame_id].placement
    return np.concatenate((placement.rotation.reshape(9), placement.translation))


__all__ = ["KinematicsBuffers", "configuration_map"]
