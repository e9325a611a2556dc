"""Bounds from a chain's link lengths: how far its end-effector frame reaches and moves.

Both come from the distances between successive joint origins and the frame (rigid, so the
same at every q) plus the travel of the prismatic joints, not from the model's directions:
they hold for any arm whose links are no longer than these.
"""

from __future__ import annotations

import numpy as np

from fpik_pin.robot.model import Robot


def _segments_and_travel(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, its segment and its travel [m].

    The segment: the distance from its origin to the next joint's (the last joint's: to the
    frame) at q = 0. The travel: its largest |q| if it is prismatic (inf unbounded), else 0.
    """
    points = robot.joint_positions(robot.neutral())
    segments = np.linalg.norm(np.diff(points, axis=0), axis=1)
    travel = np.array([
        max(abs(lo), abs(hi)) if kind == "prismatic" else 0.0
        for kind, lo, hi in zip(robot.joint_types, robot.lower, robot.upper, strict=True)
    ])  # fmt: skip
    return segments, travel


def reach(robot: Robot) -> float:
    """An upper bound [m] of the end-effector frame's distance from the first joint's origin.

    The chain's length: the segments between successive joint origins and the frame, plus the
    largest travel of each prismatic joint (inf when one is unbounded).
    """
    segments, travel = _segments_and_travel(robot)
    return float(segments.sum() + travel.sum())


def lever_arms(robot: Robot) -> np.ndarray:
    """Per joint, the most the frame moves per unit of that joint's motion [m/rad or m/m].

    A revolute joint's: the chain's length from its origin to the frame (the segments and the
    prismatic travel beyond it), which bounds the frame's distance from its axis at any q. A
    prismatic joint's: 1. So between any q0 and q1, the frame moves at most
    ``|q1 - q0| @ lever_arms(robot)`` (along the straight path between them).
    """
    segments, travel = _segments_and_travel(robot)
    beyond = np.cumsum(segments[::-1])[::-1] + np.cumsum(travel[::-1])[::-1] - travel
    prismatic = np.array([kind == "prismatic" for kind in robot.joint_types])
    return np.where(prismatic, 1.0, beyond)


__all__ = ["lever_arms", "reach"]
