"""A second hostile corpus (issue 17): new cases for each group's rule, found by probing.

Each case failed before its fix (a raw Python error, a silent acceptance, a NaN, a lost run)
unless marked "held". Groups: 1 parameters (library and CLI), 2 result files, 3 file output
(see also tests/test_output_sets.py), 4 the plant contract, 5 URDF edge cases, 6 batches.
"""

from __future__ import annotations

import json
import re
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin import metrics, perturb
from fpik_pin.batch import TaskFailure, TrackTask, track_batch
from fpik_pin.exceptions import (
    BatchError,
    ConfigurationError,
    FpikError,
    MeasurementError,
    ParameterError,
    ResultFileError,
    URDFError,
)
from tests.helpers import Q0, assert_bad_input, chain_urdf, scenario1_targets
from tests.helpers import cached_chain as chain
from tests.helpers import cached_exact as exact
from tests.helpers import cached_nominal as nominal

CHAIN = Path(__file__).resolve().parent / "bad_inputs" / "chain.urdf"
TINY = fp.Schedule(first=2, first_points=1, rest=1)
#: One pinv iteration per 0.01 rad grid step leaves a second-order error [m].
ONE_STEP_TOL = 1e-6


def targets(points: int = 3) -> np.ndarray:
    return scenario1_targets(nominal(), points)


def plant() -> fp.ModelPlant:
    return fp.ModelPlant(exact())


def run_track(p=None, solver=None, **kwargs):
    kwargs.setdefault("schedule", TINY)
    return fp.track(nominal(), plant() if p is None else p, kwargs.pop("targets", targets()),
                    kwargs.pop("q0", Q0), solver or fp.PseudoinverseSolver(), **kwargs)  # fmt: skip


def calibration_data(n: int = 30):
    rng = np.random.default_rng(0)
    q = np.array([nominal().random_configuration(rng) for _ in range(n)])
    return q, np.array([exact().pose12(qk) for qk in q])


def started_tracker(**kwargs) -> fp.Tracker:
    t = fp.Tracker(nominal(), **kwargs)
    t.reset(Q0, exact().pose12(Q0))
    return t


def chain_text(*pairs: str) -> str:
    text = CHAIN.read_text()
    for old, new in zip(pairs[::2], pairs[1::2], strict=True):
        assert old in text
        text = text.replace(old, new, 1)
    return text


def urdf(*pairs: str):
    return lambda: fp.Robot.from_urdf_string(chain_text(*pairs))


@dataclass(frozen=True)
class Case:
    id: str
    call: object
    error: type[FpikError]
    match: str


O2, A2, L3 = '<origin xyz="0 0 0.4"/>', '<axis xyz="0 1 0"/>', 'lower="-0.2" upper="0.2"'
ONE_JOINT = ('<parent link="l1"/><child link="l2"/>', '<parent link="l2"/><child link="l2"/>')

