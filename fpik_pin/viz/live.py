"""The live viewer: a meshcat server on localhost showing a result's scene."""

from __future__ import annotations

import contextlib
import io
import math

from fpik_pin.robot import Robot
from fpik_pin.tracking import TrackResult
from fpik_pin.viz._meshcat import meshcat
from fpik_pin.viz.scene import MAX_FRAMES, build_scene


def new_visualizer() -> meshcat.Visualizer:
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
    vis = viewer if viewer is not None else new_visualizer()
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


__all__ = ["close", "new_visualizer", "show"]
