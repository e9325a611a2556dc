"""``fpik track`` through main(argv) and through the installed console script."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.atomic import write_text
from fpik_pin.plots import error_figure, save_png
from fpik_pin.trajectories import home_configuration, write_csv
from tests.helpers import EXACT, NOMINAL, assert_bad_input, chain_urdf, fpik_script, run_cli

#: A short run: 21 grid points, a small schedule.
SHORT = ["--resolution", "0.05", "--iters-first", "20", "--first-points", "2", "--iters", "5"]
#: SHORT's schedule alone, for a trajectory file (it brings its own s grid).
SHORT_SCHEDULE = SHORT[2:]
#: pinv with measured feedback tracks a reachable path to round-off [m].
TRACKED_TOL = 1e-6
#: pinv with the nominal Jacobian of the 10 m paper arm converges linearly: 5 iterations
#: per grid point leave sub-centimetre errors [m].
PAPER_TOL = 1e-2
#: Perturbed example-robot-data twins after 5 iterations per point [m].
TWIN_TOL = 1e-4
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
OUTPUTS = ("result.npz", "metrics.json", "joints.csv", "errors.png", "joints.png")


def read_joints_csv(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    return lines[0].split(","), np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])


def check_outputs(out: Path, nq: int, k: int) -> dict:
    for name in OUTPUTS:
        assert (out / name).is_file(), name
    assert not list(out.glob("*.tmp"))
    for png in ("errors.png", "joints.png"):
        assert (out / png).read_bytes()[:8] == PNG_MAGIC
    header, data = read_joints_csv(out / "joints.csv")
    assert data.shape == (k, nq + 1)
    result = fp.TrackResult.load(out / "result.npz")
    assert header == ["s", *result.robot["joint_names"]]  # the URDF's names, not q1..qn
    np.testing.assert_array_equal(data[:, 1:], result.q)
    np.testing.assert_array_equal(data[:, 0], result.s)
    metrics = json.loads((out / "metrics.json").read_text())
    for key in (
        "position_rms",
        "position_max",
        "orientation_rms",
        "orientation_max",
        "peak_joint_step",
        "measurements",
        "dropped",
        "status",
        "wall_time",
        "passed",
    ):
        assert key in metrics
    return metrics


def test_paper_arms_from_urdf_files(tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, _ = run_cli(
        [
            "track",
            "--nominal",
            NOMINAL,
            "--exact",
            EXACT,
            "--frame",
            "tool",
            "--trajectory",
            "joint:1:0.3ramp",
            "--solver",
            "pinv",
            "--out",
            out,
            "--tol-position",
            PAPER_TOL,  # this short schedule's own goal (the default 1 mm needs more iterations)
            *SHORT,
        ],
        capsys,
    )
    assert code == 0
    metrics = check_outputs(out, 8, 21)
    assert metrics["passed"] and metrics["position_max"] < PAPER_TOL
    assert metrics["measurements"] == 1 + 2 * 20 + 19 * 5
    assert "outputs in" in stdout


def test_paper_robot_with_fpi_defaults_writes_its_numbers(tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, _ = run_cli(
        [
            "track",
            "--robot",
            "paper",
            "--trajectory",
            "joint:1:0.3ramp",
            "--resolution",
            "0.02",
            "--solver",
            "fpi",
            "--out",
            out,
            "--json",
        ],
        capsys,
    )
    metrics = json.loads(stdout)
    assert code == (0 if metrics["passed"] else 1)
    assert metrics["solver"] == "fpi" and metrics["solver_params"]["R_a"] == 100.0
    assert metrics["solver_params"]["lambda_a"] == 5e-4
    assert metrics["schedule"] == {"first": 60, "first_points": 10, "rest": 10}
    assert metrics["exact"] == "paper:exact"


@pytest.mark.parametrize(
    ("robot", "trajectory", "solver"),
    [
        ("panda", "circle:0.03:yz", "pinv"),
        ("ur5", "line:0,0.05,0.02", "dls"),
        ("kinova", "joint:1:0.4sin,3:0.2cos", "oracle"),
    ],
)
def test_example_robot_data_arms_with_perturbed_twins(tmp_path, capsys, robot, trajectory, solver):
    out = tmp_path / robot
    code, _, err = run_cli(
        [
            "track",
            "--robot",
            robot,
            "--perturb-seed",
            3,
            "--trajectory",
            trajectory,
            "--solver",
            solver,
            "--out",
            out,
            "--quiet",
            *SHORT,
        ],
        capsys,
    )
    assert code == 0, err
    nq = fp.Robot.from_example_robot_data(robot).nq
    metrics = check_outputs(out, nq, 21)
    assert metrics["passed"] and metrics["position_max"] < TWIN_TOL
    assert metrics["perturbation"]["params"]["axis_deg"] == 5.0
    twin = fp.Robot.from_urdf(out / "exact.urdf", frame=metrics["robot"]["frame"])
    result = fp.TrackResult.load(out / "result.npz")
    measured = np.array([twin.pose12(q) for q in result.q])
    np.testing.assert_allclose(measured, result.measured, atol=1e-12)


def test_joint_limits_clamp_by_default(tmp_path, capsys):
    """Issue 16: the default was the paper's `ignore`; clamping is the default now, `ignore`
    the explicit opt-out."""
    panda = fp.Robot.from_example_robot_data("panda")
    within = {}
    for mode in ("default", "ignore"):
        out = tmp_path / mode
        # Broyden follows joint 4 of this trajectory to 2.2 rad when free (its limit: -0.07).
        argv = ["track", "--robot", "panda", "--trajectory", "joint:4:2.0sin", "--solver",
                "broyden", "--out", out, "--quiet", *SHORT]  # fmt: skip
        code, _, err = run_cli(argv + ([] if mode == "default" else ["--joint-limits", mode]),
                               capsys)  # fmt: skip
        assert code in (0, 1), err  # the run may miss its tolerance: the limit holds it back
        metrics = json.loads((out / "metrics.json").read_text())
        result = fp.TrackResult.load(out / "result.npz")
        assert metrics["joint_limits"] == result.meta["joint_limits"]
        within[metrics["joint_limits"]] = bool(
            np.all(result.q >= panda.lower) and np.all(result.q <= panda.upper)
        )
    assert within == {"clamp": True, "ignore": False}


def test_csv_and_npz_trajectories(tmp_path, capsys):
    panda = fp.Robot.from_example_robot_data("panda")
    q0 = home_configuration(panda)
    qs = q0 + np.outer(np.linspace(0, 0.2, 15), np.eye(7)[1])
    poses = np.array([panda.pose12(q) for q in qs])
    s = np.linspace(0, 1.4, 15)
    write_csv(tmp_path / "t.csv", s, poses)
    np.savez(tmp_path / "t.npz", s=s, poses=poses)
    for name in ("t.csv", "t.npz"):
        out = tmp_path / name.replace(".", "_")
        code, _, err = run_cli(
            [
                "track",
                "--robot",
                "panda",
                "--perturb-seed",
                0,
                "--trajectory",
                tmp_path / name,
                "--solver",
                "pinv",
                "--out",
                out,
                "--quiet",
                *SHORT_SCHEDULE,
            ],
            capsys,
        )
        assert code == 0, err
        metrics = check_outputs(out, 7, 15)
        assert metrics["position_max_all"] < TRACKED_TOL
        np.testing.assert_allclose(fp.TrackResult.load(out / "result.npz").s, s)


@pytest.mark.parametrize("grid", [["--duration", "2"], ["--resolution", "0.01"]])
def test_a_grid_option_with_a_trajectory_file_is_refused(tmp_path, capsys, grid):
    """--duration / --resolution with a file were accepted and ignored (its own s was used)."""
    panda = fp.Robot.from_example_robot_data("panda")
    q0 = panda.middle_configuration()
    write_csv(tmp_path / "t.csv", np.arange(3.0), np.array([panda.pose12(q0)] * 3))
    argv = ["track", "--robot", "panda", "--trajectory", tmp_path / "t.csv",
            "--out", tmp_path / "o", *grid]  # fmt: skip
    assert_bad_input(argv, capsys, grid[0], "t.csv", "generated")
    assert not (tmp_path / "o").exists()


def test_unreachable_circle_runs_to_the_end_and_reports(tmp_path, capsys):
    out = tmp_path / "far"
    code, _, err = run_cli(
        [
            "track",
            "--robot",
            "panda",
            "--perturb-seed",
            0,
            "--trajectory",
            "circle:3",
            "--solver",
            "dls",
            "--out",
            out,
            *SHORT,
        ],
        capsys,
    )
    assert code == 1
    line, remedy = err.strip().splitlines()[-2:]
    assert "max position error" in line and "at s =" in line and "Traceback" not in err
    assert remedy.startswith("fpik track: likely remedy: ")
    metrics = check_outputs(out, 7, 21)
    assert not metrics["passed"] and metrics["position_max"] > 1.0
    assert metrics["status"] == "ok" and metrics["grid_points"] == 21
    assert metrics["points_over_tolerance"] > 0


def test_option_values_reach_the_solver(tmp_path, capsys):
    out = tmp_path / "run"
    _, stdout, _ = run_cli(
        [
            "track",
            "--robot",
            "paper",
            "--trajectory",
            "joint:2:0.1sin",
            "--solver",
            "fpi",
            "--R-a",
            "auto",
            "--lambda-a",
            "1e-3",
            "--F",
            "0.5",
            "--W",
            ",".join(["1"] * 8),
            "--limiter",
            "off",
            "--out",
            out,
            "--json",
            "--no-plots",
            *SHORT,
        ],
        capsys,
    )
    params = json.loads(stdout)["solver_params"]
    assert params["R_a"] == "auto" and params["lambda_a"] == 1e-3 and params["limiter"] == "off"
    assert params["F"] == [0.5] * 12
    assert not (out / "errors.png").exists()
    _, stdout, _ = run_cli(
        [
            "track",
            "--robot",
            "paper",
            "--trajectory",
            "joint:2:0.1sin",
            "--solver",
            "dls",
            "--mu",
            "1e-3",
            "--adaptive",
            "--out",
            out,
            "--json",
            "--no-plots",
            *SHORT,
        ],
        capsys,
    )
    params = json.loads(stdout)["solver_params"]
    assert params["mu"] == 1e-3 and params["adaptive"] is True


def test_bad_inputs_give_one_line_and_exit_2(tmp_path, capsys):
    base = ["track", "--robot", "panda", "--out", tmp_path / "o", *SHORT]
    traj = ["--trajectory", "joint:1:0.1sin"]
    bad_csv = tmp_path / "bad.csv"
    bad_csv.write_text("s,x,y,z\n0,0,0,0\n")
    quat_csv = tmp_path / "quat.csv"
    quat_csv.write_text("s,x,y,z,qx,qy,qz,qw\n0,0.3,0,0.5,0,0,0,0.9\n")
    nan_csv = tmp_path / "nan.csv"
    nan_csv.write_text("s,x,y,z,qx,qy,qz,qw\n0,0.3,nan,0.5,0,0,0,1\n")
    two_joints = tmp_path / "two.urdf"
    two_joints.write_text(chain_urdf([("revolute", [0, 0, 0.1], [0, 0, 1])] * 2, tool=[0, 0, 1]))
    malformed = tmp_path / "bad.urdf"
    malformed.write_text("<robot name='x'><link name='a'>")
    cases = [
        (
            ["track", "--nominal", tmp_path / "missing.urdf", "--out", tmp_path / "o", *traj],
            "does not exist",
        ),
        (["track", "--nominal", malformed, "--out", tmp_path / "o", *traj], "bad.urdf"),
        ([*base, *traj, "--frame", "no_frame"], "no_frame"),
        (["track", "--robot", "robby", "--out", tmp_path / "o", *traj], "robby"),
        ([*base, "--trajectory", bad_csv], "missing column"),
        ([*base, "--trajectory", quat_csv], "unit quaternion"),
        ([*base, "--trajectory", nan_csv], "column y"),
        ([*base, "--trajectory", "joint:12:0.1sin"], "out of range"),
        ([*base, "--trajectory", "circle:-1"], "radius"),
        ([*base, *traj, "--solver", "newton"], "invalid choice"),
        ([*base, *traj, "--solver", "fpi", "--mu", "1e-3"], "does not apply to solver fpi"),
        ([*base, *traj, "--solver", "fpi", "--lambda-a", "nan"], "finite"),
        ([*base, *traj, "--solver", "fpi", "--lambda-a", "-1"], "> 0"),
        ([*base, *traj, "--F", "0.5,0.5"], "F has 2 entries"),
        ([*base, *traj, "--W", "2"], "(0, 1]"),
        ([*base, *traj, "--limiter", "soft"], "invalid choice"),
        ([*base, *traj, "--axis-deg", "2"], "--perturb-seed"),
        ([*base, *traj, "--perturb-seed", "1", "--exact", EXACT], "not both"),
        ([*base, *traj, "--exact", EXACT], "exact arm"),
        (
            ["track", "--robot", "paper", "--out", tmp_path / "o", *traj, "--exact", two_joints],
            "must be the same",
        ),
        ([*base, *traj, "--q0", "1,2"], "7"),
        (
            [*base, *traj, "--q0", "0,30,0,-90,0,90,45"],
            "panda_joint2 = 30 rad is outside its "
            "limits [-1.7628, 1.7628] rad (degrees? 30 deg is 0.5236 rad) (4 joints are)",
        ),
        ([*base, *traj, "--perturb-seed", "1", "--length-pct", "150"], "length_pct"),
        (["track", "--robot", "panda", *traj], "--out"),
        (["track", "--robot", "panda", "--out", bad_csv, *traj], "not a directory"),
        ([*base, *traj, "--max-command-step", "0.1,0.1"], "--max-command-step must be a number"),
        ([*base, *traj, "--max-lost", "-1"], "--max-lost"),
        ([*base, *traj, "--max-position-error", "0"], "--max-position-error"),
        ([*base, *traj, "--max-orientation-error", "4"], "--max-orientation-error must be"),
        ([*base, *traj, "--max-model-residual", "-1"], "--max-model-residual"),
    ]
    for argv, word in cases:
        assert_bad_input(argv, capsys, word)
    assert not (tmp_path / "o").exists()  # nothing written for bad input


def test_a_bad_guard_is_refused_before_the_sensor_is_connected(tmp_path, capsys):
    plugin = tmp_path / "arm.py"
    plugin.write_text(
        "class Arm:\n    def __init__(self):\n        raise ConnectionError('connected')\n"
    )
    argv = ["track", "--robot", "ur5", "--plant", f"{plugin}:Arm", "--trajectory",
            "line:0,0.05,0", "--out", tmp_path / "o", "--max-command-step", "0.1,0.1"]  # fmt: skip
    assert_bad_input(argv, capsys, "--max-command-step must be")


def test_an_error_bound_stops_the_run_and_names_the_likely_cause(tmp_path, capsys):
    # The twin's home pose is 11 cm off the path's start and its first reading 1 cm: a 1 mm
    # bound stops the run there; one above the start's error lets it through.
    code, _, err = run_cli(
        ["track", "--robot", "ur5", "--perturb-seed", "0", "--trajectory", "line:0,0.05,0",
         "--out", tmp_path, "--no-plots", "--max-position-error", "1e-3", *SHORT],
        capsys,
    )  # fmt: skip
    assert code == 1, err
    failure, remedy = err.strip().splitlines()[-2:]
    assert "watchdog at grid point 0: tracking error" in failure
    assert remedy.startswith("fpik track: likely remedy: the sensor's registration and the model")
    code, out, err = run_cli(
        ["track", "--robot", "ur5", "--perturb-seed", "0", "--trajectory", "line:0,0.05,0",
         "--out", tmp_path, "--json", "--max-position-error", "0.2", "--max-command-step",
         "0.05", "--max-lost", "0", "--drop-repeated", *SHORT],
        capsys,
    )  # fmt: skip
    assert code == 0 and json.loads(out)["status"] == "ok", err


def test_html_flag(tmp_path, capsys):
    pytest.importorskip("fpik_pin.viz")
    out = tmp_path / "html"
    code, _, err = run_cli(
        [
            "track",
            "--robot",
            "paper",
            "--trajectory",
            "joint:1:0.2sin",
            "--solver",
            "pinv",
            "--resolution",
            "0.1",
            "--iters-first",
            "5",
            "--first-points",
            "1",
            "--iters",
            "2",
            "--tol-position",
            "1",
            "--tol-orientation",
            "1",  # this test is about the page, not the accuracy of 2 iterations a point
            "--out",
            out,
            "--html",
            "--quiet",
            "--no-plots",
        ],
        capsys,
    )
    assert code == 0, err
    text = (out / "trajectory.html").read_text()
    assert text.lstrip().lower().startswith("<!doctype html") or "<html" in text[:2000].lower()


def test_writers_are_atomic(tmp_path, monkeypatch):
    target = tmp_path / "metrics.json"
    target.write_text("old")

    def broken_write(self, text, encoding=None):
        Path.write_bytes(self, text[:3].encode())
        raise OSError("disk full")

    monkeypatch.setattr(Path, "write_text", broken_write)
    with pytest.raises(OSError):
        write_text(target, "new content")
    monkeypatch.undo()
    assert target.read_text() == "old"
    assert not list(tmp_path.glob("*.tmp"))
    result = fp.track(
        fp.paper_arm(),
        fp.ModelPlant(fp.paper_arm()),
        np.tile(fp.paper_arm().pose12(np.zeros(8)), (3, 1)),
        np.zeros(8),
        fp.make_solver("pinv"),
        fp.Schedule(2, 1, 1),
    )
    fig = error_figure(result)
    png = tmp_path / "e.png"
    monkeypatch.setattr(fig, "savefig", lambda *a, **k: (_ for _ in ()).throw(OSError("no")))
    with pytest.raises(OSError):
        save_png(fig, png)
    assert not png.exists() and not list(tmp_path.glob("*.tmp"))


def test_help_texts(capsys):
    for command in ("track", "solve", "perturb", "robots"):
        code, out, _ = run_cli([command, "--help"], capsys)
        assert code == 0 and "--quiet" in out
    _, out, _ = run_cli(["track", "--help"], capsys)
    for word in (
        "joint:INDEX",
        "circle:RADIUS",
        "qx,qy,qz,qw",
        "--R-a",
        "--lambda-a",
        "--iters-first",
        "exit codes",
    ):
        assert word in out


def test_installed_console_script(tmp_path):
    out = tmp_path / "sub"
    proc = subprocess.run(
        [
            fpik_script(),
            "track",
            "--robot",
            "ur5",
            "--perturb-seed",
            "2",
            "--trajectory",
            "joint:2:0.2cos",
            "--solver",
            "pinv",
            "--out",
            str(out),
            "--json",
            *SHORT,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["passed"]
    check_outputs(out, 6, 21)
    proc = subprocess.run(
        [
            fpik_script(),
            "track",
            "--robot",
            "ur5",
            "--trajectory",
            str(tmp_path / "none.csv"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "none.csv" in proc.stderr


def test_track_view_streams_and_keeps_json_on_stdout(tmp_path):
    """fpik track --view: the viewer's URL (stderr with --json), the run passes as without it."""
    argv = ["track", "--robot", "ur5", "--perturb-seed", "2", "--trajectory", "line:0,0.01,0",
            "--out", str(tmp_path / "o"), "--json", "--view", "--view-fps", "5", *SHORT]  # fmt: skip
    proc = subprocess.run([fpik_script(), *argv], capture_output=True, text=True, timeout=300,
                          stdin=subprocess.DEVNULL)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["passed"]
    assert re.search(r"meshcat viewer: http://127\.0\.0\.1:\d+", proc.stderr), proc.stderr