CASES = [
    # --- 1. parameters: type, finiteness, range; bounded work and allocations -------------
    Case("pointik-restarts-huge", lambda: fp.PointIK(nominal(), plant(), restarts=10**12),
         ParameterError, "restarts must be <= 1e"),
    Case("pointik-max-iter-huge", lambda: fp.PointIK(nominal(), plant(), max_iter=10**15),
         ParameterError, "max_iter must be <= 1e"),
    Case("tracker-start-nan-reading", lambda: fp.Tracker(nominal()).start(Q0, np.full(12, np.nan)),
         MeasurementError, "the first measurement .* not finite"),
    Case("tracker-start-short-q0", lambda: fp.Tracker(nominal()).start(Q0[:3], targets()[0]),
         ConfigurationError, r"q has shape \(3,\)"),
    Case("tracker-start-text-reading", lambda: fp.Tracker(nominal()).start(Q0, "pose"),
         MeasurementError, "not a numeric pose"),
    Case("tracker-view-text", lambda: fp.Tracker(nominal(), view="meshcat"), ParameterError,
         r"view must have an update\(q, target, measured\) method, got str"),
    Case("track-view-text", lambda: run_track(view="meshcat"), ParameterError, "view must have"),
    Case("track-schedule-raises", lambda: run_track(schedule=lambda k: 1 // 0), ParameterError,
         r"schedule\(0\) raised ZeroDivisionError"),
    Case("track-targets-too-many-rows", lambda: run_track(
         targets=np.broadcast_to(targets()[0], (10**8, 12))), ParameterError,
         "targets has 100000000 rows; at most 1e"),
    Case("paper-schedule-negative-point", lambda: fp.PAPER_SCHEDULE(-1), ParameterError,
         "grid point k must be a whole number >= 0, got -1"),
    Case("paper-schedule-text-point", lambda: fp.PAPER_SCHEDULE("1"), ParameterError,
         "got '1'"),
    Case("fpi-W-matrix-one-line", lambda: fp.FPISolver(W=np.ones((2, 4))), ParameterError,
         r"W must be .* got array\(\[\[1., 1., 1., 1.\], \[1."),
    Case("krylov-sweeps-beyond-float", lambda: fp.KrylovFPISolver(sweeps=-(10**400)),
         ParameterError, "sweeps must be an integer >= 1"),
    Case("pinv-gain-beyond-float", lambda: fp.PseudoinverseSolver(gain=10**400), ParameterError,
         "gain must be a finite number"),
    Case("solver-reset-short-q0", lambda: fp.PseudoinverseSolver().reset(nominal(), Q0[:2]),
         ConfigurationError, r"q has shape \(2,\)"),
    Case("solver-reset-robot-name", lambda: fp.PseudoinverseSolver().reset("paper", Q0),
         ParameterError, "robot must be a fpik_pin Robot, got str"),
    Case("compliance-robot-name", lambda: fp.GravityCompliancePlant("panda", 3000.0),
         ParameterError, "robot must be a fpik_pin Robot, got str"),
    Case("compliance-stiffness-text", lambda: fp.GravityCompliancePlant(exact(), "3000"),
         ParameterError, "stiffness must hold real numbers"),
    Case("compliance-noise-text", lambda: fp.GravityCompliancePlant(exact(), 3000.0, "0.1"),
         ParameterError, "noise_std_position must be a finite number >= 0, got '0.1'"),
    Case("lock-joint-text-value", lambda: nominal().with_locked_joints({"joint1": "0"}),
         ConfigurationError, "cannot be locked at '0'"),
    Case("lock-joint-not-a-dict", lambda: nominal().with_locked_joints("j1"),
         ConfigurationError, "values must be a dict of joint name -> position, got str"),
    Case("krylov-sweeps-beyond-2-53", lambda: fp.KrylovFPISolver(sweeps=10**400), ParameterError,
         r"sweeps must be an integer <= 2\*\*53, got 1000"),
    Case("urdf-package-dirs-text", lambda: fp.Robot.from_urdf(CHAIN, package_dirs="abc"),
         URDFError, "package_dirs must be a list of directories, got 'abc'"),
    Case("urdf-package-dirs-number", lambda: fp.Robot.from_urdf(CHAIN, package_dirs=[5]),
         URDFError, r"package_dirs\[0\] must be a file path"),
    Case("plane-rotation-nan", lambda: fp.plane_rotation(np.array([np.nan, 1.0]), np.ones(2)),
         ParameterError, "u and v must have finite entries"),
    Case("plane-rotation-lengths", lambda: fp.plane_rotation(np.ones(3), np.ones(4)),
         ParameterError, r"u and v must be vectors of one length, got \(3,\), \(4,\)"),
    Case("plane-rotation-fraction-nan", lambda: fp.plane_rotation(np.ones(3), np.eye(3)[0],
         float("nan")), ParameterError, "fraction must be a finite number, got nan"),
    Case("plane-rotation-fraction-text", lambda: fp.plane_rotation(np.ones(3), np.eye(3)[0], "1"),
         ParameterError, "fraction must be a finite number, got '1'"),
    Case("plane-rotation-text", lambda: fp.plane_rotation("abc", "abd"), ParameterError,
         "u must hold real numbers"),
    Case("rotation-identity-negative", lambda: fp.PlaneRotation.identity(-1), ParameterError,
         "n must be a whole number >= 1"),
    Case("rotation-identity-huge", lambda: fp.PlaneRotation.identity(10**10), ParameterError,
         r"n must be a whole number >= 1 and <= 1e\+07"),
    Case("rotation-identity-float", lambda: fp.PlaneRotation.identity(2.5), ParameterError,
         "got 2.5"),
    Case("rotation-matrix-huge", lambda: fp.PlaneRotation.identity(10**6).matrix(),
         ParameterError, r"a 1000000x1000000 matrix is too large"),
    Case("rotation-angle-nan", lambda: fp.PlaneRotation(np.eye(2)[0], np.eye(2)[1], float("nan")),
         ParameterError, r"angle must be a finite number \[rad\], got nan"),
    Case("abstract-rotation-lambda-nan", lambda: fp.abstract_rotation(np.ones(3), np.ones(3),
         np.ones(3), 10.0, float("nan")), ParameterError, "lambda_a must be a finite number"),
    Case("abstract-rotation-R-a-inf", lambda: fp.abstract_rotation(np.ones(3), np.ones(3),
         np.ones(3), float("inf"), 0.5), ParameterError, "R_a must be a finite number > 0"),
    Case("abstract-rotation-shapes", lambda: fp.abstract_rotation(np.ones(3), np.ones(4),
         np.ones(3), 10.0, 0.5), ParameterError, r"shapes \(3,\), \(4,\), \(3,\)"),
    Case("calibrate-rank-tol-negative", lambda: fp.calibrate(nominal(), *calibration_data(),
         rank_tol=-1.0), ParameterError, "rank_tol must be a finite number >= 1e-12 and <= 1"),
    Case("calibrate-max-iter-bool", lambda: fp.calibrate(nominal(), *calibration_data(),
         max_iter=True), ParameterError, "max_iter must be a whole number >= 1"),
    Case("calibrate-params-number", lambda: fp.calibrate(nominal(), *calibration_data(),
         params=5), ParameterError, "params must be group names or a comma string, got 5"),
    Case("calibrate-measured-text", lambda: fp.calibrate(nominal(), calibration_data()[0],
         calibration_data()[1].astype(str)), fp.PoseError, "measured must hold real numbers"),
    Case("calibrate-rng-seed", lambda: fp.calibrate(nominal(), *calibration_data(), holdout=0.2,
         rng=1), ParameterError, "rng must be a numpy.random.Generator"),
    Case("calibrate-robot-name", lambda: fp.calibrate("paper", *calibration_data()),
         ParameterError, "robot must be a fpik_pin Robot, got str"),
    Case("calibrate-results-number", lambda: fp.calibrate_results(nominal(), 5),
         ResultFileError, "a calibration data source must be a file path"),
    Case("calibrate-results-iterations-text", lambda: fp.calibrate_results(nominal(),
         [run_track()], iterations="yes"), ParameterError, "iterations must be True or False"),
    Case("calibration-load-number", lambda: fp.CalibrationResult.load(5), ResultFileError,
         "calibration file must be a file path"),
    Case("summary-not-a-result", lambda: metrics.summary("result"), ParameterError,
         "result must be a TrackResult, got str"),
    Case("run-warnings-not-a-result", lambda: metrics.run_warnings(None), ParameterError,
         "result must be a TrackResult, got NoneType"),
    Case("perturb-offset-huge", lambda: perturb.perturbed_twin(chain(), np.random.default_rng(0),
         offset_mm=1e300), ParameterError, r"offset_mm must be <= 1e\+06"),
    Case("perturb-label-number", lambda: perturb.perturbed_twin(chain(), np.random.default_rng(0),
         label=5), ParameterError, "label must be a str, got 5"),
    # --- 4. the plant contract -----------------------------------------------------------
    Case("plant-nq-float", lambda: run_track(p=_Plant(nq=8.0)), ConfigurationError,
         "plant has nq = 8.0"),
    Case("plant-nq-raises", lambda: run_track(p=_NqRaises()), ConfigurationError,
         "_NqRaises.nq raised RuntimeError: no nq"),
    # --- 5. URDF edge cases ----------------------------------------------------------------
    Case("urdf-origin-huge", urdf(O2, '<origin xyz="0 0 1e300"/>'), URDFError,
         r'joint "j2" has origin xyz="0 0 1e300"; values beyond 1e\+06 m'),
    Case("urdf-origins-overflowing-together", urdf(O2, '<origin xyz="1e200 1e200 0"/>'),
         URDFError, 'joint "j2" has origin xyz'),
    Case("urdf-rpy-huge", urdf(O2, '<origin xyz="0 0 0.4" rpy="1e300 0 0"/>'), URDFError,
         r'origin rpy="1e300 0 0"; values beyond 1e\+06 rad'),
    Case("urdf-two-axes", urdf(A2, A2 + '<axis xyz="1 0 0"/>'), URDFError,
         'joint "j2" has 2 <axis> elements'),
    Case("urdf-two-origins", urdf(O2, O2 + '<origin xyz="0 0 9"/>'), URDFError,
         'joint "j2" has 2 <origin> elements'),
    Case("urdf-two-limits", urdf(L3, L3 + ' effort="1" velocity="1"/><limit ' + L3), URDFError,
         'joint "j3" has 2 <limit> elements'),
    Case("urdf-self-loop", urdf(*ONE_JOINT), URDFError,
         'joint "j2" makes a kinematic loop: link "l2" is its parent and its child'),
    Case("urdf-nul-byte-one-line", lambda: fp.Robot.from_urdf_string(chain_text(
         '<link name="l1"/>', '<link name="l1"/>\x00')), URDFError, "not well-formed XML"),
    Case("urdf-too-many-joints", lambda: fp.Robot.from_urdf_string(_deep_chain(1001)),
         URDFError, "has 1001 movable joints; at most 1000"),
]  # fmt: skip


class _Plant:
    def __init__(self, nq=8):
        self.nq = nq

    def measure(self, q):
        return exact().pose12(q)


class _NqRaises:
    @property
    def nq(self):
        raise RuntimeError("no nq")

    def measure(self, q):
        return exact().pose12(q)


def _deep_chain(n: int) -> str:
    joints = "".join(
        f'<link name="l{i + 1}"/><joint name="j{i}" type="revolute"><parent link="l{i}"/>'
        f'<child link="l{i + 1}"/><origin xyz="0 0 0.01"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        for i in range(n)
    )
    return f'<robot name="deep"><link name="l0"/>{joints}</robot>'


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_bad_input_is_a_specific_one_line_error(case, capfd):
    with pytest.raises(case.error, match=case.match) as info:
        case.call()
    assert len(str(info.value).splitlines()) == 1, str(info.value)
    assert capfd.readouterr().err == ""  # no C++ or warning lines either


def test_case_ids_are_unique():
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids))


