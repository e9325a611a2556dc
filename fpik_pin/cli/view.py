"""``fpik view``: watch a saved tracking result in a browser (meshcat), live or as a page."""

from __future__ import annotations

import argparse
import json
import signal
import time
from pathlib import Path

from fpik_pin.catalog import load_robot
from fpik_pin.cli import add_common, say
from fpik_pin.cli._options import bounded_int, number_in, output_path
from fpik_pin.exceptions import (
    ConfigurationError,
    FpikError,
    FrameNotFoundError,
    ParameterError,
    ResultFileError,
)
from fpik_pin.robot import Robot
from fpik_pin.tracking import TrackResult

ORDER = 40
#: Bounds of the animation options (a page holds every frame: about 4 kB each).
MAX_FRAMES_CAP = 100_000
MAX_FPS = 1000.0  # = viz.scene.MAX_FPS (not imported here: meshcat loads slowly)

_STOP_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)
)


def register(sub: argparse._SubParsersAction) -> None:
    """Adds the ``view`` subcommand."""
    p = sub.add_parser(
        "view",
        help="show a tracking result in a browser (live meshcat viewer or a standalone page)",
        description=(
            "Animates the arm through a saved result's joint path, with the target and "
            "measured tool paths and, beside the real arm, the nominal model's ghost. "
            "Live: starts a meshcat server on localhost, prints its URL and waits for Ctrl-C. "
            "With --html: writes one self-contained page that plays offline."
        ),
    )
    p.add_argument("result", metavar="RESULT.npz", help="a result saved by fpik (TrackResult)")
    p.add_argument(
        "--html",
        type=output_path,
        metavar="OUT.html",
        help="write a standalone page instead of serving live",
    )
    who = p.add_mutually_exclusive_group()
    who.add_argument(
        "--robot",
        metavar="NAME",
        help="the nominal model: paper (= paper:nominal), paper:exact or an example-robot-data "
        "arm (default: the one recorded in the result)",
    )
    who.add_argument("--urdf", metavar="PATH", help="the nominal model from a URDF file")
    p.add_argument(
        "--frame", help="end-effector frame for --urdf / --robot (default: the result's frame)"
    )
    p.add_argument(
        "--exact",
        metavar="URDF",
        help="the real arm's URDF, drawn solid (default: the one the result records)",
    )
    p.add_argument(
        "--no-ghost", action="store_true", help="do not draw the nominal model beside the arm"
    )
    p.add_argument(
        "--max-frames",
        type=bounded_int(1, MAX_FRAMES_CAP),
        default=200,
        metavar="N",
        help="at most N animation frames; grid points are subsampled evenly (default 200)",
    )
    p.add_argument(
        "--fps",
        type=number_in(above=0.0, most=MAX_FPS),
        default=30.0,
        help=f"animation frames per second, at most {MAX_FPS:g} (default 30)",
    )
    p.add_argument(
        "--no-wait",
        action="store_true",
        help="live mode: stop the server and return once the scene is sent (for scripts)",
    )
    p.add_argument(
        "--json", action="store_true", help="print the page's path or the viewer's URL as JSON"
    )
    add_common(p)
    p.set_defaults(handler=run)


def _nominal(args: argparse.Namespace, result: TrackResult) -> Robot:
    """The nominal model: --urdf / --robot, else the one the result records.

    Without --frame it is the result's frame (a URDF's chain tip need not be it).

    Raises:
        ResultFileError: The recorded robot cannot be rebuilt (a URDF moved or deleted); the
            message names the options that give it.
    """
    recorded = result.robot or {}
    frame = args.frame or recorded.get("frame")
    if args.urdf or args.robot:
        spec = Path(args.urdf) if args.urdf else args.robot
        try:
            return load_robot(spec, frame=frame)
        except FrameNotFoundError:
            if args.frame:
                raise
            return load_robot(spec)  # another arm: the result check below names the mismatch
    source = recorded.get("source")
    if not isinstance(source, str) or not source:
        raise ResultFileError("the result does not say which robot it is for; give --robot")
    try:
        return load_robot(source, frame=frame)
    except FpikError as exc:
        raise ResultFileError(
            f"the result's robot cannot be rebuilt: {exc}; give the nominal model with "
            "--urdf FILE (and --frame NAME) or --robot NAME"
        ) from exc


def run(args: argparse.Namespace) -> int:
    """Loads the result, checks it against the robot and shows or writes it."""
    if args.max_frames < 1:
        raise ParameterError(f"--max-frames must be >= 1, got {args.max_frames}")
    if not args.fps > 0:
        raise ParameterError(f"--fps must be > 0, got {args.fps}")
    if args.no_wait and args.html:
        raise ParameterError(
            "--no-wait applies to the live viewer; --html writes its page and returns"
        )
    result = TrackResult.load(args.result)
    robot = _nominal(args, result)
    from fpik_pin import viz

    options = {"ghost": not args.no_ghost, "max_frames": args.max_frames, "fps": args.fps}
    if args.exact is not None:
        frame = args.frame or robot.frame
        try:
            options["real_robot"] = load_robot(Path(args.exact), frame=frame)
        except FrameNotFoundError as exc:  # as fpik track says it: which file, which frame
            raise ConfigurationError(
                f'--exact {args.exact} has no frame "{frame}" (the nominal model\'s end-effector '
                "frame); the two must describe the same arm"
            ) from exc
    # SIGTERM / SIGHUP act like Ctrl-C, so that the meshcat server (a subprocess) is stopped;
    # by default they would end fpik and leave the server running.
    previous = {sig: signal.signal(sig, _interrupt) for sig in _STOP_SIGNALS}
    try:
        if args.html:
            path = viz.write_html(result, robot, args.html, **options)
            if args.json:
                print(json.dumps({"html": str(path)}))
            else:
                say(args, f"wrote {path}")
            return 0
        return _live(args, result, robot, options)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _live(args: argparse.Namespace, result: TrackResult, robot: Robot | None, options: dict) -> int:
    """Serves the scene until Ctrl-C (or SIGTERM); the server is stopped on the way out."""
    from fpik_pin import viz

    try:
        vis = viz.show(result, robot, **options)
        try:
            # The URL is the point of live mode: printed even with --quiet.
            if args.json:
                print(json.dumps({"url": vis.url()}), flush=True)
            else:
                print(f"meshcat viewer: {vis.url()}", flush=True)
            if args.no_wait:
                return 0
            say(args, "playing; press Ctrl-C to stop the server")
            while True:
                time.sleep(1.0)
        finally:
            viz.close(vis)
    except KeyboardInterrupt:
        return 0
