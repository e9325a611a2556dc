"""The standalone page: a result's scene as one HTML file that plays offline."""

from __future__ import annotations

import html
from pathlib import Path

from fpik_pin import atomic
from fpik_pin.robot import Robot
from fpik_pin.tracking import TrackResult
from fpik_pin.viz.figures import ARM_COLOR, GHOST_COLOR, MEASURED_PATH_COLOR, TARGET_PATH_COLOR
from fpik_pin.viz.live import close, new_visualizer
from fpik_pin.viz.scene import MAX_FRAMES, SceneInfo, build_scene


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
    vis = new_visualizer()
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


__all__ = ["static_page", "write_html"]
