"""The robot model: the only package that calls Pinocchio's kinematics.

* :mod:`~fpik_pin.robot.model`: :class:`Robot`, a serial chain with one end-effector frame
  (``pose12``, ``jacobian12``, placements).
* :mod:`~fpik_pin.robot.joints`: :class:`~fpik_pin.robot.joints.JointSpace`, the chain's
  joints as q sees them (names, types, limits; q checked, sampled, in Pinocchio's layout).
* :mod:`~fpik_pin.robot.buffers`: :class:`KinematicsBuffers`, Pinocchio data the compiled
  lane reads in place.
* :mod:`~fpik_pin.robot.corrections`: chains whose placements carry calibration corrections
  (corrected models, batched chain products, generalized gravity).
* :mod:`~fpik_pin.robot.reach`: bounds from the link lengths (how far the frame reaches, how
  far it moves per joint: :func:`~fpik_pin.robot.reach.lever_arms`).
"""

from fpik_pin.robot.buffers import KinematicsBuffers
from fpik_pin.robot.corrections import (
    chain_placements,
    corrected_robot,
    generalized_gravity,
    joint_motion_subspaces,
)
from fpik_pin.robot.model import Robot

__all__ = [
    "KinematicsBuffers",
    "Robot",
    "chain_placements",
    "corrected_robot",
    "generalized_gravity",
    "joint_motion_subspaces",
]
