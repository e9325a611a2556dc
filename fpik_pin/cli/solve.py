"""``fpik solve``: point IK for one target pose, printing q and the final errors."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from fpik_pin.cli import EXIT_FAILED, EXIT_OK, add_common, say
from fpik_pin.cli._options import (
    add_model_options,
    float_list,
    jsonable,
    load_models,
    nonnegative_int,
    parse_q,
    positive_float,
    positive_int,
)
from fpik_pin.cli._plant import add_plant_options, sensor_plant, targets_to_robot
from fpik_pin.cli._solver_options import add_solver_options, build_solver
from fpik_pin.cli.track import FULL_POSE_JOINTS
from fpik_pin.exceptions import ParameterError, PoseError
from fpik_pin.pose import check_pose12, from_quaternion, to_quaternion
from fpik_pin.sensors import POSITION_ONLY_F
from fpik_pin.tracking.sensor import stand_in_pose12, weights_rotation

ORDER = 30

_EPILOG = """\
the target: --position X,Y,Z [m] with --quat QX,QY,QZ,QW (a unit quaternion), or --target FILE:
a trajectory .csv/.npz/TUM file (see `fpik track --help`) holding one pose, or several and
--row.
--position alone is a position-only target (F = 0 on the rotation unless --F is given).

exit codes: 0 converged; 1 the tolerances were not met within --max-iter (q and the errors are
still printed); 2 bad input.

example:
  fpik solve --robot panda --position 0.4,0.1,0.5 --quat 1,0,0,0
"""


def register(sub: argparse._SubParsersAction) -> None:
    """Adds the ``solve`` subcommand."""
    p = sub.add_parser(
        "solve",
        help="point IK: joint positions for one target pose",
        description="Iterate toward one target pose of the end effector, measuring the real "
        "arm (--exact / --perturb-seed; default the nominal model) once per iteration.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_model_options(p, nominal_flags=("--nominal", "--urdf"))
    add_plant_options(p)
    g = p.add_argument_group("target")
    g.add_argument("--position", type=float_list, metavar="X,Y,Z", help="target position [m]")
    g.add_argument(
        "--quat",
        type=float_list,
        metavar="QX,QY,QZ,QW",
        help="target orientation, unit quaternion (without it: a position-only target)",
    )
    g.add_argument(
        "--target", metavar="FILE", help="a .csv, .npz or TUM (.tum, .txt) trajectory file instead"
    )
    g.add_argument(
        "--row", type=nonnegative_int, metavar="K", help="the pose of --target to use (0-based)"
    )
    g.add_argument(
        "--q0",
        metavar="Q",
        help="start configuration, comma list [rad or m], within the joint limits unless "
        "--joint-limits ignore (default 'home': the middle of the "
        "joint ranges +- offsets, the least singular with the tool above the base)",
    )
    add_solver_options(p, default="pinv", point_ik=True)
    g = p.add_argument_group("stopping")
    g.add_argument(
        "--tol-position",
        type=positive_float,
        default=1e-6,
        metavar="M",
        help="position tolerance [m] (default 1e-6)",
    )
    g.add_argument(
        "--tol-orientation",
        type=positive_float,
        default=1e-6,
        metavar="RAD",
        help="orientation tolerance [rad] (default 1e-6)",
    )
    g.add_argument(
        "--max-iter",
        type=positive_int,
        default=500,
        metavar="N",
        help="iteration budget per start (default 500)",
    )
    g.add_argument(
        "--restarts",
        type=nonnegative_int,
        default=0,
        metavar="N",
        help="after q0, up to N more starts drawn uniformly within the joint limits (default 0)",
    )
    g.add_argument(
        "--seed",
        "--restart-seed",
        dest="seed",
        type=nonnegative_int,
        default=0,
        metavar="S",
        help="seed of the restarts' random starts (default 0)",
    )
    g.add_argument(
        "--patience",
        type=positive_int,
        metavar="N",
        help="end a start whose error has not fallen by 1%% in N iterations (default: never)",
    )
    g.add_argument(
        "--time-budget",
        type=positive_float,
        metavar="S",
        help="seconds for all starts together, as TRAC-IK's timeout (default: no limit)",
    )
    g.add_argument("--json", action="store_true", help="print the result as JSON")
    add_common(p)
    p.set_defaults(handler=run)


def _target(args: argparse.Namespace) -> np.ndarray:
    """The target pose12 from the options."""
    if args.target is not None:
        if args.position is not None or args.quat is not None:
            raise ParameterError("give either --target or --position/--quat, not both")
        from fpik_pin.trajectories import read_trajectory

        traj = read_trajectory(args.target)
        traj.poses = targets_to_robot(args, traj.poses)
        if args.row is None:
            if len(traj) != 1:
                raise ParameterError(
                    f"--target {args.target} has {len(traj)} poses; choose one with --row"
                )
            return traj.poses[0]
        if args.row >= len(traj):
            raise ParameterError(
                f"--row {args.row} is out of range: {args.target} has {len(traj)} poses"
            )
        return traj.poses[args.row]
    if args.row is not None:
        raise ParameterError("--row only applies with --target")
    if args.position is None:
        raise ParameterError(
            "give the target as --position X,Y,Z (and --quat QX,QY,QZ,QW for its orientation) "
            "or --target FILE"
        )
    if len(args.position) != 3:
        raise PoseError(f"--position needs 3 values (x, y, z [m]), got {len(args.position)}")
    if args.quat is None:  # position-only: the rotation is a stand-in F must not weight
        return stand_in_pose12(np.array(args.position, dtype=float))
    if len(args.quat) != 4:
        raise PoseError(f"--quat needs 4 values (qx, qy, qz, qw), got {len(args.quat)}")
    return check_pose12(from_quaternion(np.array(args.position), np.array(args.quat), tol=1e-3))


def run(args: argparse.Namespace) -> int:
    """Runs ``fpik solve``."""
    from fpik_pin.tracking import solve_with_restarts
    from fpik_pin.trajectories import Trajectory, check_reach, home_configuration

    target = _target(args)
    models = load_models(args)
    nominal = models.nominal
    if args.target is None and args.quat is None:
        if getattr(args, "solver_F", None) is None:
            args.solver_F = list(POSITION_ONLY_F)
        elif weights_rotation(np.asarray(args.solver_F, dtype=float)):
            raise ParameterError(
                "--F weights the rotation but no --quat was given; give the orientation with "
                "--quat, or an --F with zeros on the 9 rotation entries"
            )
    # As for track's trajectories: a target far beyond the arm is a unit slip (mm for m).
    source = args.target if args.target is not None else "--position"
    check_reach(Trajectory(np.zeros(1), target[None, :], str(source)), nominal)
    plant = sensor_plant(args, models)
    solver = build_solver(args, plant)
    q0 = parse_q(args.q0, nominal, within_limits=args.joint_limits != "ignore")
    if q0 is None:
        q0 = home_configuration(nominal)
    res, starts = solve_with_restarts(
        nominal,
        plant,
        target,
        q0,
        solver,
        restarts=args.restarts,
        rng=np.random.default_rng(args.seed),
        tol_position=args.tol_position,
        tol_orientation=args.tol_orientation,
        max_iter=args.max_iter,
        joint_limits=args.joint_limits,
        patience=args.patience,
        time_budget=args.time_budget,
    )
    # A plug-in's pose is known only through its readings: no model to evaluate q on.
    reached = None if models.exact_kind == "plant" else models.exact.pose12(res.q)
    out = {
        "status": res.status,
        "converged": res.converged,
        "q": res.q.tolist(),
        "joint_names": nominal.joint_names,
        "position_error": res.position_error,
        "orientation_error": res.orientation_error,
        "iterations": res.iterations,
        "starts": starts,
        "measurements": res.measurements,
        "solver": solver.name,
        "joint_limits": args.joint_limits,
        "robot": nominal.source,
        "frame": nominal.frame,
        "exact": args.plant if models.exact_kind == "plant" else models.exact.source,
        "reached_position": None if reached is None else reached[9:].tolist(),
        "reached_quat": None if reached is None else to_quaternion(reached).tolist(),
        "within_limits": within_limits(nominal, res.q),
        "warnings": limit_warnings(nominal, res.q),
    }
    if args.json:
        print(json.dumps(jsonable(out), indent=2))
    else:
        say(
            args,
            f"{res.status} after {res.iterations} iterations ({solver.name} on "
            f"{nominal.name}, frame {nominal.frame}"
            + (f"; {starts} starts" if starts > 1 else "")
            + ")",
        )
        width = max(len(n) for n in nominal.joint_names)
        for name, value in zip(nominal.joint_names, res.q, strict=True):
            say(args, f"  {name:<{width}} {value: .9f}")
        say(args, f"  position error    {res.position_error:.3e} m")
        free = not weights_rotation(solver.F)  # a position-only task
        say(
            args,
            f"  orientation error {res.orientation_error:.3e} rad"
            + (" (not asked: F = 0 on the rotation)" if free else ""),
        )
        if args.quiet:
            print(",".join(repr(float(v)) for v in res.q))
    for warning in out["warnings"]:
        if not args.quiet:
            print(f"fpik solve: warning: {warning}", file=sys.stderr)
    if not res.converged:  # even with --quiet, as fpik track's: why the exit code is 1
        print(
            f"fpik solve: {_remedy(args, res, nominal.nq, weights_rotation(solver.F))}",
            file=sys.stderr,
        )
    return EXIT_OK if res.converged else EXIT_FAILED


def within_limits(robot, q: np.ndarray) -> bool:
    """Whether q lies within the robot's joint limits (joints without a range always do)."""
    return robot.outside_limits(q) is None


