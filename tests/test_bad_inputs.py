"""The bad-input corpus: every case gets a specific FpikError subclass naming the problem.

Library cases run through the public API; CLI cases run ``fpik_pin.cli.main`` and check exit
code 2, exactly one line on stderr and no traceback. Files live in ``tests/bad_inputs/``
(``chain.urdf`` is the valid 3-joint reference the other URDFs break); the rest are generated
here. Some cases are also tested, with more detail, in test_robot.py, test_tracking.py,
test_plant.py and test_solvers.py; this file exercises every one in one parametrized place.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.exceptions import (
    ConfigurationError,
    FpikError,
    FrameNotFoundError,
    MeasurementError,
    ParameterError,
    PoseError,
    ResultFileError,
    RobotNotFoundError,
    UnsupportedJointError,
    URDFError,
)
from tests.helpers import cached_chain as chain
from tests.helpers import cached_exact as exact
from tests.helpers import cached_nominal as nominal

BAD = Path(__file__).resolve().parent / "bad_inputs"
CHAIN = BAD / "chain.urdf"

#: Start configuration of the corpus runs on the paper arm [rad].
Q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
TINY = fp.Schedule(first=2, first_points=1, rest=1)


def chain_text(old: str, new: str) -> str:
    """chain.urdf with one edit (for cases that need no file of their own)."""
    text = CHAIN.read_text()
    assert old in text
    return text.replace(old, new, 1)


def good_targets(points: int = 3) -> np.ndarray:
    return np.array([nominal().pose12(Q0 + 1e-3 * k) for k in range(points)])


def with_row(edit: Callable[[np.ndarray], None]) -> np.ndarray:
    """Three good targets with row 1 edited in place."""
    targets = good_targets()
    edit(targets[1])
    return targets


def run_track(targets=None, q0=Q0, plant=None, solver=None, **kwargs):
    targets = good_targets() if targets is None else targets
    plant = fp.ModelPlant(exact()) if plant is None else plant
    solver = fp.PseudoinverseSolver() if solver is None else solver
    return fp.track(nominal(), plant, targets, q0, solver, TINY, **kwargs)


def run_solve(target=None, q0=Q0, plant=None, **kwargs):
    target = nominal().pose12(Q0) if target is None else target
    plant = fp.ModelPlant(exact()) if plant is None else plant
    return fp.solve(nominal(), plant, target, q0, **kwargs)


def scaled_rotation(x: np.ndarray) -> None:
    x[:9] *= 2.0


def reflected_rotation(x: np.ndarray) -> None:
    x[6:9] *= -1.0  # third row negated: orthonormal, det = -1


def skewed_rotation(x: np.ndarray) -> None:
    x[1] += 1e-3  # far beyond ORTHONORMAL_TOL = 1e-6


class Plant:
    """A scripted plant: ``reading(call, q)`` returns the pose or raises."""

    def __init__(self, reading: Callable[[int, np.ndarray], object], nq: int | None = 8):
        if nq is not None:
            self.nq = nq
        self._reading = reading
        self.calls = 0

    def measure(self, q):
        self.calls += 1
        return self._reading(self.calls, q)


def lost(call, q):
    raise MeasurementError("tracker lost sight of the marker")


def nan_reading(call, q):
    return np.full(12, np.nan)


def short_reading(call, q):
    return exact().pose12(q)[:9]


def text_reading(call, q):
    return "pose unavailable"


@dataclass(frozen=True)
class Case:
    """One bad input: what to call, the error class expected and a message fragment."""

    id: str
    call: Callable[[], object]
    error: type[FpikError]
    match: str


def urdf(name: str, error: type[FpikError], match: str) -> Case:
    return Case(f"urdf-{name}", lambda: fp.Robot.from_urdf(BAD / name), error, match)


def urdf_string(id_: str, old: str, new: str, error: type[FpikError], match: str) -> Case:
    return Case(id_, lambda: fp.Robot.from_urdf_string(chain_text(old, new)), error, match)


LIBRARY_CASES = [
    # --- URDF files and models ------------------------------------------------------
    urdf("missing.urdf", URDFError, "does not exist"),
    Case("urdf-directory", lambda: fp.Robot.from_urdf(BAD), URDFError, "is not a file"),
    urdf("empty.urdf", URDFError, "is empty"),
    urdf("whitespace.urdf", URDFError, "is empty"),
    urdf("not_xml.urdf", URDFError, "not well-formed XML"),
    urdf("binary.urdf", URDFError, "cannot be read"),
    urdf("truncated.urdf", URDFError, "not well-formed XML"),
    urdf("not_a_robot.urdf", URDFError, "root element <sdf>"),
    urdf("bad_number.urdf", URDFError, "could not convert string to float"),
    urdf("loop.urdf", URDFError, "kinematic loop"),
    urdf("two_roots.urdf", URDFError, "exactly one root link"),
    urdf("dangling_joint.urdf", URDFError, 'link "l3_missing", which does not exist'),
    urdf("no_movable_joint.urdf", UnsupportedJointError, "no movable joint"),
    urdf("floating_joint.urdf", UnsupportedJointError, 'joint "j1" .* type FreeFlyer'),
    urdf("planar_joint.urdf", UnsupportedJointError, 'joint "j1" .* type Planar'),
    urdf("mimic_joint.urdf", UnsupportedJointError, 'joint "j2" .* mimic joint'),
    urdf("duplicate_link.urdf", URDFError, 'two links named "l2"'),
    urdf("duplicate_joint.urdf", URDFError, 'two joints named "j2"'),
    urdf("unknown_joint_type.urdf", URDFError, 'joint "j2" has type "hinge"'),
    urdf("zero_axis.urdf", URDFError, 'joint "j2" has axis .* no direction'),
    urdf_string(
        "urdf-tiny-axis",
        '<axis xyz="0 1 0"/>',
        '<axis xyz="0 1e-300 0"/>',
        URDFError,
        'joint "j2" has axis',
    ),
    urdf_string(
        "urdf-nan-origin",
        '<origin xyz="0 0 0.4"/>',
        '<origin xyz="0 nan 0.4"/>',
        URDFError,
        'joint "j2" has a non-finite origin',
    ),
    urdf_string(
        "urdf-inf-rpy",
        '<origin xyz="0 0 0.4"/>',
        '<origin xyz="0 0 0.4" rpy="inf 0 0"/>',
        URDFError,
        'joint "j2" has a non-finite origin',
    ),
    urdf_string(
        "urdf-reversed-limits",
        'lower="-2" upper="2"',
        'lower="2" upper="-2"',
        URDFError,
        'joint "j1" has limits lower = 2.0, upper = -2.0',
    ),
    Case(
        "frame-unknown",
        lambda: fp.Robot.from_urdf(CHAIN, frame="gripper"),
        FrameNotFoundError,
        'Frame "gripper" not found; frames: .*tool',
    ),
    Case(
        "frame-not-moved",
        lambda: fp.Robot.from_urdf(CHAIN, frame="base"),
        UnsupportedJointError,
        'frame "base" .* not moved by any joint',
    ),
    Case(
        "robot-unknown",
        lambda: fp.Robot.from_example_robot_data("panda7"),
        RobotNotFoundError,
        'Robot "panda7" not available; arms: .*panda',
    ),
    Case(
        "paper-arm-variant",
        lambda: fp.paper_arm("calibrated"),
        ParameterError,
        'variant "calibrated" unknown',
    ),
    # --- joint configurations -------------------------------------------------------
    Case(
        "q-too-short",
        lambda: chain().pose12(np.zeros(2)),
        ConfigurationError,
        r"q has shape \(2,\); corpus_chain expects shape \(3,\)",
    ),
    Case(
        "q-too-long",
        lambda: chain().jacobian12(np.zeros(4)),
        ConfigurationError,
        r"expects shape \(3,\)",
    ),
    Case(
        "q-matrix",
        lambda: chain().pose12(np.zeros((1, 3))),
        ConfigurationError,
        r"q has shape \(1, 3\)",
    ),
    Case(
        "q-nan",
        lambda: chain().pose12(np.array([0.0, np.nan, 0.0])),
        ConfigurationError,
        r"non-finite entries at indices \[1\]",
    ),
    Case(
        "q-inf",
        lambda: chain().jacobian6(np.array([np.inf, 0.0, -np.inf])),
        ConfigurationError,
        r"non-finite entries at indices \[0, 2\]",
    ),
    Case(
        "q0-nan-track",
        lambda: run_track(q0=np.r_[Q0[:7], np.nan]),
        ConfigurationError,
        r"indices \[7\]",
    ),
    Case(
        "q0-wrong-length-solve",
        lambda: run_solve(q0=Q0[:7]),
        ConfigurationError,
        r"expects shape \(8,\)",
    ),
    # --- target poses and trajectories ----------------------------------------------
    Case(
        "targets-nan",
        lambda: run_track(with_row(lambda x: x.__setitem__(10, np.nan))),
        PoseError,
        "row 1 has non-finite entries",
    ),
    Case(
        "targets-inf",
        lambda: run_track(with_row(lambda x: x.__setitem__(0, np.inf))),
        PoseError,
        "row 1 has non-finite entries",
    ),
    Case(
        "target-nan-solve",
        lambda: run_solve(np.full(12, np.nan)),
        PoseError,
        "target row 0 has non-finite entries",
    ),
    Case(
        "targets-11-columns",
        lambda: run_track(good_targets()[:, :11]),
        PoseError,
        r"shape \(3, 11\); expected \(K, 12\)",
    ),
    Case(
        "targets-one-row-1d",
        lambda: run_track(good_targets()[0]),
        PoseError,
        r"shape \(12,\); expected \(K, 12\)",
    ),
    Case(
        "targets-3d",
        lambda: run_track(good_targets()[None]),
        PoseError,
        r"shape \(1, 3, 12\)",
    ),
    Case(
        "target-13-entries",
        lambda: run_solve(np.zeros(13)),
        PoseError,
        r"target has shape \(13,\); a pose12 vector has shape \(12,\)",
    ),
    Case(
        "targets-scaled-rotation",
        lambda: run_track(with_row(scaled_rotation)),
        PoseError,
        "row 1: rotation entries are not a rotation matrix",
    ),
    Case(
        "targets-reflection",
        lambda: run_track(with_row(reflected_rotation)),
        PoseError,
        r"row 1: rotation entries are not a rotation matrix .*det = -1",
    ),
    Case(
        "targets-skewed-rotation",
        lambda: run_track(with_row(skewed_rotation)),
        PoseError,
        r"row 1: .*max \|RᵀR - I\| = 0.001",
    ),
    Case(
        "trajectory-empty",
        lambda: run_track(np.zeros((0, 12))),
        PoseError,
        "targets is empty",
    ),
    Case(
        "s-wrong-length",
        lambda: run_track(s=np.arange(2) * 1e-3),
        ParameterError,
        r"s must be finite grid values of shape \(3,\), got shape \(2,\)",
    ),
    Case(
        "s-nan",
        lambda: run_track(s=np.array([0.0, np.nan, 2e-3])),
        ParameterError,
        "s must be finite",
    ),
    # --- parameters -----------------------------------------------------------------
    Case("R_a-zero", lambda: fp.FPISolver(R_a=0.0), ParameterError, "R_a must be .* >= 1e-09"),
    Case("R_a-negative", lambda: fp.FPISolver(R_a=-100.0), ParameterError, "R_a must be"),
    Case("R_a-nan", lambda: fp.FPISolver(R_a=np.nan), ParameterError, "R_a must be"),
    Case("R_a-word", lambda: fp.FPISolver(R_a="large"), ParameterError, 'R_a .* "auto"'),
    Case("lambda_a-zero", lambda: fp.FPISolver(lambda_a=0.0), ParameterError, "lambda_a must"),
    Case(
        "lambda_a-negative",
        lambda: fp.FPISolver(lambda_a=-5e-4),
        ParameterError,
        r"lambda_a must be a finite number > 0 or \"auto\", got -0.0005",
    ),
    Case("F-all-zero", lambda: fp.FPISolver(F=0.0), ParameterError, "F must have at least one"),
    Case("F-negative", lambda: fp.FPISolver(F=-0.1), ParameterError, r"F entries .* \[0, 1\]"),
    Case(
        "F-above-one",
        lambda: fp.PseudoinverseSolver(F=[1.0] * 11 + [1.5]),
        ParameterError,
        r"F entries must lie in \[0, 1\]",
    ),
    Case("F-wrong-size", lambda: fp.FPISolver(F=[1.0] * 5), ParameterError, "F has 5 entries"),
    Case("W-negative", lambda: fp.FPISolver(W=-0.5), ParameterError, r"W entries .* \(0, 1\]"),
    Case("W-above-one", lambda: fp.DampedLeastSquaresSolver(W=2.0), ParameterError, "W entries"),
    Case(
        "W-wrong-size",
        lambda: run_track(solver=fp.FPISolver(W=[1.0, 0.5])),
        ParameterError,
        "W has 2 entries; expected 1 or 8",
    ),
    Case(
        "noise-negative",
        lambda: fp.ModelPlant(exact(), noise_std_position=-1e-3),
        ParameterError,
        "noise_std_position must be a finite number >= 0",
    ),
    Case(
        "noise-nan",
        lambda: fp.ModelPlant(exact(), noise_std_rotation=np.nan),
        ParameterError,
        "noise_std_rotation must be",
    ),
    Case(
        "noise-inf",
        lambda: fp.ModelPlant(exact(), noise_std_position=np.inf),
        ParameterError,
        "noise_std_position must be",
    ),
    Case("gain-zero", lambda: fp.JacobianTransposeSolver(gain=0.0), ParameterError, "gain must"),
    Case(
        "schedule-zero",
        lambda: fp.Schedule(first=0),
        ParameterError,
        "schedule first must be an integer from 1",
    ),
    Case(
        "schedule-float",
        lambda: fp.Schedule(rest=2.5),
        ParameterError,
        "schedule rest must be an integer",
    ),
    Case(
        "solver-unknown",
        lambda: fp.make_solver("newton"),
        ParameterError,
        'solver "newton" unknown; solvers: fpi',
    ),
    Case(
        "solver-bad-keyword",
        lambda: fp.make_solver("pinv", R_a=100.0),
        ParameterError,
        'bad parameters for solver "pinv"',
    ),
    Case(
        "solve-max-iter",
        lambda: run_solve(max_iter=0),
        ParameterError,
        "max_iter must be >= 1",
    ),
    Case(
        "solve-tolerance",
        lambda: run_solve(tol_position=-1e-6),
        ParameterError,
        "tol_position must be a finite number > 0",
    ),
    Case(
        "oracle-without-model",
        lambda: fp.make_solver("oracle", plant=Plant(lost)),
        ParameterError,
        "needs a ModelPlant",
    ),
    # --- plants ---------------------------------------------------------------------
    Case(
        "plant-other-size",
        lambda: run_track(plant=fp.ModelPlant(chain())),
        ConfigurationError,
        "plant has nq = 3, the nominal robot paper_nominal has nq = 8",
    ),
    Case(
        "plant-without-nq",
        lambda: run_track(plant=Plant(lost, nq=None)),
        ConfigurationError,
        "plant has nq = None",
    ),
    Case(
        "plant-raises-at-start",
        lambda: run_track(plant=Plant(lost)),
        MeasurementError,
        r"first measurement \(at q0\) failed",
    ),
    Case(
        "plant-nan-at-start",
        lambda: run_solve(plant=Plant(nan_reading)),
        MeasurementError,
        r"first measurement \(at q0\) failed",
    ),
    Case(
        "plant-wrong-shape",
        lambda: run_track(plant=Plant(short_reading)),
        MeasurementError,
        r"plant returned shape \(9,\); a pose12 of shape \(12,\) or a position",
    ),
    # A plant that fails after a good start stops the run with a status and keeps what was
    # tracked: tests/test_tracking.py::test_a_plant_fault_mid_run_keeps_the_tracked_points.
    Case(
        "plant-returns-text",
        lambda: run_track(plant=Plant(text_reading)),
        MeasurementError,
        "not a numeric pose",
    ),
    # --- result files ---------------------------------------------------------------
    Case(
        "result-missing",
        lambda: fp.TrackResult.load(BAD / "no_such_result.npz"),
        ResultFileError,
        "does not exist",
    ),
    Case(
        "result-not-npz",
        lambda: fp.TrackResult.load(BAD / "chain.urdf"),
        ResultFileError,
        "unreadable or truncated",
    ),
]


@pytest.mark.parametrize("case", LIBRARY_CASES, ids=lambda c: c.id)
def test_library_bad_input_raises_a_specific_error(case):
    with pytest.raises(case.error, match=case.match) as info:
        case.call()
    message = str(info.value)
    assert "\n" not in message, "an error message is one line"
    assert type(info.value) is not FpikError, "a specific subclass, not the base class"


def test_the_corpus_is_large_and_ids_are_unique():
    ids = [case.id for case in LIBRARY_CASES]
    assert len(ids) == len(set(ids))
    assert len(ids) >= 30
    # Every file in the folder is used by a case (chain.urdf and missing_mesh.urdf below).
    used = {c.id.removeprefix("urdf-") for c in LIBRARY_CASES if c.id.startswith("urdf-")}
    files = {p.name for p in BAD.glob("*.urdf")} - {"chain.urdf", "missing_mesh.urdf"}
    assert files <= used


@pytest.mark.parametrize(
    ("name", "nq"),
    [("chain.urdf", 3), ("missing_mesh.urdf", 3)],
)
def test_tolerated_inputs_load_with_working_kinematics(name, nq):
    """Meshes are for viewing only: a URDF whose mesh files are missing still loads."""
    robot = fp.Robot.from_urdf(BAD / name)
    assert robot.nq == nq and robot.frame == "tool"
    np.testing.assert_allclose(robot.pose12(np.zeros(nq))[9:], [0.4, 0.0, 0.7], atol=1e-12)


def test_a_non_unit_axis_is_normalized():
    stretched = fp.Robot.from_urdf_string(chain_text('<axis xyz="0 1 0"/>', '<axis xyz="0 2 0"/>'))
    q = np.array([0.1, 0.5, 0.05])
    np.testing.assert_allclose(stretched.pose12(q), chain().pose12(q), atol=1e-12)


def test_broken_xml_does_not_log_a_recovery_attempt(caplog):
    """yourdfpy's recover-mode fallback would log two lines before the error (CLI noise)."""
    with pytest.raises(URDFError):
        fp.Robot.from_urdf(BAD / "truncated.urdf")
    assert not caplog.records


