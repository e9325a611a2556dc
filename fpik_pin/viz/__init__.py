"""Tracking results in a browser: meshcat scenes, live or as a self-contained page.

:func:`show` builds a result's scene in a live meshcat server (localhost); :func:`write_html`
writes the same scene as one HTML file that plays offline (meshcat's static export inlines the
three.js bundle and every command). On load the camera frames the arm and both paths.

The package's modules, one job each: :mod:`~fpik_pin.viz.scene` (which robots a result is
drawn with, the scene and its animation), :mod:`~fpik_pin.viz.figures` (arms, triads and
paths as meshcat objects), :mod:`~fpik_pin.viz.camera` (camera framing),
:mod:`~fpik_pin.viz.live` (the live server) and :mod:`~fpik_pin.viz.page` (the standalone
page). This is the only package of fpik_pin that imports meshcat or ``pinocchio.visualize``.
"""

from fpik_pin.catalog import load_robot
from fpik_pin.viz.camera import CAMERA_FOV_DEG, VIEW_DIRECTION, camera_view, scene_points
from fpik_pin.viz.figures import ARM_COLOR, GHOST_COLOR
from fpik_pin.viz.live import close, show
from fpik_pin.viz.page import static_page, write_html
from fpik_pin.viz.scene import (
    MAX_FRAMES,
    ROOT,
    SceneInfo,
    animation_frames,
    build_scene,
    check_result_robot,
    result_robots,
)

#: The catalog's :func:`~fpik_pin.catalog.load_robot` under the name this module used before.
robot_from_source = load_robot

__all__ = [
    "ARM_COLOR",
    "CAMERA_FOV_DEG",
    "GHOST_COLOR",
    "MAX_FRAMES",
    "ROOT",
    "VIEW_DIRECTION",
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
