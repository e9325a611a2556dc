"""Tracking results in a browser: meshcat scenes, live or as a self-contained page.

A :class:`~fpik_pin.tracking.TrackResult` is shown as

* the real arm animated through q(s): the plant's exact model when it can be rebuilt from
  ``result.plant["robot"]`` (e.g. ``"paper:exact"``), else the nominal model;
* optionally a translucent grey "ghost": the nominal model at the same q, i.e. where the
  model believes the arm and its tool are;
* the target path (blue) and the measured tool path (green) as lines;
* the target and the measured tool frames as RGB triads (x red, y green, z blue; the target's
  is the longer, translucent one).

Arms without meshes (the paper's arms) are drawn as simple geometry: orange cylinders between
consecutive joint origins, the joint axes as short purple arrows and a red tool marker. URDF
arms with visual meshes show their meshes through Pinocchio's ``MeshcatVisualizer``.

:func:`show` builds the scene in a live meshcat server (localhost); :func:`write_html` writes
the same scene as one HTML file that plays offline (meshcat's static export inlines the
three.js bundle and every command). On load the camera frames the arm and both paths.

meshcat 0.3.2's orbit controls always aim at the world origin, whatever the transform of
``/Cameras/default``; so the scene is placed under the node ``/meshcat/fpik``, translated by
minus the centre of the scene's bounding box (the grid and the axes are moved with it), and the
camera is put at :func:`camera_view`'s eye relative to that centre.

This is the only module of fpik_pin that imports meshcat or ``pinocchio.visualize``.
"""

from __future__ import annotations

import contextlib
import html
import io
import logging
import math
import os
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

with warnings.catch_warnings():
    # meshcat 0.3.2 imports pyzmq's deprecated zmq.eventloop.ioloop; nothing to act on.
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation

from fpik_pin import atomic
from fpik_pin.exceptions import FpikError, ResultFileError
from fpik_pin.paper_arms import paper_arm
from fpik_pin.pose import position_of, rotation_of
from fpik_pin.robot import Robot
from fpik_pin.tracking import TrackResult

_LOG = logging.getLogger(__name__)

#: Colours (0xRRGGBB). The arm's orange is what the browser test looks for in the screenshot.
ARM_COLOR = 0xFF7F0E
GHOST_COLOR = 0x9E9E9E
AXIS_COLOR = 0x9467BD
TOOL_COLOR = 0xD62728
TARGET_PATH_COLOR = 0x1F77B4
MEASURED_PATH_COLOR = 0x2CA02C
_TRIAD_COLORS = (0xE41A1C, 0x4DAF4A, 0x377EB8)

#: Opacity of the ghost (nominal model) geometry.
GHOST_OPACITY = 0.35

#: Default cap on animation frames: grid points are subsampled evenly down to this many.
MAX_FRAMES = 200

#: meshcat's default camera: vertical field of view [deg].
CAMERA_FOV_DEG = 75.0

#: Default viewing direction (from the scene's centre towards the eye), world coordinates.
VIEW_DIRECTION = (0.9, -1.6, 0.9)

#: Root node of everything this module draws (under meshcat's ``/meshcat``).
ROOT = "fpik"

# Path lines keep at most this many vertices.
_MAX_PATH_POINTS = 2000


# ---------------------------------------------------------------------------- camera framing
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
        ValueError: No finite point, or a zero direction.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        raise ValueError("camera_view needs at least one finite point")
    d = np.asarray(direction, dtype=float)
    if not np.linalg.norm(d) > 0:
        raise ValueError("camera_view direction must be non-zero")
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


# ---------------------------------------------------------------------------- small geometry
def _y_aligned(direction: np.ndarray) -> np.ndarray:
    """A rotation whose y axis is ``direction`` (meshcat's cylinders lie along y)."""
    y = np.asarray(direction, dtype=float)
    y = y / np.linalg.norm(y)
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    return np.column_stack([x, y, z])


def _homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def _translation(v: Sequence[float], scale: float = 1.0) -> np.ndarray:
    T = np.diag([scale, scale, scale, 1.0])
    T[:3, 3] = v
    return T


def _material(color: int, opacity: float = 1.0) -> mg.MeshLambertMaterial:
    return mg.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)