def test_view_fps_without_view_is_refused(tmp_path, capsys):
    """--view-fps alone was accepted and did nothing (no viewer was started)."""
    argv = ["track", "--robot", "ur5", "--trajectory", "line:0,0.01,0", "--view-fps", "5",
            "--out", tmp_path / "o", *SHORT]  # fmt: skip
    assert_bad_input(argv, capsys, "--view-fps", "--view")
    assert not (tmp_path / "o").exists()


def test_the_view_rate_default_is_the_viewer_s():
    from fpik_pin.cli.track import VIEW_FPS
    from fpik_pin.viz.stream import MAX_FPS

    assert VIEW_FPS == MAX_FPS


def test_track_view_on_a_terminal_keeps_the_scene_until_enter(tmp_path, capsys, monkeypatch):
    """Closing the viewer ends its server and the browser's scene: on a terminal, fpik track
    --view waits for Enter after writing its outputs, then closes it."""
    from fpik_pin.viz import stream

    events = []
    real_close = stream.LiveView.close

    def close(self):
        events.append("close")
        real_close(self)

    def enter(*_):
        events.append(("enter", (tmp_path / "o" / "metrics.json").exists()))
        return ""

    monkeypatch.setattr(stream.LiveView, "close", close)
    monkeypatch.setattr("sys.stdin.isatty", lambda: True)
    monkeypatch.setattr("builtins.input", enter)
    code, out, err = run_cli(["track", "--robot", "ur5", "--perturb-seed", "2", "--trajectory",
                            "line:0,0.01,0", "--out", tmp_path / "o", "--view", *SHORT], capsys)  # fmt: skip
    assert code == 0, err
    assert events[0] == ("enter", True) and "close" in events[1:]  # outputs first, then Enter
    assert "press Enter to close it" in out