# --- 4. the plant contract: accepted inputs give sound results ---------------------------
class _WritesIntoQ(_Plant):
    def measure(self, q):
        f = exact().pose12(q)
        q[:] = 99.0  # a plant that reuses the array it was given
        return f


def test_a_plant_writing_into_q_changes_nothing():
    reference = run_track(p=_Plant(), solver=fp.PseudoinverseSolver())
    result = run_track(p=_WritesIntoQ(), solver=fp.PseudoinverseSolver())
    np.testing.assert_array_equal(result.q, reference.q)


class _BadTruth(_Plant):
    def __init__(self, truth):
        super().__init__()
        self.truth = truth

    def true_pose(self, q):
        return self.truth(q)


@pytest.mark.parametrize(
    ("truth", "why"),
    [
        (lambda q: 1 / 0, "ZeroDivisionError"),
        (lambda q: np.zeros(5), "shape"),
        (lambda q: np.full(12, np.nan), "non-finite"),
    ],
    ids=["raises", "wrong-shape", "nan"],
)
def test_a_failing_true_pose_keeps_the_run_and_warns(truth, why):
    result = run_track(p=_BadTruth(truth))
    assert result.status == "ok" and len(result.q) == 3
    assert result.true_position_error.size == 0
    assert any("_BadTruth.true_pose failed" in w and why in w for w in result.warnings)


