"""The scene of a tracking result: which robots, what is drawn, the camera and the animation.

A :class:`~fpik_pin.tracking.TrackResult` is shown as

* the real arm animated through q(s): the plant's exact model when it can be rebuilt from
  ``result.plant["robot"]`` (e.g. ``"paper:exact"``), else the nominal model;
* optionally a translucent grey "ghost": the nominal model at the same q, i.e. where the
  model believes the arm and its tool are;
* the target path (blue) and the measured tool path (green) as lines;
* the target and the measured tool frames as RGB triads (x red, y green, z blue; the target's
  is the longer, translucent one).

meshcat 0.3.2's orbit controls always aim at the world origin, whatever the transform of
``/Cameras/default``; so the scene is placed under the node ``/meshcat/fpik``, translated by
minus the centre of the scene's bounding box (the grid and the axes are moved with it), and the
camera is put at :func:`~fpik_pin.viz.camera.camera_view`'s eye relative to that centre.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from fpik_pin import checks
from fpik_pin.catalog import load_robot
from fpik_pin.exceptions import FpikError, ResultFileError
from fpik_pin.pose import position_of, rotation_of
from fpik_pin.robot import Robot
from fpik_pin.tracking import TrackResult
from fpik_pin.viz._meshcat import Animation, meshcat
from fpik_pin.viz.camera import camera_view, scene_points
from fpik_pin.viz.figures import (
    ARM_COLOR,
    GHOST_COLOR,
    GHOST_OPACITY,
    MEASURED_PATH_COLOR,
    TARGET_PATH_COLOR,
    MeshFigure,
    StickFigure,
    Triad,
    add_path,
    forward_fill,
    homogeneous,
    mesh_geometry,
    translation,
)

_LOG = logging.getLogger(__name__)

#: Default cap on animation frames: grid points are subsampled evenly down to this many.
MAX_FRAMES = 200
#: The fastest animation [frames per second] a scene accepts.
MAX_FPS = 1000.0

#: Root node of everything this package draws (under meshcat's ``/meshcat``).
ROOT = "fpik"


def check_result_robot(result: TrackResult, robot: Robot, *, what: str = "robot") -> None:
    """Checks that ``result`` was computed for a robot with ``robot``'s joints.

    Args:
        result: The tracking result.
        robot: The model to draw it with.
        what: How the robot is named in the error message.

    Raises:
        ResultFileError: The joint count or the joint names differ, or the arrays do not have
            one column per joint.
    """
    meta = result.robot or {}
    their = meta.get("name", "?")
    nq = meta.get("nq", result.q.shape[1] if result.q.ndim == 2 else None)
    names = meta.get("joint_names")
    if nq != robot.nq or (result.q.ndim != 2 or result.q.shape[1] != robot.nq):
        raise ResultFileError(
            f"the result is for {their} ({nq} joints), not for the {what} {robot.name} "
            f"({robot.nq} joints)"
        )
    if names is not None and list(names) != list(robot.joint_names):
        raise ResultFileError(
            f"the result is for {their} (joints {', '.join(names)}), not for the {what} "
            f"{robot.name} (joints {', '.join(robot.joint_names)})"
        )


def result_robots(
    result: TrackResult, robot: Robot | None = None, *, real_robot: Robot | None = None
) -> tuple[Robot, Robot | None]:
    """The nominal model of a result and, when it can be rebuilt, the real (exact) arm.

    Args:
        result: The tracking result.
        robot: The nominal model; by default rebuilt from ``result.robot["source"]``.
        real_robot: The real arm; by default rebuilt from ``result.plant["robot"]`` when the
            plant was a model of another robot (e.g. ``"paper:exact"``), else None.

    Returns:
        (nominal, real): ``real`` is None when unknown or the same model as ``nominal``.

    Raises:
        ResultFileError: The result has no robot description, or is for another robot than
            ``robot`` / ``real_robot``.
        FpikError: The nominal robot cannot be rebuilt (missing URDF, ...).
    """
    meta = result.robot or {}
    if robot is None:
        source = meta.get("source")
        if not isinstance(source, str) or not source:
            raise ResultFileError("the result does not say which robot it is for; give --robot")
        robot = load_robot(source, meta.get("frame"))
    check_result_robot(result, robot)
    if real_robot is None:
        plant = result.plant or {}
        source = plant.get("robot")
        text = (result.meta or {}).get("exact_urdf")
        if isinstance(source, str) and source and source != robot.source:
            try:
                if isinstance(text, str) and text:  # a twin made on the fly: its URDF text
                    real_robot = Robot.from_urdf_string(
                        text, frame=plant.get("frame") or robot.frame, source=source
                    )
                else:
                    real_robot = load_robot(source, plant.get("frame") or robot.frame)
                check_result_robot(result, real_robot, what="plant's robot")
            except FpikError as exc:
                _LOG.warning("not drawing the real arm %s: %s", source, exc)
                real_robot = None
    else:
        check_result_robot(result, real_robot, what="real robot")
    if real_robot is not None and real_robot.source == robot.source:
        real_robot = None
    return robot, real_robot


@dataclass(frozen=True)
class SceneInfo:
    """What :func:`build_scene` drew.

    Attributes:
        arm: The robot drawn solid (the real arm when known, else the nominal model).
        ghost: The nominal model drawn as a ghost, or None.
        meshes: Whether the arm is drawn with its URDF meshes (else simple geometry).
        frames: The grid-point indices animated.
        target: The scene centre the camera looks at [m], world coordinates.
        eye: The camera position [m], world coordinates.
    """

    arm: Robot
    ghost: Robot | None
    meshes: bool
    frames: np.ndarray
    target: np.ndarray
    eye: np.ndarray


def animation_frames(n: int, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Evenly spaced grid-point indices, first and last included, at most ``max_frames``.

    Args:
        n: Number of grid points.
        max_frames: The cap (>= 1).

    Returns:
        Sorted unique indices into the result's arrays.

    Raises:
        ParameterError: ``max_frames`` < 1.
    """
    if n <= 0:
        return np.zeros(0, dtype=int)
    max_frames = checks.whole("max_frames", max_frames, 1)
    count = min(n, max_frames)
    return np.unique(np.linspace(0, n - 1, count).round().astype(int))