class _StickFigure:
    """A robot drawn as cylinders between joint origins, joint-axis arrows and a tool ball."""

    def __init__(
        self,
        robot: Robot,
        node: str,
        *,
        radius: float,
        color: int,
        opacity: float = 1.0,
        axes: bool = True,
        tool_color: int = TOOL_COLOR,
    ):
        self.robot = robot
        self.node = node
        self.radius = radius
        self.color = color
        self.opacity = opacity
        self.axes = axes
        self.tool_color = tool_color
        pts = robot.joint_positions(robot.neutral())
        lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        # Joint origins and the tool are rigidly attached to one link each: lengths are
        # constant in q. Coincident origins (length ~0) get no cylinder.
        self.links = [(i, float(n)) for i, n in enumerate(lengths) if n > 1e-6 * max(1.0, radius)]

    def add(self, vis: meshcat.Visualizer) -> None:
        """Sends the static geometry (objects and their local offsets)."""
        r = self.radius
        mat = _material(self.color, self.opacity)
        for i, length in self.links:
            vis[f"{self.node}/link_{i}"].set_object(mg.Cylinder(length, r), mat)
        for j in range(self.robot.nq):
            vis[f"{self.node}/joint_{j}"].set_object(mg.Sphere(1.6 * r), mat)
            if self.axes:
                arrow = f"{self.node}/axis_{j}"
                amat = _material(AXIS_COLOR, self.opacity)
                shaft, head = 6.0 * r, 2.5 * r
                vis[f"{arrow}/shaft"].set_object(mg.Cylinder(shaft, 0.35 * r), amat)
                vis[f"{arrow}/shaft"].set_transform(_translation([0.0, shaft / 2, 0.0]))
                cone = mg.Cylinder(head, radiusTop=0.0, radiusBottom=0.9 * r)
                vis[f"{arrow}/head"].set_object(cone, amat)
                vis[f"{arrow}/head"].set_transform(_translation([0.0, shaft + head / 2, 0.0]))
        vis[f"{self.node}/tool"].set_object(
            mg.Sphere(2.0 * r), _material(self.tool_color, self.opacity)
        )

    def transforms(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Node name -> world transform (4x4, no scale) at configuration ``q``."""
        pts = self.robot.joint_positions(q)
        out: dict[str, np.ndarray] = {}
        for i, _length in self.links:
            a, b = pts[i], pts[i + 1]
            out[f"{self.node}/link_{i}"] = _homogeneous(_y_aligned(b - a), 0.5 * (a + b))
        if self.axes:
            for j, axis in enumerate(self.robot.joint_axes(q)):
                out[f"{self.node}/axis_{j}"] = _homogeneous(_y_aligned(axis), pts[j])
        eye = np.eye(3)
        for j in range(self.robot.nq):
            out[f"{self.node}/joint_{j}"] = _homogeneous(eye, pts[j])
        out[f"{self.node}/tool"] = _homogeneous(eye, pts[-1])
        return out


class _MeshFigure:
    """A robot drawn with its URDF visual meshes through Pinocchio's MeshcatVisualizer."""

    def __init__(self, robot: Robot, node: str, geometry: pin.GeometryModel):
        self.robot = robot
        self.node = node
        self.geometry = geometry
        self.data = robot.model.createData()
        self.geometry_data = pin.GeometryData(geometry)
        self.viz = None

    def add(self, vis: meshcat.Visualizer) -> None:
        """Loads the meshes into the viewer at the neutral configuration."""
        from pinocchio.visualize import MeshcatVisualizer

        self.viz = MeshcatVisualizer(self.robot.model, None, self.geometry)
        with contextlib.redirect_stdout(io.StringIO()):
            self.viz.initViewer(viewer=vis)
            self.viz.loadViewerModel(rootNodeName=self.node)
        self.viz.display(self.robot.pinocchio_configuration(self.robot.neutral()))

    def transforms(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Node name -> world transform of every visual (the mesh scale stays in the node)."""
        model = self.robot.model
        pin.forwardKinematics(model, self.data, self.robot.pinocchio_configuration(q))
        pin.updateGeometryPlacements(model, self.data, self.geometry, self.geometry_data)
        return {
            f"{self.node}/visuals/{g.name}": self.geometry_data.oMg[i].homogeneous
            for i, g in enumerate(self.geometry.geometryObjects)
        }


def _mesh_geometry(robot: Robot) -> pin.GeometryModel | None:
    """The robot's visual geometry when every visual is a mesh file that exists, else None."""
    if not robot.urdf_xml or "<mesh" not in robot.urdf_xml:
        return None
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            geometry = pin.buildGeomFromUrdfString(
                robot.model,
                robot.urdf_xml,
                pin.GeometryType.VISUAL,
                package_dirs=robot.package_dirs,
            )
    except Exception as exc:  # Pinocchio raises ValueError / RuntimeError for missing meshes
        _LOG.info("%s: meshes not loadable (%s); drawing simple geometry", robot.name, exc)
        return None
    objects = list(geometry.geometryObjects)
    if not objects or not all(o.meshPath and os.path.isfile(o.meshPath) for o in objects):
        return None
    return geometry


class _Triad:
    """Three thin cylinders along a frame's x, y and z axes."""

    def __init__(self, node: str, length: float, radius: float, opacity: float = 1.0):
        self.node, self.length, self.radius, self.opacity = node, length, radius, opacity

    def add(self, vis: meshcat.Visualizer) -> None:
        """Sends the three arms as children of the triad's node."""
        L = self.length
        offsets = (
            _homogeneous(_y_aligned([1.0, 0.0, 0.0]), [L / 2, 0.0, 0.0]),
            _homogeneous(np.eye(3), [0.0, L / 2, 0.0]),
            _homogeneous(_y_aligned([0.0, 0.0, 1.0]), [0.0, 0.0, L / 2]),
        )
        for name, color, T in zip("xyz", _TRIAD_COLORS, offsets, strict=True):
            vis[f"{self.node}/{name}"].set_object(
                mg.Cylinder(L, self.radius), _material(color, self.opacity)
            )
            vis[f"{self.node}/{name}"].set_transform(T)


def _add_path(vis: meshcat.Visualizer, node: str, points: np.ndarray, color: int, size: float):
    """A tool path as a 1-pixel line through dots of ``size`` [m] (WebGL lines are thin)."""
    pts = points[np.all(np.isfinite(points), axis=1)]
    if len(pts) == 0:
        return
    if len(pts) > _MAX_PATH_POINTS:
        pts = pts[np.unique(np.linspace(0, len(pts) - 1, _MAX_PATH_POINTS).round().astype(int))]
    position = pts.T.astype(np.float32)
    vis[f"{node}/line"].set_object(
        mg.Line(mg.PointsGeometry(position), mg.LineBasicMaterial(color=color))
    )
    rgb = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255], np.float32) / 255.0
    colors = np.repeat(rgb[:, None], position.shape[1], axis=1)
    vis[f"{node}/dots"].set_object(
        mg.Points(mg.PointsGeometry(position, color=colors), mg.PointsMaterial(size=size))
    )