# ------------------------------------------------------------------------------------ CLI
def bad(name: str) -> str:
    return str(BAD / name)


#: Keeps the CLI runs of the corpus short.
QUICK = ["--quiet", "--no-plots", "--iters-first", "2", "--first-points", "1", "--iters", "1"]


def track_args(*extra: str, trajectory: str = bad("traj_good.csv")) -> list[str]:
    """``fpik track`` on the paper arm with a valid trajectory unless overridden."""
    return ["track", "--robot", "paper", "--trajectory", trajectory, *QUICK, *extra]


def cli_track_file(name: str, fragment: str) -> tuple[str, list[str], str]:
    return (f"track-{name}", track_args(trajectory=bad(name)), fragment)


CLI_CASES = [
    # --- trajectory files -----------------------------------------------------------
    cli_track_file("traj_empty.csv", "is empty (a header row is needed)"),
    cli_track_file("traj_header_only.csv", "no data rows"),
    cli_track_file("traj_no_orientation.csv", "missing column(s) qx, qy, qz, qw"),
    cli_track_file("traj_euler_angles.csv", "missing column(s) qx, qy, qz, qw"),
    cli_track_file("traj_extra_column.csv", "unknown column(s) speed"),
    cli_track_file("traj_short_row.csv", "line 4: 7 fields, the header has 8"),
    cli_track_file("traj_not_a_number.csv", "line 4, column x: 'abc' is not a number"),
    cli_track_file("traj_nan.csv", "line 4, column x: nan is not finite"),
    cli_track_file("traj_s_not_increasing.csv", "s must increase strictly"),
    cli_track_file("traj_quaternion_not_unit.csv", "has norm 100; a unit quaternion is needed"),
    cli_track_file("traj_matrix_not_rotation.csv", "not a rotation matrix"),
    cli_track_file("traj_millimetres.csv", "positions must be in metres"),
    cli_track_file("traj_wrong_arrays.npz", "missing array(s) s, poses"),
    cli_track_file("traj_wrong_shape.npz", r"poses has shape (3, 7)"),
    cli_track_file("traj_truncated.npz", "is not a readable .npz"),
    cli_track_file("traj_unknown_kind.dat", "unknown kind"),
    cli_track_file("traj_missing.csv", "does not exist"),
    ("track-bad-spec", track_args(trajectory="spiral:3"), "unknown kind"),
    ("track-bad-joint-spec", track_args(trajectory="joint:9:0.5sin"), "joint"),
    # --- models ---------------------------------------------------------------------
    (
        "track-urdf-loop",
        ["track", "--nominal", bad("loop.urdf"), "--trajectory", "line:0.1,0,0", *QUICK],
        "kinematic loop",
    ),
    (
        "track-urdf-truncated",
        ["track", "--nominal", bad("truncated.urdf"), "--trajectory", "line:0.1,0,0", *QUICK],
        "not well-formed XML",
    ),
    (
        "track-urdf-unknown-joint-type",
        [
            "track",
            "--nominal",
            bad("unknown_joint_type.urdf"),
            "--trajectory",
            "line:0.1,0,0",
            *QUICK,
        ],
        'has type "hinge"',
    ),
    (
        "track-urdf-missing",
        ["track", "--nominal", bad("missing.urdf"), "--trajectory", "line:0.1,0,0", *QUICK],
        "does not exist",
    ),
    (
        "track-urdf-floating",
        ["track", "--nominal", bad("floating_joint.urdf"), "--trajectory", "line:0.1,0,0", *QUICK],
        "FreeFlyer",
    ),
    (
        "track-robot-unknown",
        ["track", "--robot", "pandaa", "--trajectory", "line:0,0,0.1"],
        "pandaa",
    ),
    ("track-frame-unknown", track_args("--frame", "gripper"), 'Frame "gripper" not found'),
    (
        "perturb-urdf-mimic",
        ["perturb", bad("mimic_joint.urdf"), "-o", bad("never_written.urdf"), "--quiet"],
        "mimic joint",
    ),
    # --- configurations and targets -------------------------------------------------
    ("track-q0-short", track_args("--q0", "0,0,0"), "--q0 has 3 values; paper_nominal has 8"),
    ("track-q0-nan", track_args("--q0", "0,0,0,0,0,0,0,nan"), "non-finite"),
    (
        "solve-quaternion-not-unit",
        ["solve", "--robot", "paper", "--position", "7,0,12", "--quat", "0,0,0,2", "--quiet"],
        "unit quaternion",
    ),
    (
        "solve-position-two-values",
        ["solve", "--robot", "paper", "--position", "7,0", "--quat", "0,0,0,1", "--quiet"],
        "--position needs 3 values",
    ),
    # --- parameters -----------------------------------------------------------------
    ("track-R_a-zero", track_args("--R-a", "0"), "--R-a: R_a must be a finite number >= 1e-09"),
    ("track-lambda_a-negative", track_args("--lambda-a", "-1e-4"), "lambda"),
    ("track-F-above-one", track_args("--F", "1.5"), "[0, 1]"),
    ("track-W-zero", track_args("--W", "0"), "(0, 1]"),
    ("track-noise-negative", track_args("--noise-position", "-1e-3"), "noise"),
    # No sensor: 1e300 rad made NaN readings (dropped in one lane, a stop in the other).
    ("track-noise-rotation-absurd", track_args("--noise-rotation", "1e300"), "--noise-rotation"),
    ("track-noise-position-absurd", track_args("--noise-position", "2e3"), "<= 1000"),
    ("track-solver-unknown", track_args("--solver", "newton"), "newton"),
    ("track-option-of-another-solver", track_args("--solver", "pinv", "--R-a", "50"), "--R-a"),
    ("track-iters-zero", track_args("--iters", "0"), "--iters"),
    # --- results and usage ----------------------------------------------------------
    ("view-result-missing", ["view", bad("no_such_result.npz"), "--no-wait"], "does not exist"),
    ("view-result-not-npz", ["view", bad("chain.urdf"), "--no-wait"], "unreadable"),
    ("command-unknown", ["teleport"], "teleport"),
    ("option-missing", ["track", "--robot", "paper"], "--trajectory"),
]