class _JunkBuffers(_Plant):
    def kinematics_buffers(self):
        return "buffers"


def test_junk_kinematics_buffers_take_the_generic_lane():
    result = run_track(p=_JunkBuffers(), solver=fp.FPISolver())
    reference = run_track(p=_Plant(), solver=fp.FPISolver())
    np.testing.assert_array_equal(result.q, reference.q)


def test_a_one_joint_arm_has_a_jacobian_and_tracks():
    robot = fp.Robot.from_urdf_string(chain_urdf([("revolute", [0, 0, 0.1], [0, 0, 1])],
                                                 tool=[0.2, 0, 0]))  # fmt: skip
    assert robot.nq == 1 and robot.jacobian12([0.1]).shape == (12, 1)
    path = np.array([robot.pose12([0.01 * k]) for k in range(4)])
    result = fp.track(robot, fp.ModelPlant(robot), path, [0.0], fp.PseudoinverseSolver(), TINY)
    assert result.status == "ok" and result.position_error.max() < ONE_STEP_TOL


# --- 2. result files ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> dict[str, np.ndarray]:
    path = tmp_path_factory.mktemp("saved") / "r.npz"
    run_track().save(path)
    return dict(np.load(path, allow_pickle=False))


def _meta(saved, **changes):
    meta = json.loads(str(saved["meta_json"]))
    meta.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        del meta[key]
    return np.array(json.dumps(meta))