def _forward_fill(poses: np.ndarray) -> np.ndarray:
    """Rows with non-finite entries (lost measurements) replaced by the previous good row."""
    out = np.array(poses, dtype=float, copy=True)
    good = np.all(np.isfinite(out), axis=1)
    if not good.any():
        return out
    last = out[np.argmax(good)]
    for k in range(len(out)):
        if good[k]:
            last = out[k]
        else:
            out[k] = last
    return out


# ---------------------------------------------------------------------------- robots of a result
def robot_from_source(source: str, frame: str | None = None) -> Robot:
    """Rebuilds a robot from a result's ``source`` string.

    Args:
        source: ``"paper:nominal"``, ``"paper:exact"``, ``"example-robot-data:<name>"`` or a
            URDF file path.
        frame: The end-effector frame (ignored for the paper arms, whose frame is ``tool``).

    Returns:
        The robot.

    Raises:
        FpikError: Unknown paper variant or robot name, missing or bad URDF, unknown frame.
    """
    if source.startswith("paper:"):
        return paper_arm(source.removeprefix("paper:"))  # type: ignore[arg-type]
    if source.startswith("example-robot-data:"):
        return Robot.from_example_robot_data(source.removeprefix("example-robot-data:"), frame)
    return Robot.from_urdf(source, frame=frame)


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
        robot = robot_from_source(source, meta.get("frame"))
    check_result_robot(result, robot)
    if real_robot is None:
        plant = result.plant or {}
        source = plant.get("robot")
        if isinstance(source, str) and source and source != robot.source:
            try:
                real_robot = robot_from_source(source, plant.get("frame") or robot.frame)
                check_result_robot(result, real_robot, what="plant's robot")
            except FpikError as exc:
                _LOG.warning("not drawing the real arm %s: %s", source, exc)
                real_robot = None
    else:
        check_result_robot(result, real_robot, what="real robot")
    if real_robot is not None and real_robot.source == robot.source:
        real_robot = None
    return robot, real_robot


