"""Sensor plug-ins, frame registration, position-only readings and partial tasks (issue 16)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.cli import main
from fpik_pin.sensors import POSITION_ONLY_F, RegisteredPlant, Registration, load_plant

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
MOCAP = f"{EXAMPLES / 'mocap_plant.py'}:MocapPlant"
#: The capture frame: 1 m / 0.5 m away, turned 45 deg about z; a marker 5.8 cm off the flange.
BASE = [1.0, 0.5, 0.0, 0.0, 0.0, 0.3826834324, 0.9238795325]
MARKER = [0.0, 0.05, 0.03, 0.0, 0.0, 0.0, 1.0]
SIGMA = 5e-4  # the sensor's position noise std [m]
#: Rounding of frame transforms composed and inverted [m / rad].
ROUND_TRIP_TOL = 1e-12
#: A position-only task tracked to round-off by the solvers that converge fast [m].
POSITION_TOL = 1e-6
#: First-order methods (FPI, Jacobian transpose) lag a moving target by millimetres [m].
FIRST_ORDER_LAG = 1e-2


def _cli(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_fake_motion_capture_through_the_cli_reaches_the_target_within_3_sigma(tmp_path, capsys):
    plant_args = {"robot": "ur5", "base": BASE, "marker": MARKER, "noise": SIGMA, "drop": 0.05}
    code, out, err = _cli(
        ["track", "--robot", "ur5", "--plant", MOCAP, "--plant-args", json.dumps(plant_args),
         "--base-frame", ",".join(map(str, BASE)), "--marker", ",".join(map(str, MARKER)),
         "--trajectory", "circle:0.05:yz", "--duration", "0.2", "--out", tmp_path / "run",
         "--tol-position", 6 * SIGMA, "--tol-orientation", 0.05, "--json", "--no-plots"],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    m = json.loads(out)
    assert m["dropped"] > 0.02 * m["measurements"]  # readings were lost, and the run went on
    assert m["true_position_rms"] <= 3 * SIGMA
    assert m["true_position_max"] <= 3 * SIGMA * np.sqrt(3)  # a 3-vector of N(0, σ²) entries
    assert m["exact"] == MOCAP
    # Without the registration the same readings start metres off (registered: within noise).
    code, out, _ = _cli(
        ["track", "--robot", "ur5", "--plant", MOCAP, "--plant-args", json.dumps(plant_args),
         "--trajectory", "circle:0.05:yz", "--duration", "0.05", "--out", tmp_path / "raw",
         "--json", "--no-plots"],
        capsys,
    )  # fmt: skip
    assert m["initial_position_error"] < 6 * SIGMA * np.sqrt(3)
    assert code in (0, 1) and json.loads(out)["initial_position_error"] > 0.1


def test_targets_in_the_sensor_frame_map_like_the_readings(tmp_path, capsys):
    reg = Registration(BASE, MARKER)
    ur5 = fp.load_robot("ur5")
    q = fp.solve(ur5, fp.ModelPlant(ur5), ur5.pose12(ur5.middle_configuration()),
                 ur5.middle_configuration()).q  # fmt: skip
    tool = ur5.pose12(q + 0.05)
    marker_in_sensor = reg.to_sensor(tool)
    np.testing.assert_allclose(reg.to_robot(marker_in_sensor), tool, atol=ROUND_TRIP_TOL)
    from fpik_pin.trajectories import write_csv

    path = tmp_path / "target.csv"
    write_csv(path, np.zeros(1), marker_in_sensor[None, :])
    plant_args = {"robot": "ur5", "base": BASE, "marker": MARKER, "perturb_seed": 0}
    code, out, err = _cli(
        ["solve", "--robot", "ur5", "--plant", MOCAP, "--plant-args", json.dumps(plant_args),
         "--base-frame", ",".join(map(str, BASE)), "--marker", ",".join(map(str, MARKER)),
         "--targets-frame", "sensor", "--target", path, "--json", "--restarts", "5"],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    res = json.loads(out)
    assert res["position_error"] <= 1e-6 and res["reached_position"] is None


def test_registered_plant_maps_readings_and_truth():
    ur5 = fp.load_robot("ur5")
    q = ur5.middle_configuration()
    reg = Registration(BASE, MARKER)

    class Sensor:  # sees the marker in the capture frame; has nothing but nq and measure
        nq = ur5.nq

        def measure(self, q):
            return reg.to_sensor(ur5.pose12(q))

    plant = RegisteredPlant(Sensor(), reg)
    np.testing.assert_allclose(plant.measure(q), ur5.pose12(q), atol=ROUND_TRIP_TOL)
    assert not hasattr(plant, "true_pose")  # only when the wrapped plant offers it
    with pytest.raises(fp.ConfigurationError, match="needs a method measure"):
        RegisteredPlant(type("NoMeasure", (), {"nq": 6})())


@pytest.mark.parametrize("name", sorted(set(fp.SOLVERS) - {"oracle"}))
def test_each_solver_handles_a_position_only_plant(name):
    """Readings of 3 values and F = 0 on the rotation: the position is tracked, the rotation
    left free (its errors are NaN: nothing measured them)."""
    ur5 = fp.load_robot("ur5")
    q0 = ur5.middle_configuration() + 0.1
    qs = q0 + np.outer(np.linspace(0, 0.2, 30), np.ones(6))
    targets = np.array([ur5.pose12(q) for q in qs])
    targets[:, :9] = np.eye(3).ravel()  # an unreachable orientation: it must not matter

    class Marker:
        nq = ur5.nq

        def measure(self, q):
            return ur5.pose12(q)[9:]

    kwargs = {"fpi": {"lambda_a": 0.3}, "jt": {"gain": 0.5}}.get(name, {})
    solver = fp.make_solver(name, F=POSITION_ONLY_F, **kwargs)
    schedule = fp.Schedule(first=200, first_points=10, rest=40)
    r = fp.track(ur5, Marker(), targets, q0, solver, schedule)
    assert r.ok and np.all(np.isnan(r.orientation_error))
    tol = FIRST_ORDER_LAG if name in ("fpi", "jt") else POSITION_TOL
    assert r.position_error[10:].max() <= tol, name


def test_a_position_only_plant_needs_a_position_only_task():
    ur5 = fp.load_robot("ur5")

    class Marker:
        nq = ur5.nq

        def measure(self, q):
            return ur5.pose12(q)[9:]

    q0 = ur5.middle_configuration()
    targets = np.array([ur5.pose12(q0)])
    with pytest.raises(fp.MeasurementError, match="F = 0 on the 9 rotation entries"):
        fp.track(ur5, Marker(), targets, q0, fp.PseudoinverseSolver())
    tracker = fp.Tracker(ur5, fp.PseudoinverseSolver(F=POSITION_ONLY_F))
    tracker.reset(q0, ur5.pose12(q0)[9:])
    assert tracker.position_only and tracker.step(targets[0]).shape == (6,)


def test_a_sensor_that_turns_position_only_mid_run_stops_a_full_pose_task():
    """Full poses, then 3 values (the marker's orientation lost): a full-pose task must not
    take the made-up identity rotations as measured (it turned the tool by 1.1 rad, status
    ok, the orientation errors hidden as NaN)."""
    ur5 = fp.load_robot("ur5")
    q0 = ur5.middle_configuration()
    targets = np.array([ur5.pose12(q0 + 0.01 * k) for k in range(10)])

    class Turning:
        nq, calls = ur5.nq, 0

        def measure(self, q):
            self.calls += 1
            return ur5.pose12(q) if self.calls <= 5 else ur5.pose12(q)[9:]

    schedule = fp.Schedule(first=2, first_points=0, rest=2)
    r = fp.track(ur5, Turning(), targets, q0, fp.PseudoinverseSolver(), schedule)
    assert not r.ok and "position-only" in r.status and "grid point 2" in r.status
    assert len(r.q) == 2 and np.all(np.isfinite(r.orientation_error))
    free = fp.track(ur5, Turning(), targets, q0, fp.PseudoinverseSolver(F=POSITION_ONLY_F),
                    schedule)  # fmt: skip
    assert free.ok and free.position_error.max() <= POSITION_TOL


def test_open_loop_on_a_position_only_plant_tells_no_orientation_error():
    # Before: 3.0-3.1 rad, the tool's orientation against the readings' stand-in identity.
    ur5 = fp.load_robot("ur5")
    q0 = ur5.middle_configuration()

    class Marker:
        nq = ur5.nq

        def measure(self, q):
            return ur5.pose12(q)[9:]

        def true_pose(self, q):
            return ur5.pose12(q)[9:]

    targets = np.array([ur5.pose12(q0 + 0.01 * k) for k in range(5)])
    r = fp.track_open_loop(ur5, Marker(), targets, q0, schedule=fp.Schedule(first=20, rest=20))
    assert np.all(np.isnan(r.orientation_error)) and np.all(np.isnan(r.true_orientation_error))
    assert np.all(np.isnan(r.orientation_error_frobenius))
    assert r.position_error.max() <= POSITION_TOL


def test_position_only_task_on_a_full_pose_plant():
    """A partial task: F = 0 on the rotation frees it; the position is still reached."""
    ur5 = fp.load_robot("ur5")
    q0 = ur5.middle_configuration()
    target = ur5.pose12(q0 + 0.3)
    target[:9] = np.eye(3).ravel()
    free = fp.solve(ur5, fp.ModelPlant(ur5), target, q0,
                    fp.DampedLeastSquaresSolver(F=POSITION_ONLY_F), tol_orientation=10.0)  # fmt: skip
    assert free.converged and free.position_error <= POSITION_TOL


def test_cli_position_only_plug_in_gets_a_position_only_task(tmp_path, capsys):
    args = json.dumps({"robot": "ur5", "position_only": True, "noise": 0.0})
    code, out, err = _cli(
        ["track", "--robot", "ur5", "--plant", MOCAP, "--plant-args", args, "--solver", "dls",
         "--trajectory", "line:0,0.05,0", "--duration", "0.05", "--out", tmp_path, "--json",
         "--no-plots"],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    m = json.loads(out)
    assert m["solver_params"]["F"] == list(POSITION_ONLY_F)
    assert m["true_position_max"] <= POSITION_TOL
    code, _, err = _cli(
        ["track", "--robot", "ur5", "--plant", MOCAP, "--plant-args", args, "--marker",
         "0,0,0.05", "--trajectory", "line:0,0.05,0", "--duration", "0.05", "--out", tmp_path],
        capsys,
    )  # fmt: skip
    assert code == 2 and "cannot take a marker offset" in err


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--plant", "nocolon"], "module:Class"),
        (["--plant", "no_such_module_xyz:Plant"], "cannot be imported"),
        (["--plant", f"{EXAMPLES / 'mocap_plant.py'}:Nope"], "has no class Nope"),
        (["--plant", MOCAP, "--plant-args", "{bad"], "--plant-args is not JSON"),
        (["--plant", MOCAP, "--plant-args", "[1]"], "must be a JSON object"),
        (["--plant", MOCAP, "--plant-args", '{"colour": 1}'], "unexpected keyword"),
        (["--plant", MOCAP, "--perturb-seed", "1"], "--plant replaces --perturb-seed"),
        (["--base-frame", "0,0,0"], "apply to the readings of a --plant"),
        (["--plant", MOCAP, "--base-frame", "0,0"], "--base-frame needs 3 values"),
        (["--plant", MOCAP, "--marker", "0,0,0,0,0,0,3"], "marker is not a rigid transform"),
        (["--plant", MOCAP, "--plant-args", '{"robot": "panda"}'], "nq = 7"),
    ],
)
def test_bad_plant_options_exit_2(extra, message, tmp_path, capsys):
    code, _, err = _cli(
        ["solve", "--robot", "ur5", "--position", "0.3,0.1,0.4", "--quat", "0,1,0,0", *extra],
        capsys,
    )
    assert code == 2 and message in err and err.count("\n") == 1, err


def test_load_plant_from_an_importable_module():
    plant = load_plant("tests.helpers:Sensor", {"robot": fp.load_robot("ur5")})
    assert plant.nq == 6
    with pytest.raises(fp.ConfigurationError, match="nq"):
        load_plant("tests.helpers:scenario1_targets", {"nominal": fp.load_robot("ur5"),
                                                       "points": 1})  # fmt: skip


def test_a_run_that_lost_most_readings_names_the_sensor_as_the_remedy(tmp_path, capsys):
    # Before, the remedy was tolerances above the sensor's noise or more iterations.
    plant_args = {"robot": "ur5", "drop": 0.8, "seed": 4}  # seed 4: the first reading arrives
    code, _, err = _cli(
        ["track", "--robot", "ur5", "--plant", MOCAP, "--plant-args", json.dumps(plant_args),
         "--trajectory", "circle:0.05:yz", "--duration", "0.05", "--out", tmp_path / "run",
         "--no-plots"],
        capsys,
    )  # fmt: skip
    assert code == 1, err
    remedy = err.strip().splitlines()[-1]
    assert remedy.startswith("fpik track: likely remedy: a sensor that delivers its readings (")


PLANT_FAULT = """
import fpik_pin as fp


class Stalls:
    def __init__(self):
        self.arm, self.nq, self.calls = fp.load_robot("ur5"), 6, 0

    def measure(self, q):
        self.calls += 1
        if self.calls > 3:
            raise TimeoutError("no frame within 50 ms")
        return self.arm.pose12(q)


class LosesOrientation(Stalls):
    def measure(self, q):
        self.calls += 1
        return self.arm.pose12(q)[9:] if self.calls > 3 else self.arm.pose12(q)


class NotConnected(Stalls):
    @property
    def nq(self):
        raise ConnectionError("no arm at 10.0.0.2")

    @nq.setter
    def nq(self, value):
        pass
"""


@pytest.mark.parametrize(
    ("plant", "extra", "fault", "fix"),
    [("Stalls", [], "TimeoutError", "the plant's measure(q)"),
     ("LosesOrientation", [], "position-only", "a position-only task, --F 0,0,0,0,0,0,0,0,0,1,1,1"),
     # Before: a marker offset's refusal counted as a lost reading, and the run went on.
     ("LosesOrientation", ["--marker", "0,0,0.05"], "cannot take a marker offset",
      "no --marker for a position-only sensor")],
)  # fmt: skip
def test_a_run_stopped_by_a_plant_fault_names_the_plant_as_the_remedy(
    plant, extra, fault, fix, tmp_path, capsys
):
    # Before: "a smaller step (--solver dls, ...) or a start away from singularities".
    (tmp_path / "stalls.py").write_text(PLANT_FAULT)
    code, _, err = _cli(
        ["track", "--robot", "ur5", "--plant", f"{tmp_path / 'stalls.py'}:{plant}", *extra,
         "--trajectory", "circle:0.05:yz", "--duration", "0.05", "--out", tmp_path / "run",
         "--no-plots"],
        capsys,
    )  # fmt: skip
    assert code == 1, err
    failure, remedy = err.strip().splitlines()[-2:]
    assert "plant fault" in failure and fault in failure
    assert remedy.startswith(f"fpik track: likely remedy: {fix}")


def test_a_plug_in_whose_nq_raises_is_named_in_one_line(tmp_path, capsys):
    # Before: "unexpected ConnectionError: no arm at 10.0.0.2 (a defect of fpik_pin; ...)".
    (tmp_path / "stalls.py").write_text(PLANT_FAULT)
    code, _, err = _cli(
        ["solve", "--robot", "ur5", "--plant", f"{tmp_path / 'stalls.py'}:NotConnected",
         "--position", "0.3,0.1,0.4", "--quat", "0,1,0,0"],
        capsys,
    )  # fmt: skip
    assert code == 2 and err.count("\n") == 1, err
    assert "NotConnected.nq raised ConnectionError: no arm at 10.0.0.2" in err, err


def test_a_position_only_plug_in_with_a_marker_offset_is_refused_at_setup():
    class Marker:  # declares its readings position-only
        nq, position_only = 6, True

        def measure(self, q):
            return np.zeros(3)

    with pytest.raises(fp.ConfigurationError, match="cannot take a marker offset"):
        RegisteredPlant(Marker(), Registration(marker=[0.0, 0.0, 0.05]))
