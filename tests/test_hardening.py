"""Issue 17's bad inputs: parameters, the plant contract, URDF edge cases, batch errors.

Each case is one instance of a rule (named in the section comments), run through the public
API: the library raises a specific FpikError subclass with a one-line message; the CLI exits
with code 2 and one line on stderr. Result files and file output: test_result_files.py.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin import metrics, perturb, trajectories, viz
from fpik_pin.batch import TaskFailure, TrackTask, track_batch
from fpik_pin.calibration.excitation import excitation_poses
from fpik_pin.cli import main
from fpik_pin.exceptions import (
    BatchError,
    ConfigurationError,
    FpikError,
    MeasurementError,
    ParameterError,
    PoseError,
    TrajectoryError,
    URDFError,
)
from fpik_pin.experiments.reliability import noise_study
from fpik_pin.experiments.runs import run_all
from tests.helpers import Q0, scenario1_targets
from tests.helpers import cached_chain as chain
from tests.helpers import cached_exact as exact
from tests.helpers import cached_nominal as nominal

CHAIN = Path(__file__).resolve().parent / "bad_inputs" / "chain.urdf"
TINY = fp.Schedule(first=2, first_points=1, rest=1)


def targets(points: int = 3) -> np.ndarray:
    return scenario1_targets(nominal(), points)


def run_track(plant=None, **kwargs):
    kwargs.setdefault("schedule", TINY)
    return fp.track(
        nominal(),
        fp.ModelPlant(exact()) if plant is None else plant,
        kwargs.pop("targets", targets()),
        kwargs.pop("q0", Q0),
        fp.PseudoinverseSolver(),
        **kwargs,
    )


def run_solve(solver=None, **kwargs):
    plant = fp.ModelPlant(exact())
    return fp.solve(nominal(), plant, nominal().pose12(Q0), Q0, solver, **kwargs)


def chain_text(old: str, new: str) -> str:
    text = CHAIN.read_text()
    assert old in text
    return text.replace(old, new, 1)


J2_LIMIT = '<axis xyz="0 1 0"/>\n    <limit lower="-2" upper="2" effort="1" velocity="1"/>'
J1_LIMIT = 'lower="-2" upper="2" effort="1" velocity="1"/>\n  </joint>\n  <joint name="j2"'


def urdf_case(id_: str, old: str, new: str, match: str) -> Case:
    return Case(id_, lambda: fp.Robot.from_urdf_string(chain_text(old, new)), URDFError, match)


@dataclass(frozen=True)
class Case:
    id: str
    call: object
    error: type[FpikError]
    match: str


CASES = [
    # --- 1. every public parameter: type, finiteness, range; bools are not numbers -------
    Case("track-s-decreasing", lambda: run_track(s=[0.0, 2e-3, 1e-3]), ParameterError,
         r"s must increase strictly: s\[2\] = 0.001 is not greater than s\[1\] = 0.002"),
    Case("track-s-repeated", lambda: run_track(s=[0.0, 0.0, 1.0]), ParameterError,
         "s must increase strictly"),
    Case("track-s-complex", lambda: run_track(s=np.arange(3) + 0j), ParameterError,
         "s must hold real numbers, got dtype complex128"),
    Case("track-s-text", lambda: run_track(s=["0", "1", "2"]), ParameterError,
         "s must hold real numbers"),
    Case("track-schedule-int", lambda: run_track(schedule=10), ParameterError,
         "schedule must be a Schedule or a callable"),
    Case("track-schedule-returns-nan", lambda: run_track(schedule=lambda k: float("nan")),
         ParameterError, r"schedule\(0\) must be a whole number"),
    Case("schedule-bool", lambda: fp.Schedule(first=True), ParameterError, "got True"),
    Case("schedule-huge", lambda: fp.Schedule(10**11, 1, 1), ParameterError, "from 1 to 1e"),
    Case("track-progress-int", lambda: run_track(progress=1), ParameterError,
         "progress must be True or False, got 1"),
    Case("track-joint-limits-list", lambda: run_track(joint_limits=["clamp"]), ParameterError,
         r"joint_limits \['clamp'\] is not one of: ignore, clamp"),
    Case("track-record-array", lambda: run_track(record=np.array(["grid"])), ParameterError,
         "record array"),
    Case("track-targets-dicts", lambda: run_track(targets=[{"x": 1.0}] * 3), PoseError,
         "targets must hold real numbers, got dtype object"),
    Case("track-targets-complex", lambda: run_track(targets=targets().astype(complex)),
         PoseError, "got dtype complex128"),
    Case("track-targets-text", lambda: run_track(targets=targets().astype(str)), PoseError,
         "targets must hold real numbers"),
    Case("track-robot-not-a-robot", lambda: fp.track("paper", fp.ModelPlant(exact()),
         targets(), Q0), ParameterError, "robot must be a fpik_pin Robot, got str"),
    Case("track-plant-without-measure", lambda: run_track(plant=exact()), ConfigurationError,
         r"plant must have a measure\(q\) method"),
    Case("q-text", lambda: chain().pose12(["0", "0", "0"]), ConfigurationError,
         "q must be 3 numbers"),
    Case("q-bools", lambda: chain().pose12(np.array([True, False, True])), ConfigurationError,
         "q must be 3 numbers"),
    Case("solve-max-iter-text", lambda: run_solve(max_iter="10"), ParameterError,
         "max_iter must be a whole number >= 1, got '10'"),
    Case("solve-tolerance-text", lambda: run_solve(tol_position="1e-6"), ParameterError,
         "tol_position must be a number > 0, got '1e-6'"),
    Case("solve-max-iter-bool", lambda: run_solve(max_iter=True), ParameterError, "got True"),
    Case("plant-noise-bool", lambda: fp.ModelPlant(exact(), noise_std_position=np.bool_(True)),
         ParameterError, "noise_std_position must be a finite number >= 0"),
    Case("plant-rng-seed", lambda: fp.ModelPlant(exact(), 1e-3, rng=0), ParameterError,
         "rng must be a numpy.random.Generator, got int"),
    Case("plant-robot-name", lambda: fp.ModelPlant("paper"), ParameterError,
         "robot must be a fpik_pin Robot"),
    Case("perturb-magnitude-text", lambda: perturb.perturbed_twin(
         chain(), np.random.default_rng(0), axis_deg="5"), ParameterError,
         "axis_deg must be a finite number >= 0, got '5'"),
    Case("perturb-magnitude-bool", lambda: perturb.perturbed_twin(
         chain(), np.random.default_rng(0), offset_mm=True), ParameterError, "got True"),
    Case("grid-overflow", lambda: trajectories.generate("line:0.1,0,0", nominal(), Q0, 1e300,
         1e-300), TrajectoryError, "gives inf grid points; at most"),
    Case("grid-huge", lambda: trajectories.generate("line:0.1,0,0", nominal(), Q0, 1e9, 1e-3),
         TrajectoryError, "grid points; at most"),
    Case("grid-bool", lambda: trajectories.generate("line:0.1,0,0", nominal(), Q0, True),
         TrajectoryError, "duration must be a finite number > 0, got True"),
    Case("batch-chunk-float", lambda: track_batch([TrackTask(nominal(), fp.ModelPlant(
         exact()), targets(), Q0)], chunk_size=1.5), ParameterError,
         "chunk_size must be a whole number >= 1, got 1.5"),
    Case("batch-dict-tasks", lambda: track_batch([{"robot": nominal()}]), ParameterError,
         r"tasks\[0\] is a dict, not a TrackTask"),
    Case("batch-errors-word", lambda: track_batch([], errors="ignore"), ParameterError,
         "errors 'ignore' is not one of: raise, return"),
    Case("batch-executor", lambda: track_batch([], executor="pool"), ParameterError,
         "executor must be a concurrent.futures.Executor"),
    Case("batch-lockstep-text", lambda: track_batch([], lockstep="yes"), ParameterError,
         "lockstep must be True or False"),
    Case("batch-diagnostics-text", lambda: track_batch([], diagnostics="all"), ParameterError,
         "diagnostics must be True or False"),
    Case("urdf-path-number", lambda: fp.Robot.from_urdf(123), URDFError,
         "URDF file must be a file path"),
    Case("urdf-text-bytes", lambda: fp.Robot.from_urdf_string(CHAIN.read_bytes()), URDFError,
         "URDF text must be a str, got bytes"),
    Case("trajectory-path-none", lambda: trajectories.read_trajectory(None), TrajectoryError,
         "trajectory file must be a file path"),
    Case("trajectory-spec-number", lambda: trajectories.load(5, nominal(), Q0), TrajectoryError,
         "a trajectory spec must be a str or Path, got int"),
    Case("write-csv-s-too-short", lambda: trajectories.write_csv("never.csv", [0.0, 1.0],
         targets()), TrajectoryError, r"s has shape \(2,\); expected \(3,\)"),
    Case("write-csv-complex", lambda: trajectories.write_csv("never.csv", [0.0, 1.0, 2.0],
         targets() + 0j), PoseError, "poses must hold real numbers"),
    Case("result-save-path-number", lambda: run_track().save(5), ParameterError,
         "path must be a file path"),
    Case("rng-not-a-generator", lambda: nominal().random_configuration(0), ParameterError,
         r"rng must be a numpy.random.Generator \(numpy.random.default_rng\(seed\)\), got int"),
    Case("perturb-rng-seed", lambda: perturb.perturbed_twin(chain(), 3), ParameterError,
         "rng must be a numpy.random.Generator"),
    Case("summary-skip-negative", lambda: metrics.summary(run_track(), skip=-1),
         ParameterError, "skip must be a whole number >= 0, got -1"),
    Case("solve-solver-name", lambda: run_solve(solver="pinv"), ParameterError,
         "solver must be a fpik_pin Solver, got str"),
    Case("home-configuration-not-a-robot", lambda: trajectories.home_configuration("paper"),
         TrajectoryError, "robot must be a fpik_pin Robot"),
    Case("noise-study-levels-text", lambda: noise_study(levels=["1e-3"]), ParameterError,
         "levels must hold real numbers"),
    Case("noise-study-solvers-string", lambda: noise_study(solvers="pinv"), ParameterError,
         "solvers must be a sequence of solver names"),
    Case("noise-study-repeats-huge", lambda: noise_study(repeats=10**9), ParameterError,
         "repeats must be a whole number >= 1 and <= 1000"),
    Case("run-all-workers-zero", lambda: run_all([], workers=0), ParameterError,
         "workers must be a whole number >= 1, got 0"),
    Case("excitation-poses-huge", lambda: excitation_poses(chain(), 10**11), ParameterError,
         r"n must be a whole number >= 1 and <= 100000, got 100000000000"),
    Case("excitation-pool-huge", lambda: excitation_poses(chain(), 10, "d-optimal",
         candidates=10**9), ParameterError, "the d-optimal pool would have 1000000000"),
    Case("viz-max-frames-float", lambda: viz.animation_frames(10, 2.5), ParameterError,
         "max_frames must be a whole number >= 1, got 2.5"),
    # --- 5. URDF edge cases: named joint, no C++ noise, one rule for DTDs ---------------
    urdf_case("urdf-axis-overflow", '<axis xyz="0 1 0"/>', '<axis xyz="0 1e200 1e200"/>',
              'joint "j2" has axis .* whose length overflows'),
    urdf_case("urdf-axis-two-values", '<axis xyz="0 1 0"/>', '<axis xyz="0 1"/>',
              'joint "j2" has axis xyz="0 1": 2 values, 3 expected'),
    urdf_case("urdf-axis-four-values", '<axis xyz="0 1 0"/>', '<axis xyz="0 1 0 0"/>',
              'joint "j2" has axis xyz'),
    urdf_case("urdf-origin-two-values", '<origin xyz="0 0 0.4"/>', '<origin xyz="0 0.4"/>',
              'joint "j2" has origin xyz="0 0.4"'),
    urdf_case("urdf-rpy-words", '<origin xyz="0 0 0.4"/>', '<origin xyz="0 0 0.4" rpy="a b c"/>',
              'joint "j2" has origin rpy="a b c"'),
    urdf_case("urdf-revolute-without-limit", J2_LIMIT, '<axis xyz="0 1 0"/>',
              'joint "j2" is revolute but has no <limit>'),
    urdf_case("urdf-prismatic-without-limit",
              '<limit lower="-0.2" upper="0.2" effort="1" velocity="1"/>', "",
              'joint "j3" is prismatic but has no <limit>'),
    urdf_case("urdf-infinite-limit", J1_LIMIT, J1_LIMIT.replace('lower="-2"', 'lower="-inf"'),
              'joint "j1" has limit lower="-inf"; need a finite number'),
    urdf_case("urdf-joint-without-name", '<joint name="j2" type="revolute">',
              '<joint type="revolute">', "joint number 2 has no name"),
    urdf_case("urdf-joint-without-child", '<parent link="l1"/><child link="l2"/>',
              '<parent link="l1"/>', 'joint "j2" has no <child link'),
    urdf_case("urdf-internal-entity", '<?xml version="1.0"?>',
              '<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY z "0.4">]>',
              "document type declaration .* not allowed"),
    urdf_case("urdf-doctype", '<?xml version="1.0"?>', '<?xml version="1.0"?>\n<!DOCTYPE robot>',
              "DTDs and entities are not allowed"),
]  # fmt: skip


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_bad_input_raises_a_specific_one_line_error(case, capfd):
    with pytest.raises(case.error, match=case.match) as info:
        case.call()
    assert "\n" not in str(info.value)
    assert type(info.value) is not FpikError
    _, err = capfd.readouterr()
    assert err == "", f"nothing on stderr (C++ or numpy noise), got {err!r}"


def test_case_ids_are_unique():
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids)) and len(ids) >= 40


def test_a_huge_but_finite_axis_direction_is_still_refused_and_a_long_one_loads():
    # 1e100 squares to 1e200 (no overflow): Pinocchio normalizes it like (0, 1, 1).
    long_axis = fp.Robot.from_urdf_string(
        chain_text('<axis xyz="0 1 0"/>', '<axis xyz="0 1e100 1e100"/>')
    )
    unit = fp.Robot.from_urdf_string(
        chain_text('<axis xyz="0 1 0"/>', '<axis xyz="0 0.7071067811865476 0.7071067811865476"/>')
    )
    q = np.array([0.1, 0.5, 0.05])
    np.testing.assert_allclose(long_axis.pose12(q), unit.pose12(q), atol=1e-12)


def test_pinocchios_stderr_is_captured_and_named_in_our_line(monkeypatch, capfd):
    """What urdfdom prints before Pinocchio fails ends up in our message, not on stderr."""
    import os

    import fpik_pin.chain

    def noisy(xml):
        os.write(2, b"Error:   Joint [j2] is broken in a way urdfdom knows\n         at line 1\n")
        raise ValueError("The XML stream does not contain a valid URDF model.")

    monkeypatch.setattr(fpik_pin.chain.pin, "buildModelFromXML", noisy)
    with pytest.raises(URDFError, match=r"Joint \[j2\] is broken .* \(The XML stream"):
        fp.Robot.from_urdf(CHAIN)
    assert capfd.readouterr().err == ""


# --- 4. the plant contract ---------------------------------------------------------------
class BufferPlant:
    """Hands out one buffer; a lost reading writes NaN into it (and is returned as NaN)."""

    nq = 8

    def __init__(self, robot, lose):
        self.robot, self.lose, self.calls = robot, lose, 0
        self.buffer = np.zeros(12)

    def measure(self, q):
        self.calls += 1
        if self.lose(self.calls):
            self.buffer[:] = np.nan
        else:
            self.buffer[:] = self.robot.pose12(q)
        return self.buffer


def test_a_plant_reusing_its_buffer_cannot_overwrite_the_last_good_reading():
    plant = BufferPlant(exact(), lambda call: call > 1 and call % 3 == 0)
    result = run_track(plant=plant, targets=targets(10))
    assert result.ok and len(result.q) == 10
    assert result.dropped == sum(1 for c in range(1, plant.calls + 1) if c > 1 and c % 3 == 0)
    assert np.isfinite(result.measured).all()


def test_the_first_reading_says_why_it_was_refused():
    def skewed(call):
        return False

    plant = BufferPlant(exact(), skewed)
    plant.measure = lambda q: exact().pose12(q) * np.r_[np.full(9, 1.1), np.ones(3)]
    with pytest.raises(MeasurementError, match=r"at q0\) failed: its rotation was not orthonormal"):
        run_track(plant=plant)


def test_a_run_that_lost_nearly_every_reading_warns():
    plant = BufferPlant(exact(), lambda call: call > 1)
    result = run_track(plant=plant, targets=targets(5))
    assert result.ok
    assert any("readings of the plant were lost" in w for w in result.warnings)


@pytest.mark.parametrize(
    ("reading", "match"),
    [
        (lambda q: exact().pose12(q) + 0j, "not a numeric pose"),
        (lambda q: exact().pose12(q) > 0, "not a numeric pose"),
        (lambda q: [str(v) for v in exact().pose12(q)], "not a numeric pose"),
    ],
    ids=["complex", "bools", "text"],
)
def test_a_reading_that_is_not_real_numbers_is_a_plant_fault(reading, match):
    plant = BufferPlant(exact(), lambda call: False)
    plant.measure = reading
    with pytest.raises(MeasurementError, match=match) as info:
        run_track(plant=plant)
    assert "\n" not in str(info.value)


def test_plant_messages_show_values_with_repr():
    plant = BufferPlant(exact(), lambda call: False)
    plant.nq = "8"
    with pytest.raises(ConfigurationError, match="plant has nq = '8'"):
        run_track(plant=plant)


# --- 6. batch errors: the failing task's index, the finished results kept -----------------
class LockedPlant(fp.ModelPlant):
    """A plant that does not pickle (it holds a lock)."""

    def __init__(self, robot):
        super().__init__(robot)
        self.lock = threading.Lock()


def _tasks():
    good = TrackTask(nominal(), fp.ModelPlant(exact()), targets(), Q0, None, TINY)
    bad = TrackTask(nominal(), fp.ModelPlant(exact()), targets(), Q0[:3], None, TINY)
    return [good, bad, good, good]


def test_a_failing_task_is_named_and_the_others_are_kept():
    with ThreadPoolExecutor(2) as pool, pytest.raises(BatchError) as info:
        track_batch(_tasks(), pool, chunk_size=2)
    err = info.value
    assert "1 of 4 tasks failed; task 1 failed: ConfigurationError" in str(err)
    assert [r is None for r in err.results] == [False, True, False, False]
    assert [f.index for f in err.failures] == [1]
    serial = _tasks()[0].run()
    np.testing.assert_array_equal(err.results[3].q, serial.q)


def test_errors_return_puts_failures_in_the_list():
    with ThreadPoolExecutor(2) as pool:
        out = track_batch(_tasks(), pool, chunk_size=3, errors="return")
    kinds = [type(r).__name__ for r in out]
    assert kinds == ["TrackResult", "TaskFailure", "TrackResult", "TrackResult"]
    assert isinstance(out[1], TaskFailure) and out[1].index == 1
    assert "q has shape (3,)" in out[1].message


def test_an_unpicklable_plant_is_named_by_task():
    tasks = _tasks()
    tasks[1] = TrackTask(nominal(), LockedPlant(exact()), targets(), Q0, None, TINY)
    with pytest.raises(BatchError, match=r"task 1 failed: PicklingError: .*must pickle") as info:
        track_batch(tasks[:3], chunk_size=1)
    assert info.value.results[0] is not None and info.value.results[2] is not None


def test_batch_error_pickles_with_its_results():
    import pickle

    err = BatchError("1 of 2 tasks failed", [None, 3], [TaskFailure(0, "X", "y")])
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err) and back.results == [None, 3] and back.failures[0].index == 0


# --- CLI: every one of these is one line on stderr and exit code 2 -----------------------
QUICK = ["--quiet", "--no-plots", "--iters-first", "2", "--first-points", "1", "--iters", "1"]


def _track(*extra):
    return ["track", "--robot", "paper", "--trajectory", "line:0.01,0,0", "--duration",
            "0.003", *QUICK, *extra]  # fmt: skip


def _write_long_cell(path: Path) -> str:
    path.write_text(
        "s,x,y,z,qx,qy,qz,qw\n0,7,0,12,0,0,0,1\n0.001," + "1" * 140_000 + ",0,12,0,0,0,1\n"
    )
    return str(path)


def _write_npz(path: Path, **arrays) -> str:
    np.savez(path, **arrays)
    return str(path)


def _poses(k=3, dtype=float):
    return np.tile(np.r_[np.eye(3).ravel(), 7.0, 0.0, 12.0], (k, 1)).astype(dtype)


def _urdf(path: Path, old: str, new: str) -> str:
    path.write_text(chain_text(old, new))
    return str(path)


CLI_CASES = [
    ("iters-first-huge", lambda d: _track("--iters-first", "100000000000"), "first"),
    ("iters-huge-total", lambda d: _track("--iters", "100000000"), "iterations in one run"),
    ("noise-seed-negative", lambda d: _track("--noise-seed", "-1"), "--noise-seed"),
    ("perturb-seed-text", lambda d: _track("--perturb-seed", "x"), "--perturb-seed"),
    ("duration-overflow", lambda d: _track("--duration", "1e300", "--resolution", "1e-300"),
     "grid points"),
    ("resolution-inf", lambda d: _track("--resolution", "inf"), "--resolution"),
    ("csv-long-cell", lambda d: _track("--trajectory", _write_long_cell(d / "long.csv")),
     "field larger than field limit"),
    ("npz-complex", lambda d: _track("--trajectory", _write_npz(d / "c.npz", s=np.arange(3.0),
     poses=_poses(dtype=complex))), "dtype '<c16'"),
    ("npz-bool", lambda d: _track("--trajectory", _write_npz(d / "b.npz", s=np.arange(3.0),
     poses=_poses(dtype=bool))), "must hold real numbers"),
    ("npz-renamed-npy", lambda d: _track("--trajectory", _renamed_npy(d)), "is a .npy array"),
    ("urdf-no-limit", lambda d: ["track", "--nominal", _urdf(d / "c.urdf", J2_LIMIT,
     '<axis xyz="0 1 0"/>'), "--trajectory", "line:0.01,0,0", *QUICK], 'joint "j2"'),
    ("urdf-dtd", lambda d: ["track", "--nominal", _urdf(d / "c.urdf", '<?xml version="1.0"?>',
     '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY z "0">]>'), "--trajectory",
     "line:0.01,0,0", *QUICK], "DTDs"),
    ("view-fps-inf", lambda d: ["view", "missing.npz", "--fps", "inf", "--no-wait"], "--fps"),
    ("view-fps-zero", lambda d: ["view", "missing.npz", "--fps", "0", "--no-wait"], "--fps"),
    ("view-fps-huge", lambda d: ["view", "missing.npz", "--fps", "1e9", "--no-wait"], "--fps"),
    ("view-max-frames-float", lambda d: ["view", "x.npz", "--max-frames", "1.5"], "--max-frames"),
    ("paper-workers-zero", lambda d: ["paper", "--out", str(d / "p"), "--workers", "0"],
     "--workers"),
    ("solve-iter-text", lambda d: ["solve", "--robot", "paper", "--position", "7,0,12",
     "--max-iter", "ten", "--quiet"], "--max-iter"),
]  # fmt: skip


def _renamed_npy(d: Path) -> str:
    path = d / "poses.npz"
    with path.open("wb") as fh:
        np.save(fh, _poses())
    return str(path)


@pytest.mark.parametrize(
    ("make", "fragment"), [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES]
)
def test_cli_bad_input_is_one_line_and_exit_2(make, fragment, tmp_path, capfd):
    args = make(tmp_path)
    if args[0] == "track":
        args = [*args, "--out", str(tmp_path / "out")]
    code = main(args)
    out, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1, lines
    assert "Traceback" not in err + out
    assert fragment in lines[0]


def test_an_unexpected_error_is_one_line_too(monkeypatch, capfd):
    import fpik_pin.cli.robots

    def broken(args):
        raise KeyError("a defect")

    monkeypatch.setattr(fpik_pin.cli.robots, "run", broken)
    monkeypatch.delenv("FPIK_TRACEBACK", raising=False)
    from fpik_pin.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["robots"])
    args.handler = broken
    monkeypatch.setattr("fpik_pin.cli.build_parser", lambda: _Fixed(parser, args))
    code = main(["robots"])
    err = capfd.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "unexpected KeyError" in err and "Traceback" not in err


class _Fixed:
    """A parser that returns prepared arguments (to inject a failing handler)."""

    def __init__(self, parser, args):
        self.parser, self.args = parser, args

    def parse_args(self, argv):
        return self.args


def test_view_fps_bound_matches_the_scene():
    from fpik_pin.cli import view

    assert view.MAX_FPS == viz.scene.MAX_FPS


def test_a_run_that_stops_at_the_first_grid_point_is_summarized(tmp_path, capfd):
    """q0 beyond the divergence bound: the run stops at once (exit 1), with no traceback."""
    q0 = ",".join(["1e5"] * 8)  # beyond the limits too: refused unless they are ignored
    code = main([*_track("--q0", q0, "--joint-limits", "ignore"), "--out", str(tmp_path / "out")])
    out, err = capfd.readouterr()
    assert code == 1 and "Traceback" not in out + err
    assert "run stopped early: diverged at grid point 0" in err
    assert (tmp_path / "out" / "metrics.json").exists()
