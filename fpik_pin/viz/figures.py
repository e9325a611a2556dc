"""What the viewer draws: an arm as a stick figure or its meshes, frame triads, tool paths.

Arms without meshes (the paper's arms) are drawn as simple geometry: orange cylinders between
consecutive joint origins, the joint axes as short purple arrows and a red tool marker. URDF
arms with visual meshes show their meshes through Pinocchio's ``MeshcatVisualizer``. Each
figure sends its static objects once (``add``) and gives its node transforms per
configuration (``transforms``), from which the scene builds the animation.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from fpik_pin.robot import Robot
from fpik_pin.viz._meshcat import meshcat, mg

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

# Path lines keep at most this many vertices.
_MAX_PATH_POINTS = 2000


def _y_aligned(direction: np.ndarray) -> np.ndarray:
    """A rotation whose y axis is ``direction`` (meshcat's cylinders lie along y)."""
    y = np.asarray(direction, dtype=float)
    y = y / np.linalg.norm(y)
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    return np.column_stack([x, y, z])


def homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The 4x4 transform of a rotation (3, 3) and a translation [m] (3,)."""
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def translation(v: Sequence[float], scale: float = 1.0) -> np.ndarray:
    """The 4x4 transform that scales uniformly by ``scale``, then translates by ``v`` [m]."""
    T = np.diag([scale, scale, scale, 1.0])
    T[:3, 3] = v
    return T


def _material(color: int, opacity: float = 1.0) -> mg.MeshLambertMaterial:
    return mg.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)


class StickFigure:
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
        # Point j (joint origin j, the tool at j = nq) is link j's start or link j-1's end: a
        # ball hung under that link moves with it, one node fewer to move per frame.
        length = dict(self.links)
        self._balls: dict[int, tuple[str, float]] = {}
        for j in range(robot.nq + 1):
            if j in length:
                self._balls[j] = (f"{node}/link_{j}/ball", -length[j] / 2)
            elif j - 1 in length:
                self._balls[j] = (f"{node}/link_{j - 1}/ball_end", length[j - 1] / 2)

    def add(self, vis: meshcat.Visualizer) -> None:
        """Sends the static geometry (objects and their local offsets)."""
        r = self.radius
        mat = _material(self.color, self.opacity)
        for i, length in self.links:
            vis[f"{self.node}/link_{i}"].set_object(mg.Cylinder(length, r), mat)
        tool_mat = _material(self.tool_color, self.opacity)
        for j in range(self.robot.nq + 1):
            ball = mg.Sphere(2.0 * r if j == self.robot.nq else 1.6 * r)
            node, offset = self._balls.get(j, (self._ball_node(j), None))
            vis[node].set_object(ball, tool_mat if j == self.robot.nq else mat)
            if offset is not None:
                vis[node].set_transform(translation([0.0, offset, 0.0]))
        for j in range(self.robot.nq):
            if self.axes:
                arrow = f"{self.node}/axis_{j}"
                amat = _material(AXIS_COLOR, self.opacity)
                shaft, head = 6.0 * r, 2.5 * r
                vis[f"{arrow}/shaft"].set_object(mg.Cylinder(shaft, 0.35 * r), amat)
                vis[f"{arrow}/shaft"].set_transform(translation([0.0, shaft / 2, 0.0]))
                cone = mg.Cylinder(head, radiusTop=0.0, radiusBottom=0.9 * r)
                vis[f"{arrow}/head"].set_object(cone, amat)
                vis[f"{arrow}/head"].set_transform(translation([0.0, shaft + head / 2, 0.0]))

    def _ball_node(self, j: int) -> str:
        """The node of a ball on no link (its point coincides with its neighbours')."""
        return f"{self.node}/tool" if j == self.robot.nq else f"{self.node}/joint_{j}"

    def transforms(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Node name -> world transform (4x4, no scale) at configuration ``q``."""
        pts = self.robot.joint_positions(q)
        out: dict[str, np.ndarray] = {}
        for i, _length in self.links:
            a, b = pts[i], pts[i + 1]
            out[f"{self.node}/link_{i}"] = homogeneous(_y_aligned(b - a), 0.5 * (a + b))
        if self.axes:
            for j, axis in enumerate(self.robot.joint_axes(q)):
                out[f"{self.node}/axis_{j}"] = homogeneous(_y_aligned(axis), pts[j])
        eye = np.eye(3)
        for j in range(self.robot.nq + 1):
            if j not in self._balls:
                out[self._ball_node(j)] = homogeneous(eye, pts[j])
        return out


class MeshFigure:
    """A robot drawn with its URDF visual meshes through Pinocchio's MeshcatVisualizer."""

    def __init__(self, robot: Robot, node: str, geometry: pin.GeometryModel):
        self.robot = robot
        self.node = node
        self.geometry = geometry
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
        placements = self.robot.geometry_placements(self.geometry, self.geometry_data, q)
        return {
            f"{self.node}/visuals/{g.name}": T
            for g, T in zip(self.geometry.geometryObjects, placements, strict=True)
        }


def mesh_geometry(robot: Robot) -> pin.GeometryModel | None:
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
        # A warning: the user named meshes and should know why the arm is drawn without them.
        where = ", ".join(robot.package_dirs) or "no package directory"
        why = " ".join(str(exc).split()).rstrip(".")
        _LOG.warning("%s: meshes not drawn (%s; searched %s)", robot.name, why, where)
        return None
    objects = list(geometry.geometryObjects)
    missing = [o.meshPath for o in objects if not (o.meshPath and os.path.isfile(o.meshPath))]
    if not objects or missing:
        if missing:
            _LOG.warning("%s: meshes not drawn (%s not found)", robot.name, missing[0])
        return None
    return geometry


class Triad:
    """Three thin cylinders along a frame's x, y and z axes."""

    def __init__(self, node: str, length: float, radius: float, opacity: float = 1.0):
        self.node, self.length, self.radius, self.opacity = node, length, radius, opacity

    def add(self, vis: meshcat.Visualizer) -> None:
        """Sends the three arms as children of the triad's node."""
        L = self.length
        offsets = (
            homogeneous(_y_aligned([1.0, 0.0, 0.0]), [L / 2, 0.0, 0.0]),
            homogeneous(np.eye(3), [0.0, L / 2, 0.0]),
            homogeneous(_y_aligned([0.0, 0.0, 1.0]), [0.0, 0.0, L / 2]),
        )
        for name, color, T in zip("xyz", _TRIAD_COLORS, offsets, strict=True):
            vis[f"{self.node}/{name}"].set_object(
                mg.Cylinder(L, self.radius), _material(color, self.opacity)
            )
            vis[f"{self.node}/{name}"].set_transform(T)


def add_path(vis: meshcat.Visualizer, node: str, points: np.ndarray, color: int, size: float):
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


def forward_fill(poses: np.ndarray) -> np.ndarray:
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
