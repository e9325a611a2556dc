"""Option groups and helpers the ``fpik`` subcommands share.

Argument types for argparse (each raises ``ArgumentTypeError`` with the valid range), the
models (``--robot``, the exact twin, ``--perturb``), ``--q0`` parsing, and small output helpers
(strict JSON, progress lines). The solver options are :mod:`fpik_pin.cli._solver_options`.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.catalog import PAPER, PAPER_PREFIX, load_robot, robot_names
from fpik_pin.cli import say
from fpik_pin.exceptions import (
    ConfigurationError,
    FrameNotFoundError,
    ParameterError,
)
from fpik_pin.perturb import MAGNITUDES as PERTURB_DEFAULTS
from fpik_pin.perturb_report import PerturbReport
from fpik_pin.plant import MAX_NOISE_POSITION, MAX_NOISE_ROTATION
from fpik_pin.robot import Robot

#: The built-in paper arm's name for ``--robot`` (nominal; its exact arm is the default twin).
PAPER_ROBOT = PAPER
# The nominal paper arm's source: its default twin is the paper's exact arm.
_PAPER_NOMINAL = PAPER_PREFIX + "nominal"
_PAPER_EXACT = PAPER_PREFIX + "exact"


# ------------------------------------------------------------------------ argument types
def finite_float(text: str) -> float:
    """An argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def nonnegative_float(text: str) -> float:
    """An argparse type: a finite number >= 0."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def _int_at_least(text: str, minimum: int, maximum: int | None = None) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not an integer") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= {minimum}")
    if maximum is not None and value > maximum:
        raise argparse.ArgumentTypeError(f"{text[:40]!r} must be <= {maximum:g}")
    return value


def bounded_int(minimum: int, maximum: int):
    """An argparse type: an integer in [minimum, maximum]."""

    def parse(text: str) -> int:
        return _int_at_least(text, minimum, maximum)

    parse.__name__ = f"integer from {minimum} to {maximum:g}"
    return parse


def output_path(text: str) -> str:
    """An argparse type: a path to write, not empty (``Path("")`` is the working directory)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path names no file or directory; give one")
    return text


def number_in(
    *,
    above: float | None = None,
    least: float | None = None,
    most: float | None = None,
    below: float | None = None,
):
    """An argparse type: a finite number within the bounds, as :func:`fpik_pin.checks.within`."""
    bounds = dict(above=above, least=least, most=most, below=below)
    wanted = checks.bounds_text(**bounds)

    def parse(text: str) -> float:
        value = finite_float(text)
        if not checks.within(value, **bounds):
            raise argparse.ArgumentTypeError(f"{text[:40]!r} must be {wanted}")
        return value

    parse.__name__ = f"number {wanted}"
    return parse


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    return _int_at_least(text, 1)


def nonnegative_int(text: str) -> int:
    """An argparse type: an integer >= 0."""
    return _int_at_least(text, 0)


def float_list(text: str) -> list[float]:
    """An argparse type: one number or a comma list of finite numbers."""
    parts = [p for p in text.replace(" ", "").split(",")]
    if not parts or any(p == "" for p in parts):
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma list of numbers")
    return [finite_float(p) for p in parts]


# ------------------------------------------------------------------------ models
@dataclass
class Models:
    """The nominal model, the real arm's model and how the latter was made.

    Attributes:
        nominal: What the solver knows. exact: What the plant measures with.
        exact_kind: ``"file"``, ``"perturbed"``, ``"paper"`` or ``"nominal"`` (no model error).
        report: The perturbation report when the twin was made on the fly.
        exact_xml: The twin's URDF text when made on the fly.
    """

    nominal: Robot
    exact: Robot
    exact_kind: str
    report: PerturbReport | None = None
    exact_xml: str | None = None


def _robot_names_help() -> str:
    return ", ".join(robot_names())