# ---------------------------------------------------------------------------- the scene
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
    """
    if n <= 0:
        return np.zeros(0, dtype=int)
    if max_frames < 1:
        raise ValueError(f"max_frames must be >= 1, got {max_frames}")
    count = min(n, max_frames)
    return np.unique(np.linspace(0, n - 1, count).round().astype(int))


def _figure(robot: Robot, node: str, radius: float, *, ghost: bool):
    if not ghost:
        geometry = _mesh_geometry(robot)
        if geometry is not None:
            return _MeshFigure(robot, node, geometry)
        return _StickFigure(robot, node, radius=radius, color=ARM_COLOR)
    return _StickFigure(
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
        ResultFileError: Empty result or a result for another robot.
    """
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
    lo, hi = points.min(axis=0), points.max(axis=0)
    size = max(float(np.linalg.norm(hi - lo)), 0.1)
    radius = 0.01 * size

    target, eye = camera_view(points)
    root = vis[ROOT]
    root.delete()
    root.set_transform(_translation(-target))
    grid_scale = max(1.0, math.ceil(1.5 * float(np.max(hi[:2] - lo[:2])) / 20.0))
    vis["/Grid"].set_transform(_translation(-target, grid_scale))
    vis["/Axes"].set_transform(_translation(-target, max(1.0, size / 4.0)))
    offset = eye - target
    camera = vis["/Cameras/default/rotated/<object>"]
    vis["/Cameras/default"].set_transform(np.eye(4))
    # The camera's parent frame is y-up: world (x, y, z) is (x, z, -y) there.
    camera.set_property("position", [float(offset[0]), float(offset[2]), float(-offset[1])])
    camera.set_property("far", float(max(100.0, 4.0 * np.linalg.norm(offset))))

    figures = [_figure(arm_robot, f"{ROOT}/arm", radius, ghost=False)]
    if ghost_robot is not None:
        figures.append(_figure(ghost_robot, f"{ROOT}/ghost", radius, ghost=True))
    for figure in figures:
        figure.add(vis)
    for node, poses, color in (
        ("target_path", result.targets, TARGET_PATH_COLOR),
        ("measured_path", result.measured, MEASURED_PATH_COLOR),
    ):
        _add_path(vis, f"{ROOT}/{node}", position_of(poses), color, 0.8 * radius)
    triads = {
        f"{ROOT}/target_frame": (_forward_fill(result.targets), 1.4, 0.5),
        f"{ROOT}/measured_frame": (_forward_fill(result.measured), 1.0, 1.0),
    }
    for node, (_poses, scale, opacity) in triads.items():
        _Triad(node, scale * 0.06 * size, 0.25 * radius, opacity).add(vis)

    def frame_transforms(k: int) -> Iterator[tuple[str, np.ndarray]]:
        for figure in figures:
            yield from figure.transforms(result.q[k]).items()
        for node, (poses, _scale, _opacity) in triads.items():
            if np.all(np.isfinite(poses[k])):
                yield node, _homogeneous(rotation_of(poses[k]), position_of(poses[k]))

    for name, T in frame_transforms(int(frames[0])):
        vis[name].set_transform(T)
    anim = Animation(default_framerate=fps)
    for f, k in enumerate(frames):
        with anim.at_frame(vis, f) as frame_vis:
            for name, T in frame_transforms(int(k)):
                frame_vis[name].set_transform(T)
    vis.set_animation(anim, play=play, repetitions=repetitions)
    meshes = isinstance(figures[0], _MeshFigure)
    return SceneInfo(arm_robot, ghost_robot, meshes, frames, target, eye)


def _new_visualizer() -> meshcat.Visualizer:
    """A meshcat server on localhost (a subprocess) and a client; the URL is not printed."""
    with contextlib.redirect_stdout(io.StringIO()):
        return meshcat.Visualizer()


def close(vis: meshcat.Visualizer) -> None:
    """Stops the meshcat server that :func:`show` started for ``vis`` (no-op otherwise).

    The server also stops when the Python process exits normally.
    """
    proc = getattr(vis.window, "server_proc", None)
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait()


def show(
    result: TrackResult,
    robot: Robot | None = None,
    *,
    real_robot: Robot | None = None,
    ghost: bool = True,
    viewer: meshcat.Visualizer | None = None,
    max_frames: int = MAX_FRAMES,
    fps: float = 30.0,
    repetitions: float = math.inf,
) -> meshcat.Visualizer:
    """Shows a result in a live meshcat viewer and starts its animation.

    Args:
        result: The tracking result.
        robot: The nominal model the result was computed with; by default rebuilt from the
            result's metadata.
        real_robot: The real arm drawn solid; by default rebuilt from ``result.plant`` (the
            exact model of a :class:`~fpik_pin.plant.ModelPlant`), else the nominal model.
        ghost: Also draw the nominal model, translucent, at the same q.
        viewer: An existing viewer; by default a new meshcat server is started on localhost
            (it stops when the Python process exits). Open ``viewer.url()`` in a browser.
        max_frames: At most this many animation frames.
        fps: Animation frames per second.
        repetitions: How many times the animation plays (``math.inf``: loop).

    Returns:
        The viewer.

    Raises:
        ResultFileError: Empty result, or a result for another robot than ``robot``.
    """
    vis = viewer if viewer is not None else _new_visualizer()
    try:
        build_scene(
            vis,
            result,
            robot,
            real_robot=real_robot,
            ghost=ghost,
            max_frames=max_frames,
            fps=fps,
            repetitions=repetitions,
        )
    except BaseException:
        if viewer is None:
            close(vis)
        raise
    return vis