RESULT_CASES = {
    "meta-without-required-keys": (lambda m: {**m, "meta_json": np.array('{"x": 1e999}')},
                                   "meta_json lacks measurements, dropped, status"),
    "dropped-more-than-measured": (lambda m: {**m, "meta_json": _meta(m, dropped=10**9)},
                                   "dropped = 1000000000 readings of"),
    "wall-time-infinite": (lambda m: {**m, "meta_json": _meta(m, wall_time=1e999)},
                           "wall_time must be finite"),
    "s-decreasing": (lambda m: {**m, "s": m["s"][::-1].copy()}, "s must increase strictly"),
    "negative-errors": (lambda m: {**m, "position_error": -1 - m["position_error"]},
                        "position_error has negative entries"),
    "negative-iterations": (lambda m: {**m, "iterations": -m["iterations"]},
                            "iterations has negative entries"),
}  # fmt: skip


@pytest.mark.parametrize("name", RESULT_CASES)
def test_a_hostile_result_file_is_one_line(name, saved, tmp_path, capsys):
    change, fragment = RESULT_CASES[name]
    path = tmp_path / f"{name}.npz"
    with path.open("wb") as fh:
        np.savez(fh, **change(saved))
    with pytest.raises(ResultFileError, match=fragment) as info:
        fp.TrackResult.load(path)
    assert len(str(info.value).splitlines()) == 1
    assert_bad_input(["view", path, "--no-wait"], capsys, fragment.split(" ")[0])


@pytest.mark.parametrize(
    ("name", "text", "fragment"),
    [
        ("deeply-nested", "[" * 100_000 + "]" * 100_000, "unreadable"),
        ("huge-integer", '{"format": "fpik_pin.calibration/1", "rank": ' + "9" * 5000 + "}",
         "unreadable"),
        ("rank-a-string", '{"format": "fpik_pin.calibration/1", "rank": "3"}', "has rank"),
        ("robot-info-a-number", '{"format": "fpik_pin.calibration/1", "robot_info": 5}',
         "has robot_info = '5', not dict"),
        ("converged-a-number", '{"format": "fpik_pin.calibration/1", "converged": 1}',
         "not bool"),
    ],
)  # fmt: skip
def test_a_hostile_calibration_file_is_one_line(name, text, fragment, tmp_path):
    path = tmp_path / f"{name}.json"
    path.write_text(text)
    with pytest.raises(ResultFileError, match=fragment) as info:
        fp.CalibrationResult.load(path)
    assert len(str(info.value).splitlines()) == 1