def limit_warnings(robot, q: np.ndarray) -> list[str]:
    """One line per joint outside its URDF limits (only with --joint-limits ignore)."""
    out = []
    for name, v, lo, hi in zip(robot.joint_names, q, robot.lower, robot.upper, strict=True):
        if not lo <= v <= hi:
            out.append(f"{name} = {v:.4g} is outside its limits [{lo:.4g}, {hi:.4g}]")
    return out


def _remedy(args: argparse.Namespace, res, joints: int, rotation: bool) -> str:
    """The likely fix of a point IK that did not converge.

    Args:
        args: The parsed options.
        res: The point IK's result.
        joints: The arm's movable joints.
        rotation: Whether the task weights the orientation.
    """
    hints = []
    if rotation and joints < FULL_POSE_JOINTS:
        # A full pose has 6 dimensions: such an arm reaches only a thin set of them.
        hints.append(
            f"--position alone (a {joints}-joint arm reaches few full poses; "
            "fpik track drops the rotation for it)"
        )
    if args.restarts < REMEDY_RESTARTS:
        hints.append(f"--restarts {REMEDY_RESTARTS} (random starts; now {args.restarts})")
    if res.iterations >= args.max_iter:
        hints.append(f"a larger --max-iter (now {args.max_iter})")
    if args.solver not in ("dls", "pinv"):
        hints.append("--solver pinv")
    # Always last, so the line never ends empty: the target may be out of reach.
    where = "within the joint limits" if args.joint_limits != "ignore" else "at all"
    tries = "try " + ", or ".join(hints) + ", or " if hints else ""
    return f"not converged ({res.status}); {tries}check that the target is reachable {where}"


#: The restarts ``fpik solve``'s remedy line suggests.
REMEDY_RESTARTS = 20
