"""``fpik track``: track a trajectory on any arm and write outputs a controller can use."""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fpik_pin import atomic
from fpik_pin.cli import EXIT_FAILED, EXIT_OK, add_common
from fpik_pin.cli._guards import add_guard_options, guard_options
from fpik_pin.cli._options import (
    Models,
    add_model_options,
    info,
    jsonable,
    load_models,
    nonnegative_int,
    output_path,
    parse_q,
    positive_float,
    positive_int,
)
from fpik_pin.cli._plant import add_plant_options, sensor_plant, targets_to_robot
from fpik_pin.cli._solver_options import add_solver_options, build_solver
from fpik_pin.cli._track_verdict import failure_line, print_summary, remedy, run_metrics
from fpik_pin.exceptions import ParameterError
from fpik_pin.robot import Robot
from fpik_pin.sensors import POSITION_ONLY_F

if TYPE_CHECKING:
    from fpik_pin.viz.stream import LiveView

ORDER = 20

#: The default solver. Measured on every arm `fpik robots` lists (the README's 5 cm circle and
#: line on a perturbed twin, scripts/measure_cli_defaults.py, benchmarks/CLI_DEFAULTS.md):
#: dls, pinv and fpi-krylov pass 1 mm / 0.01 rad on all of them; the paper's fpi
#: (λ_a = 5e-4) misses by 3-18 cm. dls is the one that also stays bounded near singularities.
DEFAULT_SOLVER = "dls"
#: An arm with fewer joints cannot hold a full pose along a path: its default task is
#: position-only (F = 0 on the rotation), judged on the position (measured on so100/so101).
FULL_POSE_JOINTS = 6
#: Default failure threshold on the position error [m]: what a motion-capture system resolves.
TOL_POSITION = 1e-3
#: Default failure threshold on the orientation error [rad].
TOL_ORIENTATION = 1e-2
#: With simulated noise, the default thresholds grow by this many noise std.
TOL_NOISE_SIGMAS = 6.0
#: A generated trajectory's default s range and grid spacing (the paper's).
DURATION, RESOLUTION = 1.0, 1e-3
#: --view's default frame rate [1/s] (viz.stream.MAX_FPS, not imported: it loads meshcat).
VIEW_FPS = 20.0


# ------------------------------------------------------------------------ the command
_EPILOG = """\
trajectories (--trajectory):
  a .csv file with a header: s (or t, time),x,y,z and either qx,qy,qz,qw or r11,r12,...,r33
  (position [m]); without a header the columns are s,x,y,z,qx,qy,qz,qw (or s,x,y,z,r11..r33);
  a TUM file (.tum, .txt): timestamp tx ty tz qx qy qz qw per line, space-separated;
  a .npz file with arrays s (K,) and poses (K, 12) (9 rotation entries row-major, then x,y,z);
  or a generated one on the nominal model, starting at the pose of --q0 (t = s / duration):
    joint:INDEX:AMPLITUDE{sin|cos|ramp}[CYCLES][,...]
        e.g. joint:1:0.5sin or joint:2:0.3cos,4:0.2ramp (joint numbers from 1)
        sin: q0 + A sin(2 pi c t); cos: q0 + A (1 - cos(2 pi c t))/2; ramp: q0 + A t [rad or m]
    line:DX,DY,DZ                     straight tool motion by (DX, DY, DZ) [m], orientation held
    circle:RADIUS[:xy|yz|xz[:TURNS]]  tool circle through the start position [m], default xy
  generated trajectories use --duration and --resolution (grid s = 0, res, ..., duration).

outputs (in --out): result.npz (the TrackResult), metrics.json, joints.csv (s, then one
column per joint, headed by its URDF name),
errors.png, joints.png, exact.urdf (a twin made with --perturb-seed), trajectory.html (--html).
They replace an earlier run's set as a whole: files of these names that this run does not
write are removed, other files are left alone; a failed run leaves the directory unchanged.

exit codes: 0 tracked; 1 the run finished but an error exceeded --tol-position/--tol-orientation
after the first --first-points grid points, or it stopped early (outputs are written);
2 bad input.

example:
  fpik track --robot panda --perturb-seed 0 --trajectory circle:0.05:yz --out run/
"""