def add_model_options(
    p: argparse.ArgumentParser,
    *,
    exact: bool = True,
    required: bool = True,
    nominal_flags: tuple[str, ...] = ("--nominal",),
) -> None:
    """``--nominal`` / ``--robot``, ``--frame``, and (``exact``) the exact-arm options.

    ``required=False`` lets a command check for the model itself; ``nominal_flags`` adds
    aliases of ``--nominal`` (e.g. ``--urdf``).
    """
    g = p.add_argument_group("models")
    which = g.add_mutually_exclusive_group(required=required)
    which.add_argument(
        *nominal_flags, dest="nominal", metavar="URDF", help="the nominal model's URDF file"
    )
    which.add_argument(
        "--robot",
        metavar="NAME",
        help=f"a known arm instead of --nominal: {_robot_names_help()} (see `fpik robots`)",
    )
    g.add_argument(
        "--frame",
        metavar="NAME",
        help="end-effector frame (default: the arm's flange/hand, or the URDF's chain tip)",
    )
    if not exact:
        return
    g.add_argument(
        "--exact",
        metavar="URDF",
        help="the real arm's URDF (same joints; made with `fpik perturb`, or measured)",
    )
    g.add_argument(
        "--perturb-seed",
        type=nonnegative_int,
        metavar="N",
        help="instead of --exact: make an exact twin of the nominal model on the fly with this "
        "seed (see `fpik perturb`). Without --exact and --perturb-seed the plant is the "
        "nominal model itself (for --robot paper: the paper's exact arm)",
    )
    for flag, key, unit in (
        ("--axis-deg", "axis_deg", "largest joint axis tilt [deg]"),
        ("--offset-mm", "offset_mm", "largest joint origin shift [mm]"),
        ("--length-pct", "length_pct", "largest link length change [%%]"),
        ("--tool-mm", "tool_mm", "largest tool offset shift [mm]"),
        ("--zero-deg", "zero_deg", "largest joint zero offset [deg]"),
    ):
        g.add_argument(
            flag,
            type=nonnegative_float,
            metavar="X",
            help=f"with --perturb-seed: {unit} (default {PERTURB_DEFAULTS[key]:g})",
        )
    g.add_argument(
        "--noise-position",
        type=number_in(least=0.0, most=MAX_NOISE_POSITION),
        default=0.0,
        metavar="M",
        help=f"sensor noise std of the measured position [m], <= {MAX_NOISE_POSITION:g} "
        "(default 0)",
    )
    g.add_argument(
        "--noise-rotation",
        type=number_in(least=0.0, most=MAX_NOISE_ROTATION),
        default=0.0,
        metavar="RAD",
        help="sensor noise std of the measured rotation [rad], <= pi (default 0)",
    )
    g.add_argument(
        "--noise-seed",
        type=nonnegative_int,
        metavar="N",
        help="with --noise-position / --noise-rotation: sensor noise seed >= 0 (default 0)",
    )


def _load_nominal(args: argparse.Namespace) -> Robot:
    spec = Path(args.nominal) if args.nominal is not None else args.robot
    return load_robot(spec, frame=args.frame)


def perturb_magnitudes(args: argparse.Namespace) -> dict[str, float | None]:
    """The perturbation options given, with the defaults for the rest.

    ``tool_mm`` not given stays None: perturb then shifts a tool offset by the default where
    there is one, and refuses a given one where there is none.
    """
    return {
        key: (
            getattr(args, key)
            if getattr(args, key, None) is not None or key == "tool_mm"
            else PERTURB_DEFAULTS[key]
        )
        for key in PERTURB_DEFAULTS
    }


def load_models(args: argparse.Namespace) -> Models:
    """The nominal model and the real arm's model from the model options.

    Raises:
        FpikError: Bad files, names or option combinations.
    """
    given = [k for k in PERTURB_DEFAULTS if getattr(args, k, None) is not None]
    if args.exact is not None and args.perturb_seed is not None:
        raise ParameterError("give either --exact or --perturb-seed, not both")
    if given and args.perturb_seed is None:
        flags = ", ".join("--" + k.replace("_", "-") for k in given)
        raise ParameterError(f"{flags}: perturbation options need --perturb-seed")
    nominal = _load_nominal(args)
    if args.exact is not None:
        try:
            exact = load_robot(Path(args.exact), frame=nominal.frame)
        except FrameNotFoundError as exc:
            raise ConfigurationError(
                f'exact arm {args.exact} has no frame "{nominal.frame}" (the nominal model\'s '
                "end-effector frame); the two must describe the same arm"
            ) from exc
        if exact.nq != nominal.nq or exact.joint_names != nominal.joint_names:
            raise ConfigurationError(
                f"exact arm {args.exact} has joints {', '.join(exact.joint_names)}; the nominal "
                f"model has {', '.join(nominal.joint_names)} (they must be the same)"
            )
        return Models(nominal, exact, "file")
    if args.perturb_seed is not None:
        from fpik_pin.perturb import perturbed_twin

        exact, report = perturbed_twin(
            nominal,
            np.random.default_rng(args.perturb_seed),
            label=f":seed{args.perturb_seed}",
            **perturb_magnitudes(args),
        )
        return Models(nominal, exact, "perturbed", report, exact.urdf_xml)
    if nominal.source == _PAPER_NOMINAL:
        return Models(nominal, load_robot(_PAPER_EXACT, frame=nominal.frame), "paper")
    return Models(nominal, nominal, "nominal")