def test_default_solver_and_tolerances_track_a_figure_eight_file_on_ur5(tmp_path, capsys):
    """Issue 16: `fpik track --robot ur5 --exact twin.urdf --trajectory fig8.csv` with the
    defaults exited 1 (the paper's FPI lagged 7.9 cm); the defaults must track it to 1 mm."""
    ur5 = fp.load_robot("ur5")
    start = ur5.pose12(home_configuration(ur5))
    s = np.linspace(0.0, 1.0, 201)
    phase = 2 * np.pi * s
    poses = np.tile(start, (len(s), 1))
    poses[:, 10] += 0.05 * np.sin(phase)  # a 10 cm x 5 cm figure eight in the yz plane
    poses[:, 11] += 0.025 * np.sin(2 * phase)
    write_csv(tmp_path / "fig8.csv", s, poses)
    assert run_cli(["perturb", "--robot", "ur5", "-o", tmp_path / "twin.urdf", "--seed", 0,
                    "--quiet"], capsys)[0] == 0  # fmt: skip
    code, out, err = run_cli(["track", "--robot", "ur5", "--exact", tmp_path / "twin.urdf",
                              "--trajectory", tmp_path / "fig8.csv", "--out", tmp_path / "run",
                              "--json", "--no-plots"], capsys)  # fmt: skip
    metrics = json.loads(out)
    assert code == 0, err
    assert metrics["tol_position"] == 1e-3 and metrics["tol_orientation"] == 0.01
    assert metrics["passed"] and metrics["position_max"] < 1e-6


