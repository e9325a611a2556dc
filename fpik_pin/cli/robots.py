"""``fpik robots``: the arms ``--robot`` accepts, with their joints and default frames."""

from __future__ import annotations

import argparse
import json

from fpik_pin.catalog import EXAMPLE_ARMS, load_robot
from fpik_pin.cli import EXIT_OK, add_common, say
from fpik_pin.cli._options import PAPER_ROBOT
from fpik_pin.exceptions import FpikError

ORDER = 60

_PAPER_SOURCE = "built-in (the paper's nominal 8-DoF arm; its exact arm is the twin)"


def register(sub: argparse._SubParsersAction) -> None:
    """Adds the ``robots`` subcommand."""
    p = sub.add_parser(
        "robots",
        help="list the arms --robot accepts (example-robot-data arms that load, and paper)",
        description="Load every example-robot-data arm fpik_pin knows and list those that "
        "load, with their degrees of freedom and default end-effector frame; 'paper' is the "
        "built-in 8-DoF arm of the paper.",
    )
    p.add_argument("--json", action="store_true", help="print the list as JSON")
    add_common(p)
    p.set_defaults(handler=run)


def available_robots() -> tuple[list[dict], list[dict]]:
    """(arms that load, arms that do not), each a dict of name, dof, frame, joints, source."""
    ok, failed = [], []
    for name in (PAPER_ROBOT, *EXAMPLE_ARMS):
        try:
            robot = load_robot(name)
        except (FpikError, OSError, ValueError, RuntimeError) as exc:
            frame = EXAMPLE_ARMS[name].frame if name in EXAMPLE_ARMS else "tool"
            failed.append({"name": name, "frame": frame, "error": str(exc)})
            continue
        source = _PAPER_SOURCE if name == PAPER_ROBOT else robot.source
        ok.append(
            {
                "name": name,
                "dof": robot.nq,
                "frame": robot.frame,
                "joints": robot.joint_names,
                "source": source,
            }
        )
    return ok, failed


def run(args: argparse.Namespace) -> int:
    """Runs ``fpik robots``."""
    ok, failed = available_robots()
    if args.json:
        print(json.dumps({"robots": ok, "unavailable": failed}, indent=2))
        return EXIT_OK
    width = max(len(r["name"]) for r in [*ok, *failed, {"name": "name"}])
    say(args, f"{'name':<{width}} {'dof':>3}  default frame")
    for r in ok:
        say(args, f"{r['name']:<{width}} {r['dof']:>3}  {r['frame']}")
    for r in failed:
        say(args, f"{r['name']:<{width}}   -  does not load: {r['error']}")
    return EXIT_OK
