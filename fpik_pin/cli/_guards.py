"""The guards ``fpik track`` takes for a real sensor: the Tracker's, passed to ``track``.

Each maps to one of :func:`fpik_pin.tracking.guards.check_guards`' options, which checks the
values (the flags only parse them). ``--max-command-step`` is ``max_step`` (``--max-step`` is
the secant's trust radius).
"""

from __future__ import annotations

import argparse
from typing import Any

from fpik_pin.cli._options import float_list, nonnegative_int, positive_float
from fpik_pin.exceptions import ParameterError
from fpik_pin.robot import Robot
from fpik_pin.tracking.guards import check_guards

#: Each guard's flag (its destination: ``guard_`` and the guard's name).
FLAGS: dict[str, str] = {
    "max_step": "--max-command-step",
    "max_lost": "--max-lost",
    "repeated": "--drop-repeated",
    "max_innovation": "--max-innovation",
    "max_position_error": "--max-position-error",
    "max_orientation_error": "--max-orientation-error",
    "max_model_residual": "--max-model-residual",
}


def add_guard_options(p: argparse.ArgumentParser) -> None:
    """The guard flags, each off by default (see docs/real-arm.md)."""
    g = p.add_argument_group("guards for a real arm (each off by default; see docs/real-arm.md)")
    g.add_argument(
        "--max-command-step",
        dest="guard_max_step",
        type=float_list,
        metavar="RAD[,RAD...]",
        help="largest change of a joint between two commands [rad or m]: one value, or one "
        "per joint",
    )
    g.add_argument(
        "--max-lost",
        dest="guard_max_lost",
        type=nonnegative_int,
        metavar="N",
        help="stop the run when more than N readings in a row are lost",
    )
    g.add_argument(
        "--drop-repeated",
        dest="guard_repeated",
        action="store_const",
        const="drop",
        default="accept",
        help="count a reading equal, bit for bit, to the last one while the command moved as "
        "lost (a sensor slower than the loop)",
    )
    g.add_argument(
        "--max-innovation",
        dest="guard_max_innovation",
        type=positive_float,
        metavar="M",
        help="drop a reading whose position jumped by more than M [m] beyond what the arm "
        "can move between two readings (a marker swap)",
    )
    g.add_argument(
        "--max-position-error",
        dest="guard_max_position_error",
        type=positive_float,
        metavar="M",
        help="stop the run when a reading's position error passes M [m] (set it above the "
        "start's error)",
    )
    g.add_argument(
        "--max-orientation-error",
        dest="guard_max_orientation_error",
        type=positive_float,
        metavar="RAD",
        help="stop the run when a reading's orientation error passes RAD [rad] (< pi)",
    )
    g.add_argument(
        "--max-model-residual",
        dest="guard_max_model_residual",
        type=positive_float,
        metavar="M",
        help="stop the run when a reading lies more than M [m] from the model's tool position "
        "at its joint values (a sensor that drifted; for a calibrated model)",
    )


def guard_options(args: argparse.Namespace, robot: Robot) -> dict[str, Any]:
    """The guards given, as ``track``'s keyword arguments, checked for ``robot``.

    Raises:
        ParameterError: A value the guard's rule refuses, naming its flag.
    """
    guards = {name: getattr(args, f"guard_{name}") for name in FLAGS}
    step = guards["max_step"]
    if step is not None and len(step) == 1:
        guards["max_step"] = step[0]
    try:
        check_guards(robot, **guards)
    except ParameterError as exc:
        text = str(exc)
        for name, flag in FLAGS.items():
            if text.startswith(name):
                # A flag left out is the library's None: not a value to offer on the CLI.
                text = flag + text[len(name) :].replace(" must be None, ", " must be ", 1)
        raise ParameterError(text) from None
    return guards


__all__ = ["FLAGS", "add_guard_options", "guard_options"]