def make_plant(args: argparse.Namespace, exact: Robot):
    """The ModelPlant of the real arm with the requested sensor noise."""
    from fpik_pin.plant import ModelPlant

    noisy = args.noise_position > 0 or args.noise_rotation > 0
    if args.noise_seed is not None and not noisy:
        raise ParameterError(
            "--noise-seed seeds the simulated sensor noise: use it with --noise-position / "
            "--noise-rotation"
        )
    seed = 0 if args.noise_seed is None else args.noise_seed
    return ModelPlant(
        exact,
        noise_std_position=args.noise_position,
        noise_std_rotation=args.noise_rotation,
        rng=np.random.default_rng(seed) if noisy else None,
    )


def parse_q(
    text: str | None, robot: Robot, what: str = "--q0", *, within_limits: bool = False
) -> np.ndarray | None:
    """A comma list of joint values [rad or m] for ``robot``, or None for ``home``/absent.

    Args:
        text: The option's value.
        robot: The model the values are for.
        what: How to name the option in messages.
        within_limits: Refuse values outside the joint limits (a run that clamps into them
            would jump to the limit at its first command; degrees typed for radians).

    Raises:
        ConfigurationError: Not numbers, wrong count, not finite, or outside the limits.
    """
    if text is None or text.strip().lower() == "home":
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigurationError(f"{what} {text!r} is not a comma list of numbers") from None
    if len(values) != robot.nq:
        raise ConfigurationError(f"{what} has {len(values)} values; {robot.name} has {robot.nq}")
    q = robot.check_q(np.array(values))
    if within_limits:
        _check_within_limits(q, robot, what)
    return q


def _check_within_limits(q: np.ndarray, robot: Robot, what: str) -> None:
    where = robot.outside_limits(q)
    if where is not None:
        raise ConfigurationError(
            f"{what}: {where}; give values within the limits, in rad and m, or --joint-limits "
            "ignore"
        )


# ------------------------------------------------------------------------ output helpers
def default_frame_of(path: Path) -> str | None:
    """The frame a URDF file loads with when none is given (its chain tip); None: it needs one.

    A tree with several arms has no default frame (loading it names the choices).
    """
    from fpik_pin.exceptions import FpikError
    from fpik_pin.robot import Robot

    try:
        return Robot.from_urdf(path).frame
    except FpikError:
        return None


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy values made plain and NaN / inf replaced by None (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def check_outputs_spare_inputs(
    outputs: Iterable[tuple[str, str | None]], inputs: Iterable[tuple[str, str | None]]
) -> None:
    """Refuses an output file that is one of the command's input files (before any work).

    Writing it would replace what it is computed from: a twin over its nominal URDF, a
    calibrated model over the measurements or the model it corrects.

    Args:
        outputs: (option, path or None) of each output file.
        inputs: (what, path or None) of each input file, e.g. ``("--data", "poses.csv")``.

    Raises:
        ParameterError: An output and an input are one file (links followed).
    """
    existing = [(what, Path(p)) for what, p in inputs if p and Path(p).is_file()]
    for flag, out in outputs:
        if not out or not Path(out).is_file():
            continue
        for what, src in existing:
            with contextlib.suppress(OSError):
                if os.path.samefile(out, src):
                    raise ParameterError(
                        f"{flag} {out!r} would replace an input, {what} {str(src)!r}; choose "
                        "another output file"
                    )


def info(args: argparse.Namespace, message: str) -> None:
    """A progress / summary line: stdout, or stderr with ``--json``, nothing with ``--quiet``."""
    if getattr(args, "quiet", False):
        return
    if getattr(args, "json", False):
        print(message, file=sys.stderr)
    else:
        say(args, message)


__all__ = [
    "PAPER_ROBOT",
    "Models",
    "add_model_options",
    "bounded_int",
    "check_outputs_spare_inputs",
    "finite_float",
    "float_list",
    "info",
    "jsonable",
    "load_models",
    "make_plant",
    "nonnegative_float",
    "nonnegative_int",
    "number_in",
    "output_path",
    "parse_q",
    "perturb_magnitudes",
    "positive_float",
    "positive_int",
]