def extent(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(lower corner, upper corner, diagonal) of the points' bounding box [m].

    The diagonal is at least 0.1 m, so that a scene of one point still has a scale.
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    return lo, hi, max(float(np.linalg.norm(hi - lo)), 0.1)


def frame_camera(vis, root: str, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points meshcat's camera at a scene so that every point is in view.

    meshcat's camera orbits the origin, so the scene under ``root`` (and the grid and axes) is
    shifted to put the points' centre there; the camera sits at
    :func:`~fpik_pin.viz.camera.camera_view`'s eye relative to it.

    Args:
        vis: The meshcat visualizer.
        root: The scene's node.
        points: World positions to keep in view [m], shape (N, 3).

    Returns:
        (target, eye) in world coordinates [m].
    """
    target, eye = camera_view(points)
    lo, hi, size = extent(points)
    vis[root].set_transform(translation(-target))
    grid_scale = max(1.0, math.ceil(1.5 * float(np.max(hi[:2] - lo[:2])) / 20.0))
    vis["/Grid"].set_transform(translation(-target, grid_scale))
    vis["/Axes"].set_transform(translation(-target, max(1.0, size / 4.0)))
    offset = eye - target
    camera = vis["/Cameras/default/rotated/<object>"]
    vis["/Cameras/default"].set_transform(np.eye(4))
    # The camera's parent frame is y-up: world (x, y, z) is (x, z, -y) there.
    camera.set_property("position", [float(offset[0]), float(offset[2]), float(-offset[1])])
    camera.set_property("far", float(max(100.0, 4.0 * np.linalg.norm(offset))))
    return target, eye


def _make_figure(robot: Robot, node: str, radius: float, *, ghost: bool):
    if not ghost:
        geometry = mesh_geometry(robot)
        if geometry is not None:
            return MeshFigure(robot, node, geometry)
        return StickFigure(robot, node, radius=radius, color=ARM_COLOR)
    return StickFigure(
        robot,
        node,
        radius=0.8 * radius,
        color=GHOST_COLOR,
        opacity=GHOST_OPACITY,
        axes=False,
        tool_color=GHOST_COLOR,
    )


def build_scene(
    vis: meshcat.Visualizer,
    result: TrackResult,
    robot: Robot | None = None,
    *,
    real_robot: Robot | None = None,
    ghost: bool = True,
    max_frames: int = MAX_FRAMES,
    fps: float = 30.0,
    repetitions: float = math.inf,
    play: bool = True,
) -> SceneInfo:
    """Draws a result into a meshcat viewer and sets its animation.

    Args:
        vis: The viewer (its ``/meshcat/fpik`` node is replaced).
        result: The tracking result.
        robot: The nominal model; see :func:`result_robots`.
        real_robot: The real arm drawn solid; see :func:`result_robots`.
        ghost: Draw the nominal model as a ghost beside the real arm (when they differ).
        max_frames: At most this many animation frames (grid points are subsampled evenly).
        fps: Animation frames per second.
        repetitions: How many times the animation plays (``math.inf``: loop).
        play: Start playing on load.

    Returns:
        What was drawn and where the camera is.

    Raises:
        ParameterError: A bad ghost, max_frames, fps (> 0, at most :data:`MAX_FPS`),
            repetitions (a number > 0 or ``math.inf``) or play.
        ResultFileError: Empty result or a result for another robot.
    """
    ghost, play = checks.flag("ghost", ghost), checks.flag("play", play)
    max_frames = checks.whole("max_frames", max_frames, 1)
    fps = checks.real("fps", fps, above=0.0, most=MAX_FPS)
    if repetitions != math.inf:
        repetitions = checks.real("repetitions", repetitions, above=0.0)
    if len(result.q) == 0:
        raise ResultFileError("the result has no grid points to show")
    nominal, real = result_robots(result, robot, real_robot=real_robot)
    arm_robot = real if real is not None else nominal
    ghost_robot = nominal if (ghost and real is not None) else None
    frames = animation_frames(len(result.q), max_frames)
    frames = frames[np.all(np.isfinite(result.q[frames]), axis=1)]  # skip diverged rows
    if len(frames) == 0:
        raise ResultFileError("the result has no finite joint positions to show")
    drawn = [arm_robot] + ([ghost_robot] if ghost_robot is not None else [])
    points = scene_points(result, drawn, frames)
    size = extent(points)[2]
    radius = 0.01 * size

    vis[ROOT].delete()
    target, eye = frame_camera(vis, ROOT, points)

    figures = [_make_figure(arm_robot, f"{ROOT}/arm", radius, ghost=False)]
    if ghost_robot is not None:
        figures.append(_make_figure(ghost_robot, f"{ROOT}/ghost", radius, ghost=True))
    for figure in figures:
        figure.add(vis)
    for node, poses, color in (
        ("target_path", result.targets, TARGET_PATH_COLOR),
        ("measured_path", result.measured, MEASURED_PATH_COLOR),
    ):
        add_path(vis, f"{ROOT}/{node}", position_of(poses), color, 0.8 * radius)
    triads = {
        f"{ROOT}/target_frame": (forward_fill(result.targets), 1.4, 0.5),
        f"{ROOT}/measured_frame": (forward_fill(result.measured), 1.0, 1.0),
    }
    for node, (_poses, scale, opacity) in triads.items():
        Triad(node, scale * 0.06 * size, 0.25 * radius, opacity).add(vis)

    def frame_transforms(k: int) -> Iterator[tuple[str, np.ndarray]]:
        for figure in figures:
            yield from figure.transforms(result.q[k]).items()
        for node, (poses, _scale, _opacity) in triads.items():
            if np.all(np.isfinite(poses[k])):
                yield node, homogeneous(rotation_of(poses[k]), position_of(poses[k]))

    for name, T in frame_transforms(int(frames[0])):
        vis[name].set_transform(T)
    anim = Animation(default_framerate=fps)
    for f, k in enumerate(frames):
        with anim.at_frame(vis, f) as frame_vis:
            for name, T in frame_transforms(int(k)):
                frame_vis[name].set_transform(T)
    vis.set_animation(anim, play=play, repetitions=repetitions)
    meshes = isinstance(figures[0], MeshFigure)
    return SceneInfo(arm_robot, ghost_robot, meshes, frames, target, eye)


__all__ = [
    "MAX_FRAMES",
    "ROOT",
    "SceneInfo",
    "animation_frames",
    "build_scene",
    "check_result_robot",
    "result_robots",
]
