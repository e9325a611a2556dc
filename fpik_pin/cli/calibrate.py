"""``fpik calibrate``: identify a corrected URDF from measured poses (or simulate it)."""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

from fpik_pin import atomic
from fpik_pin.calibration.data import SIGMA_MIN, SIGMA_POSITION_MAX, SIGMA_ROTATION_MAX
from fpik_pin.calibration.plausible import MAX_CORRECTION
from fpik_pin.cli import EXIT_FAILED, EXIT_OK, add_common
from fpik_pin.cli._calibrate_summary import print_summary
from fpik_pin.cli._options import (
    PAPER_ROBOT,
    add_model_options,
    bounded_int,
    check_outputs_spare_inputs,
    default_frame_of,
    info,
    jsonable,
    load_models,
    make_plant,
    nonnegative_int,
    number_in,
    output_path,
    positive_float,
)
from fpik_pin.exceptions import ParameterError
from fpik_pin.pose import pose12, to_quaternion
from fpik_pin.urdf import mesh_locator, with_mesh_names

ORDER = 40

#: The options of a simulated calibration (--excite): its sensor noise and its poses.
_SIMULATION_ONLY = (
    "noise_position",
    "noise_rotation",
    "noise_seed",
    "excite_method",
    "excite_seed",
)

#: Random configurations at which a simulated calibration is compared with its twin.
TWIN_TEST_POSES = 1000
#: Seed of those configurations.
TWIN_TEST_SEED = 2024
#: --max-correction's default as given on the command line.
_DEFAULT_BOUND = ",".join(f"{v:g}" for v in MAX_CORRECTION)
#: Default hold-out tolerance, in units of the position noise std.
TOLERANCE_SIGMAS = 3.0

_EPILOG = f"""\
data (--data): tracking results (.npz from `fpik track`; every iteration's (q, measured) pair
when the run recorded them, else one pair per grid point), pose pairs of your own
(numpy.savez(FILE.npz, q=q, measured=measured)) or CSV files with one sample per row: nq
joint values [rad or m], then 12 pose12 entries (rotation row-major, position [m]) or 3
position entries [m]; an optional header line. Rotations rounded to 4 decimals or more are
taken as the nearest rotation matrix.

simulation (--excite N): N excitation poses (--excite-method random, d-optimal or i-optimal)
measured on the exact arm (--exact URDF, --perturb-seed N, or the paper's exact arm for
--robot {PAPER_ROBOT}) with the sensor noise of --noise-position/--noise-rotation; the result is
compared with that arm at {TWIN_TEST_POSES} random q.

exit codes: 0 calibrated; 1 the fit did not converge (its stop is named), the data cannot
identify every base parameter of --params, or determine the tool position at random poses only
to worse than --tolerance (1 std), or the fit's residual (samples flagged as outliers left
out), the hold-out (under a robust --loss without the held-out samples it rejects) or,
simulated, the twin position RMS exceeds --tolerance (outputs are written); 2 bad input,
including data that need corrections beyond --max-correction (data of another arm, frame, units
or joint order).

--study writes the calibration experiment (report and figures) into --out: a fixed experiment
(the paper arm's S1 and S4, a perturbed panda twin) that takes no model, data or
identification options.

examples:
  fpik calibrate --robot panda --perturb-seed 3 --excite 50 --noise-position 1e-4 \\
      --noise-rotation 1e-4 -o panda_calibrated.urdf
  fpik calibrate --urdf arm.urdf --data run1.npz run2.npz --holdout 0.2 -o arm_calibrated.urdf
  fpik calibrate --study --out calibration_study/
"""


