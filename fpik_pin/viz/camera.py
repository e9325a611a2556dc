"""Camera framing: where meshcat's perspective camera must be to see the whole scene."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from fpik_pin.exceptions import ParameterError
from fpik_pin.pose import position_of
from fpik_pin.robot import Robot
from fpik_pin.tracking import TrackResult

#: meshcat's default camera: vertical field of view [deg].
CAMERA_FOV_DEG = 75.0

#: Default viewing direction (from the scene's centre towards the eye), world coordinates.
VIEW_DIRECTION = (0.9, -1.6, 0.9)


def camera_view(
    points: np.ndarray,
    *,
    direction: Sequence[float] = VIEW_DIRECTION,
    fov_deg: float = CAMERA_FOV_DEG,
    aspect: float = 4.0 / 3.0,
    margin: float = 1.05,
    min_radius: float = 0.05,
) -> tuple[np.ndarray, np.ndarray]:
    """Where a perspective camera must be to see every point.

    The camera looks at the centre of the points' bounding box from ``direction``, far enough
    that the box's circumscribed sphere fits in the narrower of the vertical and horizontal
    fields of view.

    Args:
        points: World positions [m], shape (N, 3), N >= 1; non-finite rows are ignored.
        direction: Viewing direction from the target towards the eye (any length).
        fov_deg: Vertical field of view [deg].
        aspect: Width / height of the view.
        margin: Extra distance factor (> 1 leaves a border).
        min_radius: Smallest scene radius considered [m] (a single point still gets a view).

    Returns:
        (target, eye): the point looked at and the camera position [m], each shape (3,).

    Raises:
        ParameterError: No finite point, or a zero direction.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        raise ParameterError("camera_view needs at least one finite point")
    d = np.asarray(direction, dtype=float)
    if not np.linalg.norm(d) > 0:
        raise ParameterError("camera_view direction must be non-zero")
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    target = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), min_radius)
    half_v = math.radians(fov_deg) / 2.0
    half_h = math.atan(math.tan(half_v) * aspect)
    distance = margin * radius / math.sin(min(half_v, half_h))
    eye = target + distance * d / np.linalg.norm(d)
    return target, eye


def scene_points(result: TrackResult, robots: Sequence[Robot], frames: np.ndarray) -> np.ndarray:
    """Every point the scene shows: joint origins over the frames and both tool paths [m].

    Args:
        result: The tracking result.
        robots: The models drawn (arm, ghost).
        frames: Indices of the grid points animated.

    Returns:
        Shape (N, 3), finite rows only.
    """
    parts = [position_of(result.targets), position_of(result.measured)]
    for robot in robots:
        parts.extend(robot.joint_positions(result.q[k]) for k in frames)
    pts = np.vstack(parts)
    return pts[np.all(np.isfinite(pts), axis=1)]


__all__ = ["CAMERA_FOV_DEG", "VIEW_DIRECTION", "camera_view", "scene_points"]
