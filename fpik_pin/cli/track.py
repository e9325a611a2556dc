"""``fpik track``: track a trajectory on any arm and write outputs a controller can use.

Also home of the option groups ``fpik solve`` shares: the models (nominal, exact twin), the
solver and its options, and small parsing and atomic-writing helpers.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin import atomic
from fpik_pin.cli import EXIT_FAILED, EXIT_OK, add_common, say
from fpik_pin.exceptions import (
    ConfigurationError,
    FrameNotFoundError,
    ParameterError,
)
from fpik_pin.perturb import DEFAULTS as PERTURB_DEFAULTS
from fpik_pin.perturb import PerturbReport
from fpik_pin.robot import EXAMPLE_ARMS, Robot
from fpik_pin.rotations import AORTB_RULES
from fpik_pin.solvers import SOLVERS, OracleSolver, Solver, make_solver
from fpik_pin.solvers.broyden import ANCHORS
from fpik_pin.solvers.fpi import COUNTER_ROTATIONS, LIMITERS

ORDER = 20

#: The built-in paper arm's name for ``--robot`` (nominal; its exact arm is the default twin).
PAPER_ROBOT = "paper"
#: Default failure threshold on the position error, as a fraction of the chain's length.
TOL_POSITION_FRACTION = 0.02
#: Default failure threshold on the orientation error [rad].
TOL_ORIENTATION = 0.5


# ------------------------------------------------------------------------ argument types
def finite_float(text: str) -> float:
    """An argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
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


def _int_at_least(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= {minimum}")
    return value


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


def radius_value(text: str) -> float | str:
    """An argparse type for ``--R-a``: a number > 0 or ``auto``."""
    return "auto" if text.strip().lower() == "auto" else positive_float(text)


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
    return ", ".join([PAPER_ROBOT, *EXAMPLE_ARMS])


def add_model_options(p: argparse.ArgumentParser, *, exact: bool = True) -> None:
    """``--nominal`` / ``--robot``, ``--frame``, and (``exact``) the exact-arm options."""
    g = p.add_argument_group("models")
    which = g.add_mutually_exclusive_group(required=True)
    which.add_argument("--nominal", metavar="URDF", help="the nominal model's URDF file")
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
    ):
        g.add_argument(
            flag,
            type=nonnegative_float,
            metavar="X",
            help=f"with --perturb-seed: {unit} (default {PERTURB_DEFAULTS[key]:g})",
        )
    g.add_argument(
        "--noise-position",
        type=nonnegative_float,
        default=0.0,
        metavar="M",
        help="sensor noise std of the measured position [m] (default 0)",
    )
    g.add_argument(
        "--noise-rotation",
        type=nonnegative_float,
        default=0.0,
        metavar="RAD",
        help="sensor noise std of the measured rotation [rad] (default 0)",
    )
    g.add_argument(
        "--noise-seed", type=int, default=0, metavar="N", help="sensor noise seed (default 0)"
    )


def _load_nominal(args: argparse.Namespace) -> Robot:
    if args.robot == PAPER_ROBOT:
        from fpik_pin.paper_arms import paper_arm

        robot = paper_arm("nominal")
        if args.frame not in (None, robot.frame):
            raise FrameNotFoundError(args.frame, robot.frame_names)
        return robot
    if args.robot is not None:
        return Robot.from_example_robot_data(args.robot, frame=args.frame)
    return Robot.from_urdf(args.nominal, frame=args.frame)