def _legend(title: str, info: SceneInfo) -> str:
    def swatch(color: int, label: str) -> str:
        return (
            f'<div><span style="display:inline-block;width:12px;height:12px;margin-right:6px;'
            f'background:#{color:06x}"></span>{html.escape(label)}</div>'
        )

    label = "arm (real)" if info.ghost is not None else "arm"
    rows = [swatch(0xFFFFFF if info.meshes else ARM_COLOR, label)]
    if info.ghost is not None:
        rows.append(swatch(GHOST_COLOR, "nominal model (ghost)"))
    rows += [
        swatch(TARGET_PATH_COLOR, "target path"),
        swatch(MEASURED_PATH_COLOR, "measured tool path"),
    ]
    return (
        '<div id="fpik-legend" style="position:absolute;left:8px;top:8px;padding:6px 8px;'
        "background:rgba(255,255,255,0.8);font:12px sans-serif;border-radius:4px;"
        f'pointer-events:none"><b>{html.escape(title)}</b>{"".join(rows)}</div>'
    )


def static_page(
    result: TrackResult,
    robot: Robot | None = None,
    *,
    real_robot: Robot | None = None,
    ghost: bool = True,
    max_frames: int = MAX_FRAMES,
    fps: float = 30.0,
    title: str | None = None,
) -> str:
    """The self-contained HTML page of a result (see :func:`write_html`)."""
    vis = _new_visualizer()
    try:
        info = build_scene(
            vis,
            result,
            robot,
            real_robot=real_robot,
            ghost=ghost,
            max_frames=max_frames,
            fps=fps,
        )
        page = vis.static_html()
    finally:
        close(vis)
    name = title or str((result.meta or {}).get("scenario") or (info.ghost or info.arm).name)
    legend = _legend(f"fpik_pin: {name}", info)
    page = page.replace("<title>MeshCat</title>", f"<title>{html.escape(name)}</title>", 1)
    head, sep, tail = page.rpartition("</body>")
    return head + legend + sep + tail if sep else page + legend


def write_html(
    result: TrackResult,
    robot: Robot | None,
    path: str | Path,
    *,
    real_robot: Robot | None = None,
    ghost: bool = True,
    max_frames: int = MAX_FRAMES,
    fps: float = 30.0,
    title: str | None = None,
) -> Path:
    """Writes a result as one HTML page that plays in a browser with no server and no network.

    The page is meshcat's static export (three.js and every scene command inlined) plus a
    small legend; the animation loops. A meshcat server runs on localhost while the page is
    built and is stopped afterwards. The file is written atomically (temp file + rename).

    Args:
        result: The tracking result.
        robot: The nominal model the result was computed with, or None to rebuild it from
            the result's metadata (``result.robot["source"]``).
        path: The HTML file to write (parent directories are created).
        real_robot: The real arm drawn solid; by default the plant's exact model when
            ``result.plant["robot"]`` names one (e.g. ``"paper:exact"``), else ``robot``.
        ghost: Also draw the nominal model, translucent, at the same q.
        max_frames: At most this many animation frames (about 4 kB each for an 8-joint arm).
        fps: Animation frames per second.
        title: The page title (default: the scenario name in ``result.meta`` or the robot).

    Returns:
        The path written.

    Raises:
        ResultFileError: Empty result, or a result for another robot than ``robot``.
        OSError: The file cannot be written.
    """
    page = static_page(
        result,
        robot,
        real_robot=real_robot,
        ghost=ghost,
        max_frames=max_frames,
        fps=fps,
        title=title,
    )
    return atomic.write_text(path, page)


__all__ = [
    "ARM_COLOR",
    "MAX_FRAMES",
    "SceneInfo",
    "animation_frames",
    "build_scene",
    "camera_view",
    "check_result_robot",
    "close",
    "result_robots",
    "robot_from_source",
    "scene_points",
    "show",
    "static_page",
    "write_html",
]