def register(sub: argparse._SubParsersAction) -> None:
    """Adds the ``calibrate`` subcommand."""
    from fpik_pin.calibration import EXCITATION_METHODS, GROUPS, LOSSES
    from fpik_pin.calibration.excitation import MAX_POSES

    p = sub.add_parser(
        "calibrate",
        help="identify a corrected URDF from measured poses (or a simulated excitation)",
        description="Identify corrections of the joint placements, the tool frame, joint "
        "offsets and the sensor's base frame from measured (q, pose) pairs by "
        "Levenberg-Marquardt on the base parameters, and write a corrected URDF (corrections "
        "in the joint origins; it goes straight into `fpik track --urdf/--nominal`).",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_model_options(p, required=False, nominal_flags=("--nominal", "--urdf"))
    g = p.add_argument_group("data")
    which = g.add_mutually_exclusive_group()
    which.add_argument(
        "--data",
        nargs="+",
        metavar="FILE",
        help="result or pose-pair .npz, or pose .csv files (see below)",
    )
    which.add_argument(
        "--excite",
        type=bounded_int(1, MAX_POSES),
        metavar="N",
        help=f"simulate N excitation poses (at most {MAX_POSES})",
    )
    g.add_argument(
        "--excite-method",
        choices=EXCITATION_METHODS,
        default="random",
        help="how --excite chooses poses (default random)",
    )
    g.add_argument(
        "--excite-seed",
        type=nonnegative_int,
        default=0,
        metavar="N",
        help="seed of the excitation poses (default 0)",
    )
    g.add_argument(
        "--grid-only",
        action="store_true",
        help="from tracking results use one pair per grid point even when every iteration "
        "was recorded",
    )
    g = p.add_argument_group("identification")
    g.add_argument(
        "--measure",
        choices=("pose", "position"),
        help="use full poses or positions only (default: what the data have)",
    )
    g.add_argument(
        "--params",
        default="placements,tool",
        metavar="LIST",
        help=f"comma list of parameter groups: {', '.join(GROUPS)} (default placements,tool)",
    )
    g.add_argument(
        "--sigma-position",
        type=number_in(least=SIGMA_MIN, most=SIGMA_POSITION_MAX),
        metavar="M",
        help="position noise std of the data [m] (default: --noise-position when simulating "
        "with noise, else 1e-4)",
    )
    g.add_argument(
        "--sigma-rotation",
        type=number_in(least=SIGMA_MIN, most=SIGMA_ROTATION_MAX),
        metavar="RAD",
        help="rotation noise std [rad] (default: --noise-rotation when simulating, else 1e-4)",
    )
    g.add_argument(
        "--holdout",
        type=number_in(least=0.0, below=1.0),
        default=0.0,
        metavar="FRAC",
        help="fraction of the samples kept out of the fit to validate it (default 0)",
    )
    g.add_argument(
        "--max-correction",
        type=_pair(
            "SHIFT,TURN[,SIZE] (a fraction of the reach, an angle [rad], a fraction of the "
            "arm's size)",
            counts=(2, 3),
        ),
        default=MAX_CORRECTION,
        metavar="SHIFT,TURN[,SIZE]|none",
        help="refuse a calibration that changes the model's predictions at random poses by "
        "more than SHIFT x the arm's reach or TURN rad (RMS), or makes the arm more than "
        "1 + SIZE times larger or smaller: data of another arm, frame, units or joint order "
        f"(default {_DEFAULT_BOUND}; without SIZE its default; none: no bound)",
    )
    g.add_argument(
        "--prior",
        type=_pair("M,RAD (standard deviations [m] and [rad])"),
        metavar="M,RAD",
        help="a Gaussian prior centred on the nominal model: every correction in m has std M, "
        "every one in rad std RAD (the base registration is free); keeps parameters the data "
        "hardly determine near nominal (default: none)",
    )
    g.add_argument(
        "--loss",
        choices=LOSSES,
        default="linear",
        help="linear: least squares (default); huber, soft_l1, cauchy: robust losses that "
        "down-weigh samples beyond the outlier bound; trim: refit without them "
        "(cauchy and trim withstand the most, see docs/calibration.md)",
    )
    g.add_argument(
        "--tolerance",
        type=positive_float,
        metavar="M",
        help=f"predicted, fit residual (without outliers), hold-out (simulated: twin) "
        f"position RMS [m] above which it fails "
        f"(default {TOLERANCE_SIGMAS:g} x the position noise std)",
    )
    g = p.add_argument_group("outputs")
    g.add_argument(
        "-o", "--output", type=output_path, metavar="CALIBRATED.urdf", help="the corrected URDF"
    )
    g.add_argument(
        "--save", type=output_path, metavar="RESULT.json", help="the full calibration result (JSON)"
    )
    g.add_argument("--json", action="store_true", help="print the summary as JSON")
    g.add_argument("--study", action="store_true", help="run the calibration experiment into --out")
    g.add_argument("--out", type=output_path, metavar="DIR", help="--study's output directory")
    g.add_argument("--quick", action="store_true", help="--study with short runs (smoke test)")
    # --study is a fixed experiment: every other option of this command would be ignored
    study_own = {"study", "out", "quick", "help"}
    unused = {
        a.dest: (a.option_strings[0], a.default)
        for a in p._actions
        if a.option_strings and a.dest not in study_own
    }
    # What only --excite reads: given with --data it would be ignored
    simulation_only = {
        a.dest: (a.option_strings[0], a.default) for a in p._actions if a.dest in _SIMULATION_ONLY
    }
    add_common(p)
    p.set_defaults(handler=run, study_unused=unused, simulation_only=simulation_only)


def _pair(meaning: str, counts: tuple[int, ...] = (2,)):
    """An argparse type: ``A,B`` (or as many numbers as ``counts`` allows), > 0, or ``none``."""

    def parse(text: str) -> tuple[float, ...] | None:
        if text.strip().lower() == "none":
            return None
        parts = text.split(",")
        every = "both" if counts == (2,) else "each"
        bad = argparse.ArgumentTypeError(f"{text[:40]!r} must be {meaning}, {every} > 0, or none")
        if len(parts) not in counts:
            raise bad
        try:
            return tuple(number_in(above=0.0)(part) for part in parts)
        except argparse.ArgumentTypeError:
            raise bad from None

    return parse


def _sigma(args: argparse.Namespace, given: float | None, simulated: float) -> float:
    if given is not None:
        return given
    if args.excite is not None and simulated > 0:
        return simulated
    return 1e-4


def run(args: argparse.Namespace) -> int:
    """Runs ``fpik calibrate``."""
    if args.study:
        return _run_study(args)
    if args.nominal is None and args.robot is None:
        raise ParameterError("give the nominal model: --robot NAME or --urdf/--nominal URDF")
    if (args.data is None) == (args.excite is None):
        raise ParameterError("give --data FILE ... or --excite N (one of them)")
    _check_unused(args)
    for target in (args.output, args.save):  # a directory in the way: before the work
        if target:
            atomic.check_target(Path(target))
    check_outputs_spare_inputs(
        (("-o", args.output), ("--save", args.save)),
        [("--urdf", args.nominal), ("--exact", args.exact)]
        + [("--data", d) for d in args.data or ()],
    )
    from fpik_pin.calibration import (
        CalibrationWarning,
        calibrate,
        excitation_poses,
        load_pairs,
    )

    models = load_models(args)
    nominal = models.nominal
    sp = _sigma(args, args.sigma_position, args.noise_position)
    sr = _sigma(args, args.sigma_rotation, args.noise_rotation)
    for flag, value in (("position", sp), ("rotation", sr)):
        if value < SIGMA_MIN:  # the simulated noise, taken as the noise std of the data
            raise ParameterError(
                f"--noise-{flag} {value:g} is below {SIGMA_MIN:g}, so the data's noise std "
                f"(--sigma-{flag}, by default --noise-{flag}) would be too; give --sigma-{flag}"
            )
    if args.data is not None:
        if models.exact_kind not in ("nominal", "paper"):
            raise ParameterError("--exact/--perturb-seed simulate data: use them with --excite")
        q, measured = load_pairs(nominal, args.data, iterations=False if args.grid_only else None)
    else:
        rng = np.random.default_rng(args.excite_seed)
        measure = args.measure or "pose"
        q = excitation_poses(
            nominal,
            args.excite,
            args.excite_method,
            rng=rng,
            measure=measure,
            params=args.params,
            sigma_position=sp,
            sigma_rotation=sr,
        )
        plant = make_plant(args, models.exact)
        measured = np.array([plant.measure(qk) for qk in q])
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always", CalibrationWarning)
        result = calibrate(
            nominal,
            q,
            measured,
            measure=args.measure,
            params=args.params,
            sigma_position=sp,
            sigma_rotation=sr,
            holdout=args.holdout,
            max_correction=args.max_correction,
            prior=args.prior,
            loss=args.loss,
        )
    summary = result.summary()
    tolerance = args.tolerance if args.tolerance is not None else TOLERANCE_SIGMAS * sp
    failures = []
    if not result.converged:
        # A stalled or cut-short fit: its model is not the data's least-squares answer.
        failures.append(f"the fit did not converge (stopped by {result.stop})")
    if not result.identifiable:
        failures.append(
            f"the data identify {result.rank} of {result.structural_rank} base parameters"
        )
    if result.predicted_error > tolerance:
        failures.append(
            f"the data determine the tool position only to {result.predicted_error:.3g} m "
            f"(1 std, RMS at random poses) > tolerance {tolerance:.3g} m"
        )
    # Without the samples flagged as outliers: one bad sample is named in the warnings and
    # would otherwise fail a fit that explains every other sample.
    kept = result.after.position[~np.asarray(result.outliers, dtype=bool)]
    fit_rms = float(np.sqrt(np.mean(kept**2))) if kept.size else math.nan
    if fit_rms > tolerance:
        failures.append(
            f"the fit leaves position residuals of {fit_rms:.3g} m RMS (outliers left out) > "
            f"tolerance {tolerance:.3g} m (the model does not explain the data)"
        )
    held = result.holdout
    if held is not None:
        # Over the held-out samples the fit's loss keeps (all with the linear loss).
        rms, rejected = held.position_rms, len(held.rejected)
        without = f" (without the {rejected} the {result.loss} loss rejects)" if rejected else ""
        if not held.kept.any():
            failures.append(
                f"the {result.loss} loss rejects every held-out sample: the hold-out checks nothing"
            )
        elif rms > tolerance:
            failures.append(
                f"hold-out position RMS {rms:.3g} m{without} > tolerance {tolerance:.3g} m"
            )
    if args.excite is not None:
        rng = np.random.default_rng(TWIN_TEST_SEED)
        qt = np.array([nominal.random_configuration(rng) for _ in range(TWIN_TEST_POSES)])
        twin = result.error_against(models.exact, qt)
        summary["against_exact"] = {"poses": TWIN_TEST_POSES, **twin}
        if twin["position_rms"] > tolerance:
            failures.append(
                f"position RMS against the exact arm {twin['position_rms']:.3g} m > tolerance "
                f"{tolerance:.3g} m"
            )
    if "base" in result.groups:
        # The sensor's frame as `fpik track --base-frame` takes it (the URDF holds no base).
        B = result.base_placement
        summary["base_frame"] = [*B[:3, 3], *to_quaternion(pose12(B[:3, :3], B[:3, 3]))]
    # The corrected URDF's end-effector frame: a new one when no fixed joint carried the tool.
    summary["frame"] = result.frame
    summary["tolerance"] = tolerance
    summary["failures"] = failures
    # -o and --save are one output set: both files are replaced, or neither.
    targets = [(k, Path(v)) for k, v in (("output", args.output), ("saved", args.save)) if v]
    with atomic.file_set([path for _, path in targets]) as tmps:
        for (key, path), tmp in zip(targets, tmps, strict=True):
            if key == "output":
                # Its meshes named so that they are found from where it is written.
                where = mesh_locator(result.package_dirs, path.resolve().parent)
                atomic.write_text(tmp, with_mesh_names(result.urdf(), where))
            else:
                result.save(tmp)
            summary[key] = str(path)
    if "output" in summary:  # it loads with its chain tip, which may lie past result.frame
        summary["default_frame"] = default_frame_of(Path(summary["output"]))
    if args.json:
        print(json.dumps(jsonable(summary), indent=2))
    else:
        print_summary(args, result, summary)
    # On stderr and last, even with --quiet or --json, as fpik track's: why the exit code is 1.
    for failure in failures:
        print(f"fpik calibrate: FAILED: {failure}", file=sys.stderr)
    return EXIT_FAILED if failures else EXIT_OK


def _check_unused(args: argparse.Namespace) -> None:
    """Refuses options a calibration (not --study) would silently ignore.

    Raises:
        ParameterError: --out or --quick without --study, a simulation option with --data or
            --grid-only without it.
    """
    study = [flag for flag, given in (("--out", args.out), ("--quick", args.quick)) if given]
    if study:
        raise ParameterError(
            f"{', '.join(study)}: options of --study only; a calibration writes -o "
            "CALIBRATED.urdf and --save RESULT.json"
        )
    if args.data is None:
        if args.grid_only:
            raise ParameterError(
                "--grid-only: an option of --data (tracking results) only; --excite N "
                "simulates one pair per pose"
            )
        return
    given = [flag for dest, (flag, default) in args.simulation_only.items()
             if getattr(args, dest) != default]  # fmt: skip
    if given:
        raise ParameterError(
            f"{', '.join(given)}: options of the simulation (--excite N) only; the noise std "
            "of --data is --sigma-position / --sigma-rotation"
        )


def _run_study(args: argparse.Namespace) -> int:
    given = [
        flag
        for dest, (flag, default) in args.study_unused.items()
        if getattr(args, dest, default) != default
    ]
    if given:
        raise ParameterError(
            f"--study runs the fixed experiment (the paper arm's S1 and S4, a perturbed panda "
            f"twin) and takes no {', '.join(given)}; to calibrate another arm use e.g. "
            "`fpik calibrate --robot NAME --perturb-seed 0 --excite 50 --noise-position 1e-4 "
            "--noise-rotation 1e-4`"
        )
    if not args.out:
        raise ParameterError("--study needs --out DIR")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {args.out!r} exists and is not a directory")
    from fpik_pin.experiments.calibration_study import run_study

    outputs = run_study(out, quick=args.quick, progress=not args.quiet)
    info(args, f"report:  {outputs['report']}")
    info(args, f"figures: {', '.join(Path(f).name for f in outputs['figures'])}")
    return EXIT_OK