def perturb_magnitudes(args: argparse.Namespace) -> dict[str, float]:
    """The perturbation options given, with the defaults for the rest."""
    return {
        key: (PERTURB_DEFAULTS[key] if getattr(args, key, None) is None else getattr(args, key))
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
            exact = Robot.from_urdf(args.exact, frame=nominal.frame)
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
        from fpik_pin.perturb import perturb_urdf_string

        xml, report = perturb_urdf_string(
            nominal.urdf_xml,
            np.random.default_rng(args.perturb_seed),
            frame=nominal.frame,
            source=nominal.source,
            **perturb_magnitudes(args),
        )
        exact = Robot.from_urdf_string(
            xml,
            frame=nominal.frame,
            source=f"perturbed:{nominal.source}:seed{args.perturb_seed}",
            package_dirs=nominal.package_dirs,
        )
        exact.name = f"{nominal.name}_twin"
        return Models(nominal, exact, "perturbed", report, xml)
    if args.robot == PAPER_ROBOT:
        from fpik_pin.paper_arms import paper_arm

        return Models(nominal, paper_arm("exact"), "paper")
    return Models(nominal, nominal, "nominal")


def make_plant(args: argparse.Namespace, exact: Robot):
    """The ModelPlant of the real arm with the requested sensor noise."""
    from fpik_pin.plant import ModelPlant

    noisy = args.noise_position > 0 or args.noise_rotation > 0
    return ModelPlant(
        exact,
        noise_std_position=args.noise_position,
        noise_std_rotation=args.noise_rotation,
        rng=np.random.default_rng(args.noise_seed) if noisy else None,
    )


def parse_q(text: str | None, robot: Robot, what: str = "--q0") -> np.ndarray | None:
    """A comma list of joint values [rad or m] for ``robot``, or None for ``home``/absent.

    Raises:
        ConfigurationError: Not numbers, wrong count, not finite.
    """
    if text is None or text.strip().lower() == "home":
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigurationError(f"{what} {text!r} is not a comma list of numbers") from None
    if len(values) != robot.nq:
        raise ConfigurationError(f"{what} has {len(values)} values; {robot.name} has {robot.nq}")
    return robot.check_q(np.array(values))


# ------------------------------------------------------------------------ solver options
@dataclass(frozen=True)
class SolverOption:
    """A CLI flag that maps onto a solver constructor parameter."""

    flag: str
    param: str
    kwargs: dict[str, Any]
    help: str


SOLVER_OPTIONS: tuple[SolverOption, ...] = (
    SolverOption(
        "--R-a",
        "R_a",
        {"type": radius_value, "metavar": "R"},
        "abstract radius R_a (> 0, or 'auto')",
    ),
    SolverOption(
        "--lambda-a",
        "lambda_a",
        {"type": positive_float, "metavar": "X"},
        "fraction of the abstract angle applied",
    ),
    SolverOption(
        "--counter-rotation",
        "counter_rotation",
        {"choices": COUNTER_ROTATIONS},
        "where the counter-rotation N acts",
    ),
    SolverOption(
        "--q-pp-max",
        "q_pp_max",
        {"type": positive_float, "metavar": "X"},
        "bound of the tanh step limiter [rad or m]",
    ),
    SolverOption("--limiter", "limiter", {"choices": LIMITERS}, "what the tanh limiter bounds"),
    SolverOption(
        "--eps-a",
        "eps_a",
        {"type": nonnegative_float, "metavar": "X"},
        "regularizer of the abstract rotation",
    ),
    SolverOption("--aortb", "aortb", {"choices": AORTB_RULES}, "the A-orthogonal-to-B rule"),
    SolverOption(
        "--gain", "gain", {"type": positive_float, "metavar": "X"}, "step fraction / gain"
    ),
    SolverOption(
        "--rcond",
        "rcond",
        {"type": positive_float, "metavar": "X"},
        "relative cut-off of small singular values",
    ),
    SolverOption("--mu", "mu", {"type": nonnegative_float, "metavar": "X"}, "damping"),
    SolverOption(
        "--adaptive",
        "adaptive",
        {"action": "store_const", "const": True},
        "singular-value-dependent damping",
    ),
    SolverOption(
        "--sigma-threshold",
        "sigma_threshold",
        {"type": positive_float, "metavar": "X"},
        "singular value below which damping grows",
    ),
    SolverOption(
        "--mu-max", "mu_max", {"type": positive_float, "metavar": "X"}, "largest adaptive damping"
    ),
    SolverOption(
        "--threshold",
        "threshold",
        {"type": positive_float, "metavar": "X"},
        "smallest singular value kept",
    ),
    SolverOption(
        "--sweeps", "sweeps", {"type": positive_int, "metavar": "N"}, "CGLS sweeps per iteration"
    ),
    SolverOption("--anchor", "anchor", {"choices": ANCHORS}, "Broyden's anchor to the model"),
    SolverOption(
        "--F",
        "F",
        {"type": float_list, "metavar": "F"},
        "task weights in (0, 1]: one number or 12 comma-separated (9 rotation entries, "
        "then x, y, z)",
    ),
    SolverOption(
        "--W",
        "W",
        {"type": float_list, "metavar": "W"},
        "joint weights in (0, 1]: one number or nq comma-separated",
    ),
)


def _solver_params(name: str) -> dict[str, inspect.Parameter]:
    params = dict(inspect.signature(SOLVERS[name].__init__).parameters)
    params.pop("self", None)
    params.pop("exact", None)
    return params


def _dest(option: SolverOption) -> str:
    return "solver_" + option.param


def _option_help(option: SolverOption) -> str:
    users = []
    for name in SOLVERS:
        params = _solver_params(name)
        if option.param in params:
            default = params[option.param].default
            if default is None or isinstance(default, bool):
                users.append(name)
            elif isinstance(default, float):
                users.append(f"{name} {default:g}")
            else:
                users.append(f"{name} {default}")
    return f"{option.help}; solvers (default): {', '.join(users)}"


def add_solver_options(p: argparse.ArgumentParser, default: str) -> None:
    """``--solver`` and every solver option, each saying which solvers take it."""
    g = p.add_argument_group(
        "solver", "options apply only to the solvers listed; another one is an error"
    )
    g.add_argument(
        "--solver",
        default=default,
        choices=list(SOLVERS),
        help=f"the IK method (default {default}; fpi is the paper's, oracle uses the exact model)",
    )
    for option in SOLVER_OPTIONS:
        g.add_argument(option.flag, dest=_dest(option), help=_option_help(option), **option.kwargs)


def build_solver(args: argparse.Namespace, plant: Any) -> Solver:
    """The solver named by ``--solver`` with the options given.

    Raises:
        ParameterError: An option that the solver does not take, or a bad value.
    """
    name = args.solver
    accepted = _solver_params(name)
    params: dict[str, Any] = {}
    for option in SOLVER_OPTIONS:
        value = getattr(args, _dest(option), None)
        if value is None:
            continue
        if option.param not in accepted:
            valid = [o.flag for o in SOLVER_OPTIONS if o.param in accepted]
            raise ParameterError(
                f"option {option.flag} does not apply to solver {name}; its options: "
                f"{', '.join(valid)}"
            )
        params[option.param] = value
    if name == OracleSolver.name:
        return OracleSolver.from_plant(plant, **params)
    return make_solver(name, **params)


# ------------------------------------------------------------------------ output helpers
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


def write_atomic(path: Path, text: str) -> Path:
    """Writes text via ``name.tmp`` and ``os.replace``: never half a file."""
    return atomic.write_text(path, text)


def info(args: argparse.Namespace, message: str) -> None:
    """A progress / summary line: stdout, or stderr with ``--json``, nothing with ``--quiet``."""
    if getattr(args, "quiet", False):
        return
    if getattr(args, "json", False):
        print(message, file=sys.stderr)
    else:
        say(args, message)


def chain_length(robot: Robot) -> float:
    """Sum of the distances between successive joint origins and the frame [m]."""
    points = robot.joint_positions(robot.neutral())
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


# ------------------------------------------------------------------------ the command
_EPILOG = """\
trajectories (--trajectory):
  a .csv file with a header: s,x,y,z and either qx,qy,qz,qw or r11,r12,...,r33 (position [m]);
  a .npz file with arrays s (K,) and poses (K, 12) (9 rotation entries row-major, then x,y,z);
  or a generated one on the nominal model, starting at the pose of --q0 (t = s / duration):
    joint:INDEX:AMPLITUDE{sin|cos|ramp}[CYCLES][,...]
        e.g. joint:1:0.5sin or joint:2:0.3cos,4:0.2ramp (joint numbers from 1)
        sin: q0 + A sin(2 pi c t); cos: q0 + A (1 - cos(2 pi c t))/2; ramp: q0 + A t [rad or m]
    line:DX,DY,DZ                     straight tool motion by (DX, DY, DZ) [m], orientation held
    circle:RADIUS[:xy|yz|xz[:TURNS]]  tool circle through the start position [m], default xy
  generated trajectories use --duration and --resolution (grid s = 0, res, ..., duration).

outputs (in --out): result.npz (the TrackResult), metrics.json, joints.csv (s,q1,...,qn),
errors.png, joints.png, exact.urdf (a twin made with --perturb-seed), trajectory.html (--html).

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
    add_model_options(p)
    g = p.add_argument_group("trajectory")
    g.add_argument(
        "--trajectory",
        required=True,
        metavar="T",
        help="a .csv or .npz file, or a spec joint:..., line:..., circle:... (see below)",
    )
    g.add_argument(
        "--duration",
        type=positive_float,
        default=1.0,
        metavar="S",
        help="s range of a generated trajectory (default 1)",
    )
    g.add_argument(
        "--resolution",
        type=positive_float,
        default=1e-3,
        metavar="DS",
        help="grid spacing of a generated trajectory (default 1e-3, the paper's)",
    )
    g.add_argument(
        "--q0",
        metavar="Q",
        help="start configuration, comma list [rad or m] (default 'home': the middle of the "
        "joint ranges +- an alternating offset, the least singular of a few; for a file, "
        "the nominal IK of its first pose from there)",
    )
    add_solver_options(p, default="fpi")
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
        metavar="DIR",
        help="output directory (created if missing; files in it are replaced)",
    )
    g.add_argument("--html", action="store_true", help="also write trajectory.html (3-D view)")
    g.add_argument("--no-plots", action="store_true", help="skip errors.png and joints.png")
    g.add_argument(
        "--tol-position",
        type=positive_float,
        metavar="M",
        help=f"position error [m] above which the run fails (exit 1); default "
        f"{TOL_POSITION_FRACTION:g} x the nominal chain's length",
    )
    g.add_argument(
        "--tol-orientation",
        type=positive_float,
        default=TOL_ORIENTATION,
        metavar="RAD",
        help=f"orientation error [rad] above which the run fails (default {TOL_ORIENTATION:g})",
    )
    g.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    add_common(p)
    p.set_defaults(handler=run)


def _start(args, models: Models):
    """(q0, how it was chosen) before the trajectory is known."""
    from fpik_pin.trajectories import home_configuration

    q0 = parse_q(args.q0, models.nominal)
    if q0 is not None:
        return q0, "given"
    return home_configuration(models.nominal), "home"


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
    )
    if not res.converged:
        info(
            args,
            f"note: the first pose is {res.position_error:.3g} m / {res.orientation_error:.3g} "
            "rad away from the nominal IK's best start; starting there",
        )
    return res.q


def run_metrics(result, models: Models, args, tol_position: float) -> dict[str, Any]:
    """The per-run numbers of metrics.json, with pass/fail and where it failed."""
    from fpik_pin.metrics import summary

    K = len(result.s)
    skip = args.first_points if K > args.first_points else 0
    m = summary(result, skip=skip)
    pe, oe = result.position_error[skip:], result.orientation_error[skip:]
    s = result.s[skip:]
    bad = (pe > tol_position) | (oe > args.tol_orientation)
    out: dict[str, Any] = {
        **m,
        "warmup_points": skip,
        "tol_position": tol_position,
        "tol_orientation": args.tol_orientation,
        "points_over_tolerance": int(bad.sum()),
        "first_over_tolerance_s": float(s[bad][0]) if bad.any() else None,
        "position_max_s": float(s[int(np.argmax(pe))]) if pe.size else None,
        "orientation_max_s": float(s[int(np.argmax(oe))]) if oe.size else None,
        "passed": bool(result.ok and not bad.any() and K > 0),
    }
    steps = result.joint_steps[skip:]
    out["peak_joint_step_s"] = float(s[int(np.argmax(steps))]) if steps.size else None
    out["warnings"] = list(result.warnings)
    return out


def _write_joints_csv(path: Path, result) -> None:
    nq = result.q.shape[1]
    lines = [",".join(["s", *(f"q{i + 1}" for i in range(nq))])]
    for sk, qk in zip(result.s, result.q, strict=True):
        lines.append(",".join(repr(float(v)) for v in (sk, *qk)))
    write_atomic(path, "\n".join(lines) + "\n")


def _output_dir(text: str) -> Path:
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {text!r} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"--out {text!r} cannot be created: {exc.strerror or exc}") from exc
    return out


def run(args: argparse.Namespace) -> int:
    """Runs ``fpik track``; see the parser's help."""
    from fpik_pin import trajectories
    from fpik_pin.plots import error_figure, joints_figure, save_png
    from fpik_pin.tracking import Schedule, track

    models = load_models(args)
    nominal = models.nominal
    plant = make_plant(args, models.exact)
    solver = build_solver(args, plant)
    schedule = Schedule(first=args.iters_first, first_points=args.first_points, rest=args.iters)
    q0, q0_kind = _start(args, models)
    traj = trajectories.load(args.trajectory, nominal, q0, args.duration, args.resolution)
    if not trajectories.is_generated(args.trajectory) and q0_kind == "home":
        q0 = _refine_start(args, nominal, q0, traj.poses[0])
        q0_kind = "nominal IK of the first pose"
    tol_position = args.tol_position or TOL_POSITION_FRACTION * chain_length(nominal)
    if models.exact_kind == "nominal":
        info(args, "note: no --exact or --perturb-seed: the plant is the nominal model itself")
    out = _output_dir(args.out)
    info(
        args,
        f"tracking {len(traj)} grid points of {traj.source} on {nominal.name} "
        f"(frame {nominal.frame}, {nominal.nq} joints) with {solver.name}; real arm: "
        f"{models.exact.source}",
    )
    result = track(
        nominal,
        plant,
        traj.poses,
        q0,
        solver,
        schedule,
        s=traj.s,
        progress=not args.quiet and sys.stderr.isatty(),
    )
    result.meta.update(
        {
            "trajectory": traj.source,
            "exact": models.exact.source,
            "exact_kind": models.exact_kind,
            "q0_kind": q0_kind,
            "perturbation": None if models.report is None else models.report.to_dict(),
        }
    )
    metrics = run_metrics(result, models, args, tol_position)
    metrics.update(
        {
            "robot": result.robot,
            "exact": models.exact.source,
            "trajectory": traj.source,
            "solver_params": result.solver_params,
            "schedule": result.schedule,
            "q0": result.q0.tolist(),
            "perturbation": result.meta["perturbation"],
        }
    )
    # Outputs: every file via a temporary name and a rename.
    result.save(out / "result.npz")
    _write_joints_csv(out / "joints.csv", result)
    if models.exact_xml is not None:
        write_atomic(out / "exact.urdf", models.exact_xml)
    if not args.no_plots and len(result.s):
        save_png(error_figure(result, warmup=metrics["warmup_points"]), out / "errors.png")
        reference = traj.q[: len(result.s)] if traj.q is not None else None
        save_png(joints_figure(result, reference), out / "joints.png")
    if args.html:
        _write_html(result, models, out / "trajectory.html")
    write_atomic(out / "metrics.json", json.dumps(jsonable(metrics), indent=2) + "\n")
    if args.json:
        print(json.dumps(jsonable(metrics), indent=2))
    else:
        _print_summary(args, metrics, out)
    for warning in result.warnings:
        if not args.quiet:
            print(f"fpik track: warning: {warning}", file=sys.stderr)
    if metrics["passed"]:
        return EXIT_OK
    print(f"fpik track: {_failure_line(result, metrics)}", file=sys.stderr)
    return EXIT_FAILED


def _write_html(result, models: Models, path: Path) -> None:
    """The standalone page (viz.write_html is atomic), with the real arm drawn solid."""
    from fpik_pin import viz

    real = models.exact if models.exact is not models.nominal else None
    viz.write_html(result, models.nominal, path, real_robot=real)


def _failure_line(result, m: dict[str, Any]) -> str:
    if not result.ok:
        return (
            f"run stopped early: {result.status} (s = {result.s[-1] if len(result.s) else 0:g}"
            "); outputs written for the points tracked"
        )
    parts = [
        f"trajectory not tracked: {m['points_over_tolerance']} of "
        f"{m['grid_points'] - m['warmup_points']} grid points over tolerance, first at "
        f"s = {m['first_over_tolerance_s']:g}"
    ]
    if m["position_max"] > m["tol_position"]:
        parts.append(
            f"max position error {m['position_max']:.4g} m at s = "
            f"{m['position_max_s']:g} (tolerance {m['tol_position']:.3g} m)"
        )
    if m["orientation_max"] > m["tol_orientation"]:
        parts.append(
            f"max orientation error {m['orientation_max']:.4g} rad at s = "
            f"{m['orientation_max_s']:g} (tolerance {m['tol_orientation']:.3g} rad)"
        )
    return "; ".join(parts)


def _print_summary(args, m: dict[str, Any], out: Path) -> None:
    say(
        args,
        f"  status {m['status']}: {m['grid_points']} points, {m['measurements']} measurements "
        f"({m['dropped']} dropped), {m['wall_time']:.2f} s\n"
        f"  after the first {m['warmup_points']} points: position error rms "
        f"{m['position_rms']:.3g} m, max {m['position_max']:.3g} m (s = {m['position_max_s']:g}); "
        f"orientation error rms {m['orientation_rms']:.3g} rad, max {m['orientation_max']:.3g} "
        f"rad; peak joint step {m['peak_joint_step']:.3g} rad (or m)\n"
        f"  outputs in {out}",
    )


__all__ = [
    "SOLVER_OPTIONS",
    "Models",
    "add_model_options",
    "add_solver_options",
    "build_solver",
    "finite_float",
    "float_list",
    "info",
    "jsonable",
    "load_models",
    "make_plant",
    "parse_q",
    "register",
    "run",
    "write_atomic",
]