@pytest.mark.parametrize(
    ("args", "fragment"), [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES]
)
def test_cli_bad_input_exits_2_with_one_line(args, fragment, tmp_path, capfd):
    from fpik_pin.cli import main

    if args[0] == "track" and "--out" not in args:
        args = [*args, "--out", str(tmp_path / "out")]
    code = main(args)
    out, err = capfd.readouterr()
    assert code == 2, f"exit {code}; stderr: {err!r}"
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {lines!r}"
    assert "Traceback" not in err and "Traceback" not in out
    assert fragment in lines[0]
    assert not (BAD / "never_written.urdf").exists()


def test_cli_corpus_is_large_and_ids_are_unique():
    ids = [c[0] for c in CLI_CASES]
    assert len(ids) == len(set(ids)) and len(ids) >= 30
    used = {c[1][c[1].index("--trajectory") + 1] for c in CLI_CASES if "--trajectory" in c[1]}
    files = {bad(p.name) for p in BAD.glob("traj_*")} - {bad("traj_good.csv")}
    assert files <= used, f"trajectory files without a CLI case: {sorted(files - used)}"


def test_trajectory_in_millimetres_is_caught_by_the_library():
    from fpik_pin import trajectories
    from fpik_pin.exceptions import TrajectoryError

    with pytest.raises(TrajectoryError, match=r"pose \d is .* m from the first joint"):
        trajectories.load(bad("traj_millimetres.csv"), nominal(), Q0)
    # The same file in metres passes, and so does a far but plausible (unreachable) target.
    assert len(trajectories.load(bad("traj_good.csv"), nominal(), Q0)) == 3
    reach = trajectories.reach(nominal())
    far = trajectories.Trajectory(np.zeros(1), good_targets(1), "far")
    far.poses[0, 9:] = [3.0 * reach, 0.0, 0.0]
    assert trajectories.check_reach(far, nominal()) is far
    # Distances whose squares overflow are still told in metres, not as "inf m".
    for huge in (1e200, 1e308):
        far.poses[0, 9:] = [huge, -huge, 0.0] if huge < 1e300 else [huge, 0.0, 0.0]
        with pytest.raises(TrajectoryError) as e:
            trajectories.check_reach(far, nominal())
        assert "inf" not in str(e.value) and "e+" in str(e.value).split(" m from")[0]