def test_an_arm_with_five_joints_gets_a_position_only_task(tmp_path, capsys):
    """A 5-joint arm cannot hold the orientation along a line: the full-pose default missed
    the README's line by 3.6 cm on so100; its default task is position-only, judged so."""
    code, out, err = run_cli(["track", "--robot", "so100", "--perturb-seed", 0, "--trajectory",
                              "line:0,0.05,0", "--out", tmp_path, "--json", "--no-plots",
                              *SHORT], capsys)  # fmt: skip
    metrics = json.loads(out)
    assert code == 0, err
    assert "5 joints" in err and "position-only" in err
    assert metrics["solver_params"]["F"] == [0.0] * 9 + [1.0] * 3
    assert not metrics["orientation_judged"] and metrics["passed"]
    assert metrics["position_max"] < 1e-6 < metrics["orientation_max"]


def test_a_position_only_task_from_the_command_line(tmp_path, capsys):
    """Issue 16: `--F 0,...,0,1,1,1` was rejected (F had to lie in (0, 1])."""
    F = ",".join(["0"] * 9 + ["1"] * 3)
    code, out, err = run_cli(["track", "--robot", "ur5", "--perturb-seed", 1, "--trajectory",
                              "line:0,0.03,0", "--F", F, "--out", tmp_path, "--json",
                              "--no-plots", *SHORT], capsys)  # fmt: skip
    metrics = json.loads(out)
    assert code == 0, err
    assert metrics["solver_params"]["F"] == [0.0] * 9 + [1.0] * 3
    assert metrics["passed"] and not metrics["orientation_judged"]
    assert metrics["position_max"] < 1e-6


