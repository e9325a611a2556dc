"""``fpik perturb``: write a realistic exact twin of a nominal URDF arm."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from fpik_pin import atomic
from fpik_pin.catalog import EXAMPLE_ARMS, PAPER_PREFIX, load_robot
from fpik_pin.cli import EXIT_OK, add_common, say
from fpik_pin.cli._options import (
    PAPER_ROBOT,
    check_outputs_spare_inputs,
    default_frame_of,
    jsonable,
    nonnegative_float,
    nonnegative_int,
    output_path,
)
from fpik_pin.exceptions import ParameterError
from fpik_pin.perturb import (
    DEFAULTS,
    MAGNITUDES,
    perturb_urdf_file,
    perturb_urdf_string,
)
from fpik_pin.urdf import mesh_locator

ORDER = 50

_DESCRIPTION = """\
Write an "exact" twin of a nominal arm: every joint on the chain to the end-effector frame gets
its axis tilted by a random rotation of up to --axis-deg, its origin translation scaled by up to
+-(--length-pct) and shifted by up to --offset-mm; the fixed joint that carries the frame (the
tool offset) is shifted by up to --tool-mm; --zero-deg adds joint zero offsets (default none).
Meshes, inertias, limits, mimic joints, transmissions and everything else are kept.

The paper's exact arm tilts its axes by 1.8-15.4 deg, makes its links 10-20 % longer and moves
its 4.3 m tool by 245 mm; the defaults are of that order for a metre-scale arm. Real calibration
errors are smaller (about 1 deg and 1 %)."""


def register(sub: argparse._SubParsersAction) -> None:
    """Adds the ``perturb`` subcommand."""
    p = sub.add_parser(
        "perturb",
        help="write a perturbed exact twin of a nominal URDF",
        description=_DESCRIPTION,
        epilog="example: fpik perturb --robot panda -o panda_exact.urdf --seed 3",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("nominal", nargs="?", metavar="NOMINAL.urdf", help="the nominal URDF file")
    # The flag other commands name the nominal model with; both forms are one argument.
    p.add_argument(
        "--urdf", "--nominal", dest="nominal_flag", metavar="URDF", help="the same, as an option"
    )
    p.add_argument(
        "--robot",
        metavar="NAME",
        help=f"an example-robot-data arm instead of a file: {', '.join(EXAMPLE_ARMS)}",
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        type=output_path,
        metavar="EXACT.urdf",
        help="the twin's file (its directory is created if missing)",
    )
    p.add_argument(
        "--frame",
        metavar="NAME",
        help="end-effector frame whose chain is perturbed (default: the arm's flange/hand, or "
        "the URDF's chain tip)",
    )
    p.add_argument(
        "--axis-deg",
        type=nonnegative_float,
        default=DEFAULTS["axis_deg"],
        metavar="DEG",
        help=f"largest joint axis tilt [deg], <= 90 (default {DEFAULTS['axis_deg']:g})",
    )
    p.add_argument(
        "--offset-mm",
        type=nonnegative_float,
        default=DEFAULTS["offset_mm"],
        metavar="MM",
        help=f"largest joint origin shift [mm] (default {DEFAULTS['offset_mm']:g})",
    )
    p.add_argument(
        "--length-pct",
        type=nonnegative_float,
        default=DEFAULTS["length_pct"],
        metavar="PCT",
        help=f"largest change of each link length [%%], < 100 (default {DEFAULTS['length_pct']:g})",
    )
    p.add_argument(
        "--tool-mm",
        type=nonnegative_float,
        metavar="MM",
        help=f"largest tool offset shift [mm] (default {DEFAULTS['tool_mm']:g}; refused for a "
        "frame that no fixed joint carries)",
    )
    p.add_argument(
        "--zero-deg",
        type=nonnegative_float,
        default=MAGNITUDES["zero_deg"],
        metavar="DEG",
        help="largest joint zero offset [deg] of revolute/continuous joints, <= 180 (default "
        f"{MAGNITUDES['zero_deg']:g}: none)",
    )
    p.add_argument(
        "--seed", type=nonnegative_int, default=0, metavar="N", help="random seed >= 0 (default 0)"
    )
    p.add_argument("--json", action="store_true", help="print the changes as JSON")
    add_common(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``fpik perturb``."""
    if args.nominal is not None and args.nominal_flag is not None:
        raise ParameterError("give the nominal URDF as NOMINAL.urdf or --urdf (one of them)")
    args.nominal = args.nominal if args.nominal is not None else args.nominal_flag
    if (args.nominal is None) == (args.robot is None):
        raise ParameterError("give a NOMINAL.urdf file or --robot NAME (one of them)")
    check_outputs_spare_inputs([("-o", args.output)], [("the nominal URDF", args.nominal)])
    magnitudes = {k: getattr(args, k) for k in MAGNITUDES}
    rng = np.random.default_rng(args.seed)
    out = Path(args.output)
    if args.robot is not None:
        if args.robot == PAPER_ROBOT or args.robot.startswith(PAPER_PREFIX):
            # robots/ is the repository's, not an installed package's: say how to write it.
            raise ParameterError(
                f"--robot {args.robot}: the paper's exact arm already exists (--robot "
                "paper:exact); to perturb the nominal arm give its URDF as NOMINAL.urdf "
                "(robots/8dof_nominal.urdf of the repository, or written by "
                "fpik_pin.paper_arms.write_arm_urdfs(DIR))"
            )
        nominal = load_robot(args.robot, frame=args.frame)
        xml, report = perturb_urdf_string(
            nominal.urdf_xml,
            rng,
            frame=nominal.frame,
            source=nominal.source,
            mesh_filename=mesh_locator(nominal.package_dirs, out.resolve().parent),
            **magnitudes,
        )
        atomic.write_text(out, xml)
    else:
        report = perturb_urdf_file(args.nominal, out, rng, frame=args.frame, **magnitudes)
    # The written file loads with its chain tip as the frame, which may lie past the one
    # perturbed (panda: panda_hand_tcp, not panda_hand): say which --frame keeps the run's.
    tip = default_frame_of(out)
    if args.json:
        print(
            json.dumps(
                jsonable({**report.to_dict(), "output": str(out), "default_frame": tip}), indent=2
            )
        )
    else:
        say(args, report.format())
        say(args, f"wrote {out}")
        if tip != report.frame:
            loads = f'loads with frame "{tip}" by default' if tip else "needs a frame to load"
            say(
                args,
                f"note: {out} {loads}; give --frame {report.frame} (frame= in Python) for the "
                "frame perturbed here",
            )
    return EXIT_OK