def register(sub: argparse._SubParsersAction) -> None:
    """Adds the ``track`` subcommand."""
    p = sub.add_parser(
        "track",
        help="track a tool trajectory on any arm with measured-pose feedback",
        description="Track a trajectory of tool poses on a nominal model, measuring the exact "
        "arm once per iteration (the paper's Section 4.1 loop), and write the joint path, "
        "errors and plots.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_model_options(p, nominal_flags=("--nominal", "--urdf"))
    add_plant_options(p)
    add_guard_options(p)
    g = p.add_argument_group("trajectory")
    g.add_argument(
        "--trajectory",
        required=True,
        metavar="T",
        help="a .csv, .npz or TUM (.tum, .txt) file, or a spec joint:..., line:..., "
        "circle:... (see below)",
    )
    g.add_argument(
        "--duration",
        type=positive_float,
        metavar="S",
        help=f"s range of a generated trajectory (default {DURATION:g})",
    )
    g.add_argument(
        "--resolution",
        type=positive_float,
        metavar="DS",
        help=f"grid spacing of a generated trajectory (default {RESOLUTION:g}, the paper's)",
    )
    g.add_argument(
        "--q0",
        metavar="Q",
        help="start configuration, comma list [rad or m], within the joint limits unless "
        "--joint-limits ignore (default 'home': the middle of the "
        "joint ranges +- offsets, the least singular with the tool above the base; for a file, "
        "the nominal IK of its first pose from there)",
    )
    add_solver_options(p, default=DEFAULT_SOLVER)
    g = p.add_argument_group("schedule (paper: 60 iterations at the first 10 points, then 10)")
    g.add_argument(
        "--iters-first",
        type=positive_int,
        default=60,
        metavar="N",
        help="iterations at each of the first points (default 60)",
    )
    g.add_argument(
        "--first-points",
        type=nonnegative_int,
        default=10,
        metavar="N",
        help="how many first points (default 10); also the warm-up left out of the metrics",
    )
    g.add_argument(
        "--iters",
        type=positive_int,
        default=10,
        metavar="N",
        help="iterations at every later point (default 10)",
    )
    g = p.add_argument_group("outputs and failure")
    g.add_argument(
        "--out",
        required=True,
        type=output_path,
        metavar="DIR",
        help="output directory (created if missing; an earlier run's outputs there are "
        "replaced as a set)",
    )
    g.add_argument("--html", action="store_true", help="also write trajectory.html (3-D view)")
    g.add_argument(
        "--view",
        action="store_true",
        help="watch the run live in a meshcat viewer on localhost (the URL is printed): the real "
        "arm, the nominal ghost, the target and the measured path",
    )
    g.add_argument(
        "--view-fps",
        type=positive_float,
        metavar="N",
        help=f"with --view: at most N frames per second (default {VIEW_FPS:g})",
    )
    g.add_argument("--no-plots", action="store_true", help="skip errors.png and joints.png")
    g.add_argument(
        "--tol-position",
        type=positive_float,
        metavar="M",
        help=f"position error [m] above which the run fails (exit 1); default "
        f"{TOL_POSITION:g}, plus {TOL_NOISE_SIGMAS:g} x --noise-position",
    )
    g.add_argument(
        "--tol-orientation",
        type=positive_float,
        metavar="RAD",
        help=f"orientation error [rad] above which the run fails; default "
        f"{TOL_ORIENTATION:g}, plus {TOL_NOISE_SIGMAS:g} x --noise-rotation",
    )
    g.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    add_common(p)
    p.set_defaults(handler=run)


def _start(args, models: Models):
    """(q0, how it was chosen) before the trajectory is known."""
    from fpik_pin.trajectories import home_configuration

    q0 = parse_q(args.q0, models.nominal, within_limits=args.joint_limits != "ignore")
    if q0 is not None:
        return q0, "given"
    return home_configuration(models.nominal), "home"


def _grid(args: argparse.Namespace) -> tuple[float, float]:
    """(duration, resolution) of a generated trajectory."""
    duration = DURATION if args.duration is None else args.duration
    return duration, RESOLUTION if args.resolution is None else args.resolution


def _check_grid_of_file(args: argparse.Namespace) -> None:
    """A trajectory file brings its own s: --duration and --resolution would be ignored.

    Raises:
        ParameterError: --duration or --resolution with a trajectory file.
    """
    from fpik_pin import trajectories

    given = [f for f, v in (("--duration", args.duration), ("--resolution", args.resolution))
             if v is not None]  # fmt: skip
    if given and not trajectories.is_generated(args.trajectory):
        raise ParameterError(
            f"{', '.join(given)}: options of a generated trajectory (joint:, line:, circle:) "
            f"only; the file {args.trajectory} brings its own s grid"
        )


def _refine_start(args, nominal: Robot, q0: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Nominal point IK of the first target from q0 (for file trajectories)."""
    from fpik_pin.plant import ModelPlant
    from fpik_pin.solvers import DampedLeastSquaresSolver
    from fpik_pin.tracking import solve

    res = solve(
        nominal,
        ModelPlant(nominal),
        target,
        q0,
        DampedLeastSquaresSolver(mu=1e-6),
        tol_position=1e-9,
        tol_orientation=1e-9,
        max_iter=300,
        joint_limits=args.joint_limits,
    )
    if not res.converged:
        info(
            args,
            f"note: the first pose is {res.position_error:.3g} m / {res.orientation_error:.3g} "
            "rad away from the nominal IK's best start; starting there",
        )
    return res.q


def _write_joints_csv(path: Path, result, names: list[str]) -> None:
    # A URDF name may hold a comma or a quote: the header is quoted as CSV readers expect.
    header = io.StringIO()
    csv.writer(header, lineterminator="").writerow(["s", *names])
    lines = [header.getvalue()]
    for sk, qk in zip(result.s, result.q, strict=True):
        lines.append(",".join(repr(float(v)) for v in (sk, *qk)))
    atomic.write_text(path, "\n".join(lines) + "\n")


#: Every file ``fpik track`` may write in --out: the set an earlier run's files are replaced by.
OUTPUTS = (
    "result.npz", "metrics.json", "joints.csv", "errors.png", "joints.png", "exact.urdf",
    "trajectory.html",
)  # fmt: skip


def _output_dir(text: str) -> Path:
    """--out checked before the run: a directory (made if missing), nothing in the way."""
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {text!r} exists and is not a directory")
    for name in OUTPUTS:
        atomic.check_target(out / name)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"--out {text!r} cannot be created: {exc.strerror or exc}") from exc
    return out


def run(args: argparse.Namespace) -> int:
    """Runs ``fpik track``; see the parser's help."""
    # The viewer closes last, after the outputs are written and the user is done with it.
    with contextlib.ExitStack() as stack:
        code, view = _run(args, stack)
        if view is not None:
            _hold(view, args)
        return code


def _hold(view, args: argparse.Namespace) -> None:
    """On a terminal, keeps the finished run's scene in the browser until Enter (or Ctrl-C).

    Closing the viewer stops its server, and the browser's scene goes with it; a script or a
    test (no terminal on stdin) does not wait.
    """
    if not sys.stdin.isatty():
        return
    print(f"the run is over; the viewer ({view.url()}) stays open: press Enter to close it",
          file=sys.stderr if args.json else sys.stdout, flush=True)  # fmt: skip
    try:
        input()
    except (EOFError, KeyboardInterrupt):
        pass


def _run(args: argparse.Namespace, stack: contextlib.ExitStack) -> tuple[int, LiveView | None]:
    """The run and its outputs: (exit code, the live viewer or None), the viewer on ``stack``."""
    from fpik_pin import trajectories
    from fpik_pin.plots import error_figure, joints_figure, save_png
    from fpik_pin.tracking import Schedule, track

    if args.view_fps is not None and not args.view:
        raise ParameterError("--view-fps sets the live viewer's frame rate: use it with --view")
    models = load_models(args)
    nominal = models.nominal
    guards = guard_options(args, nominal)  # checked before the sensor is connected
    plant = sensor_plant(args, models)
    if nominal.nq < FULL_POSE_JOINTS and getattr(args, "solver_F", None) is None:
        args.solver_F = list(POSITION_ONLY_F)
        info(
            args,
            f"note: {nominal.name} has {nominal.nq} joints, too few to hold a full pose along "
            "a path: the task is position-only (F = 0 on the rotation; --F weights it)",
        )
    solver = build_solver(args, plant)
    schedule = Schedule(first=args.iters_first, first_points=args.first_points, rest=args.iters)
    q0, q0_kind = _start(args, models)
    traj = trajectories.load(args.trajectory, nominal, q0, *_grid(args))
    _check_grid_of_file(args)  # after the load: a bad spec or file is named as such first
    if not trajectories.is_generated(args.trajectory):
        traj.poses = targets_to_robot(args, traj.poses)
    if not trajectories.is_generated(args.trajectory) and q0_kind == "home":
        q0 = _refine_start(args, nominal, q0, traj.poses[0])
        q0_kind = "nominal IK of the first pose"
    tol_position = args.tol_position or TOL_POSITION + TOL_NOISE_SIGMAS * args.noise_position
    if args.tol_orientation is None:
        args.tol_orientation = TOL_ORIENTATION + TOL_NOISE_SIGMAS * args.noise_rotation
    real = args.plant if models.exact_kind == "plant" else models.exact.source
    if models.exact_kind == "nominal":
        info(args, "note: no --exact or --perturb-seed: the plant is the nominal model itself")
    out = _output_dir(args.out)
    info(
        args,
        f"tracking {len(traj)} grid points of {traj.source} on {nominal.name} "
        f"(frame {nominal.frame}, {nominal.nq} joints) with {solver.name}; real arm: "
        f"{real}",
    )
    view = None
    if args.view:
        from fpik_pin.viz.stream import LiveView

        real_arm = models.exact if models.exact is not models.nominal else None
        view = LiveView(nominal, real_arm, max_fps=args.view_fps or VIEW_FPS)
        stack.callback(view.close)
        # Printed even with --quiet; with --json on stderr, so that stdout stays JSON.
        print(f"meshcat viewer: {view.url()}", file=sys.stderr if args.json else sys.stdout,
              flush=True)  # fmt: skip
    result = track(
        nominal,
        plant,
        traj.poses,
        q0,
        solver,
        schedule,
        s=traj.s,
        progress=not args.quiet,  # drawn on a terminal only (fpik_pin.progress)
        joint_limits=args.joint_limits,
        view=view,
        **guards,
    )
    result.meta.update(
        {
            "trajectory": traj.source,
            "exact": real,
            "exact_kind": models.exact_kind,
            "q0_kind": q0_kind,
            "perturbation": None if models.report is None else models.report.to_dict(),
            # A twin made on the fly exists only here: its text lets `fpik view` redraw it.
            "exact_urdf": models.exact_xml,
        }
    )
    metrics = run_metrics(result, args, tol_position, solver.F)
    metrics.update(
        {
            "robot": result.robot,
            "exact": real,
            "trajectory": traj.source,
            "solver_params": result.solver_params,
            "joint_limits": args.joint_limits,
            "schedule": result.schedule,
            "q0": result.q0.tolist(),
            "perturbation": result.meta["perturbation"],
        }
    )
    # Outputs: staged, then they replace an earlier run's set as a whole (atomic.output_set).
    with atomic.output_set(out, OUTPUTS) as stage:
        result.save(stage / "result.npz")
        _write_joints_csv(stage / "joints.csv", result, nominal.joint_names)
        if models.exact_xml is not None:
            atomic.write_text(stage / "exact.urdf", models.exact_xml)
        if not args.no_plots and len(result.s):
            save_png(error_figure(result, warmup=metrics["warmup_points"]), stage / "errors.png")
            reference = traj.q[: len(result.s)] if traj.q is not None else None
            save_png(joints_figure(result, reference), stage / "joints.png")
        if args.html:
            _write_html(result, models, stage / "trajectory.html")
        atomic.write_text(stage / "metrics.json", json.dumps(jsonable(metrics), indent=2) + "\n")
    if args.json:
        print(json.dumps(jsonable(metrics), indent=2))
    else:
        print_summary(args, metrics, out)
    for warning in result.warnings:
        if not args.quiet:
            print(f"fpik track: warning: {warning}", file=sys.stderr)
    if metrics["passed"]:
        return EXIT_OK, view
    print(f"fpik track: {failure_line(result, metrics)}", file=sys.stderr)
    print(f"fpik track: {remedy(args, nominal, result, metrics)}", file=sys.stderr)
    return EXIT_FAILED, view


def _write_html(result, models: Models, path: Path) -> None:
    """The standalone page (viz.write_html is atomic), with the real arm drawn solid."""
    from fpik_pin import viz

    real = models.exact if models.exact is not models.nominal else None
    viz.write_html(result, models.nominal, path, real_robot=real)


__all__ = ["DEFAULT_SOLVER", "TOL_ORIENTATION", "TOL_POSITION", "register", "run"]