def test_joint_names_with_commas_and_accents_head_joints_csv_as_csv(tmp_path, capsys):
    import csv

    chain = [("revolute", [0, 0, 0.3], [0, 0, 1]), ("revolute", [0, 0, 0.3], [0, 1, 0])]
    xml = chain_urdf(chain, tool=[0.2, 0, 0]).replace('"j1"', '"épaule, 1"')
    (tmp_path / "arm.urdf").write_text(xml, encoding="utf-8")
    argv = ["track", "--urdf", tmp_path / "arm.urdf", "--trajectory", "joint:2:0.1sin",
            "--out", tmp_path / "run", "--no-plots", "--quiet", *SHORT]  # fmt: skip
    assert run_cli(argv, capsys)[0] == 0
    with open(tmp_path / "run" / "joints.csv", encoding="utf-8", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["s", "épaule, 1", "j2"] and {len(r) for r in rows} == {3}


def test_a_path_the_arm_cannot_reach_is_named_as_the_remedy(tmp_path, capsys):
    # A planar arm (z axes) and a circle out of its plane: more iterations cannot help.
    planar = [("revolute", [0, 0, 0], [0, 0, 1]), ("revolute", [0.3, 0, 0], [0, 0, 1])]
    (tmp_path / "planar.urdf").write_text(chain_urdf(planar, tool=[0.3, 0, 0]))
    argv = ["track", "--urdf", tmp_path / "planar.urdf", "--trajectory", "circle:0.05:yz",
            "--out", tmp_path / "run", "--no-plots", *SHORT]  # fmt: skip
    code, _, err = run_cli(argv, capsys)
    assert code == 1
    remedy = err.strip().splitlines()[-1]
    assert remedy.startswith("fpik track: likely remedy: a path the arm can reach: at s = ")
    assert "100 % of the position error" in remedy and "more iterations" not in remedy
    code, _, err = run_cli([*argv[:4], "circle:0.5:xy", *argv[5:]], capsys)  # 1 m across
    assert code == 1
    assert "likely remedy: a path within the arm's reach: the target at s = " in err