@pytest.fixture(scope="module")
def saved_calibration(tmp_path_factory) -> dict:
    q, measured = calibration_data()
    path = fp.calibrate(nominal(), q, measured).save(tmp_path_factory.mktemp("cal") / "c.json")
    return json.loads(path.read_text())


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("joint_corrections", None, "joint_corrections has shape ()"),
        ("joint_corrections", [1, 2], "joint_corrections has shape (2,)"),
        ("joint_corrections", [[1e400] * 6] * 8, "joint_corrections"),
        ("tool_correction", None, "tool_correction has shape ()"),
        ("tool_correction", [1, 2], "tool_correction has shape (2,); expected (6,)"),
        ("base_correction", [0] * 7, "base_correction"),
        ("robot_info", {"a": 1}, "robot_info"),
        ("robot_info", {"frame": "tool", "nq": "8", "joint_names": []}, "robot_info"),
        ("groups", [1, 2], "groups"),
        ("groups", ["links"], "groups"),
        ("measure", "x", "measure"),
    ],
)
def test_a_tampered_calibration_file_names_its_bad_field(saved_calibration, key, value,
                                                         fragment, tmp_path):  # fmt: skip
    # Each was an IndexError, a Boost.Python ArgumentError, a KeyError or a TypeError, or
    # (measure) loaded a result no method could use.
    path = tmp_path / "c.json"
    path.write_text(json.dumps({**saved_calibration, key: value}))
    with pytest.raises(ResultFileError, match=re.escape(fragment)) as info:
        fp.CalibrationResult.load(path).robot()
    assert len(str(info.value).splitlines()) == 1
    with pytest.raises(ResultFileError, match="a directory"):
        fp.CalibrationResult.load(tmp_path)


def test_a_zip_of_many_members_is_refused_by_size_not_read(tmp_path):  # held
    path = tmp_path / "many.npz"
    with zipfile.ZipFile(path, "w") as z:
        for i in range(2000):
            z.writestr(f"m{i}.npy", b"\x93NUMPY\x01\x00v\x00" + b" " * 118 + b"\n")
    with pytest.raises(ResultFileError):
        fp.TrackResult.load(path)


# --- 3. file output ----------------------------------------------------------------------
def test_saves_to_a_number_or_a_directory_are_one_line(tmp_path):
    q, measured = calibration_data()
    result = fp.calibrate(nominal(), q, measured)
    with pytest.raises(ParameterError, match=r"path must be a file path \(str or Path\), got 3"):
        result.save(3)
    with pytest.raises(fp.OutputError, match="a directory is in the way"):
        result.save(tmp_path)


# --- 6. batches ----------------------------------------------------------------------------
def task(**kwargs) -> TrackTask:
    return TrackTask(nominal(), plant(), targets(), kwargs.pop("q0", Q0), schedule=TINY, **kwargs)


def test_an_executor_that_refuses_tasks_fails_them_by_index():
    pool = ThreadPoolExecutor(1)
    pool.shutdown()
    with pytest.raises(BatchError, match="2 of 2 tasks failed; task 0 failed: RuntimeError"):
        track_batch([task(), task()], executor=pool, chunk_size=1)
    out = track_batch([task()], executor=pool, errors="return")
    assert isinstance(out[0], TaskFailure) and "shutdown" in out[0].message


def test_a_task_too_long_is_named_before_it_is_sent():
    # Pickling a (10**8, 12) broadcast view for a worker would copy 9.6 GB.
    huge = TrackTask(nominal(), plant(), np.broadcast_to(targets()[0], (10**8, 12)), Q0)
    with pytest.raises(ParameterError, match=r"tasks\[1\].targets has 100000000 rows; at most"):
        track_batch([task(), huge])


# --- 1. CLI options ----------------------------------------------------------------------
TRACK = ["track", "--robot", "paper", "--trajectory", "line:0.01,0,0", "--duration", "0.003",
         "--quiet", "--no-plots", "--iters-first", "2", "--first-points", "1", "--iters", "1"]  # fmt: skip


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--solver", "fpi-krylov", "--sweeps", "1" + "0" * 400], "--sweeps"),
        (["--solver", "pinv", "--gain", "1" + "0" * 400], "--gain"),
        (["--perturb-seed", "0", "--offset-mm", "1e300"], "offset_mm must be <= 1e+06"),
    ],
    ids=["sweeps-beyond-float", "gain-beyond-float", "offset-mm-huge"],
)
def test_cli_track_option_out_of_range_is_exit_2(extra, fragment, tmp_path, capsys):
    assert_bad_input([*TRACK, "--out", tmp_path / "t", *extra], capsys, fragment)
    assert not (tmp_path / "t").exists() or not any((tmp_path / "t").iterdir())


def test_cli_solve_restarts_huge_is_exit_2(capsys):
    argv = ["solve", "--robot", "paper", "--position", "7,0,12", "--quat", "0,0,0,1", "--restarts",
            "10000000000000"]  # fmt: skip
    assert_bad_input(argv, capsys, "restarts")
