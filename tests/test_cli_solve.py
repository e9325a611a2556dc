"""``fpik solve``: point IK from the command line."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.pose import to_quaternion
from fpik_pin.trajectories import write_csv
from tests.helpers import EXACT, NOMINAL, assert_bad_input, fpik_script, run_cli

#: The default tolerances of fpik solve [m, rad].
SOLVE_TOL = 1e-6


@pytest.fixture(scope="module")
def panda_target():
    panda = fp.Robot.from_example_robot_data("panda")
    q = np.array([0.2, -0.3, 0.1, -2.0, 0.3, 1.8, 0.5])
    return panda.pose12(q)


def _target_args(x):
    return [
        "--position",
        ",".join(map(repr, x[9:].tolist())),
        "--quat",
        ",".join(map(repr, to_quaternion(x).tolist())),
    ]


def test_solve_on_panda_prints_q_and_errors(capsys, panda_target):
    code, out, _ = run_cli(["solve", "--robot", "panda", *_target_args(panda_target)], capsys)
    assert code == 0
    assert "converged" in out and "panda_joint7" in out and "position error" in out
    code, out, _ = run_cli(
        ["solve", "--robot", "panda", *_target_args(panda_target), "--json"], capsys
    )
    res = json.loads(out)
    assert res["converged"] and res["position_error"] <= SOLVE_TOL
    panda = fp.Robot.from_example_robot_data("panda")
    np.testing.assert_allclose(panda.pose12(np.array(res["q"]))[9:], panda_target[9:], atol=1e-6)


def test_solve_takes_urdf_as_track_and_calibrate_do(capsys):
    nominal = fp.paper_arm("nominal")
    x = nominal.pose12(np.full(8, 0.2))
    code, out, err = run_cli(["solve", "--urdf", NOMINAL, *_target_args(x), "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["position_error"] <= SOLVE_TOL


def test_solve_clamped_into_the_joint_limits(capsys, panda_target):
    panda = fp.Robot.from_example_robot_data("panda")
    code, out, _ = run_cli(
        ["solve", "--robot", "panda", *_target_args(panda_target), "--json",
         "--joint-limits", "clamp"],
        capsys,
    )  # fmt: skip
    res = json.loads(out)
    assert code == 0 and res["converged"] and res["joint_limits"] == "clamp"
    q = np.array(res["q"])
    assert np.all(q >= panda.lower) and np.all(q <= panda.upper)


def test_joint_limits_reach_the_point_ik(capsys, panda_target, monkeypatch):
    import fpik_pin.tracking

    seen = []
    real = fpik_pin.tracking.solve_with_restarts

    def spy(*args, **kwargs):
        seen.append(kwargs.get("joint_limits"))
        return real(*args, **kwargs)

    monkeypatch.setattr(fpik_pin.tracking, "solve_with_restarts", spy)
    for mode in ("clamp", "ignore"):
        run_cli(["solve", "--robot", "panda", *_target_args(panda_target), "--joint-limits",
                 mode, "--quiet"], capsys)  # fmt: skip
    assert seen == ["clamp", "ignore"]


def test_solve_with_a_perturbed_twin_and_the_paper_arms(capsys, panda_target):
    code, out, _ = run_cli(
        ["solve", "--robot", "panda", "--perturb-seed", "4", "--json", *_target_args(panda_target)],
        capsys,
    )
    res = json.loads(out)
    assert code == 0 and res["converged"] and res["exact"].startswith("perturbed:")
    paper = fp.paper_arm("nominal")
    target = paper.pose12(np.full(8, 0.3))
    code, out, _ = run_cli(
        ["solve", "--nominal", NOMINAL, "--exact", EXACT, "--json", *_target_args(target)], capsys
    )
    res = json.loads(out)
    assert code == 0 and res["converged"]
    exact = fp.paper_arm("exact")
    assert np.linalg.norm(exact.pose12(np.array(res["q"]))[9:] - target[9:]) <= SOLVE_TOL


def test_solve_from_a_file_row(tmp_path, capsys, panda_target):
    write_csv(tmp_path / "t.csv", np.array([0.0, 1.0]), np.vstack([panda_target] * 2))
    code, out, _ = run_cli(
        ["solve", "--robot", "panda", "--target", tmp_path / "t.csv", "--row", "1", "--quiet"],
        capsys,
    )
    assert code == 0 and len(out.strip().split(",")) == 7  # --quiet: just q
    assert_bad_input(["solve", "--robot", "panda", "--target", tmp_path / "t.csv"], capsys, "--row")
    assert_bad_input(
        ["solve", "--robot", "panda", "--target", tmp_path / "t.csv", "--row", "5"],
        capsys,
        "out of range",
    )


def test_unreachable_target_exits_1(capsys):
    code, out, _ = run_cli(
        [
            "solve",
            "--robot",
            "ur5",
            "--position",
            "3,0,0",
            "--quat",
            "0,0,0,1",
            "--max-iter",
            "50",
            "--json",
        ],
        capsys,
    )
    res = json.loads(out)
    assert code == 1 and not res["converged"] and res["position_error"] > 1.0


def test_solve_with_restarts_patience_and_a_time_budget(capsys):
    ur5 = fp.Robot.from_example_robot_data("ur5")
    target = ur5.pose12(np.array([2.5, -2.0, 2.2, 1.0, -2.5, 0.4]))
    where = [f"--position={','.join(map(repr, target[9:].tolist()))}",
             f"--quat={','.join(map(repr, to_quaternion(target).tolist()))}"]  # fmt: skip
    argv = ["solve", "--robot", "ur5", *where, "--json", "--max-iter", "40",
            "--joint-limits", "clamp", "--tol-position", "1e-5", "--tol-orientation", "1e-5"]  # fmt: skip
    code, out, _ = run_cli([*argv, "--restarts", "30", "--patience", "8"], capsys)
    res = json.loads(out)
    assert code == 0 and res["converged"] and res["starts"] >= 1
    q = np.array(res["q"])
    assert np.all(q >= ur5.lower) and np.all(q <= ur5.upper)
    again = json.loads(run_cli([*argv, "--restarts", "30", "--patience", "8"], capsys)[1])
    assert again["q"] == res["q"]  # the restarts' seed makes runs repeat
    code, out, _ = run_cli([*argv, "--restarts", "30", "--time-budget", "1e-9"], capsys)
    assert json.loads(out)["starts"] == 1 or json.loads(out)["converged"]


def test_solve_bad_inputs(capsys, panda_target):
    t = _target_args(panda_target)
    cases = [
        (
            ["solve", "--robot", "panda", "--position", "0.3,0,0.5", "--quat", "0,0,0,2"],
            "unit quaternion",
        ),
        (["solve", "--robot", "panda", "--position", "0.3,0", "--quat", "0,0,0,1"], "3 values"),
        (["solve", "--robot", "panda", "--position", "0.3,0,nan", "--quat", "0,0,0,1"], "finite"),
        (["solve", "--robot", "panda", "--position", "0.3,0,0.5", "--F", "1"], "no --quat"),
        (["solve", "--robot", "panda", *t, "--solver", "fpi", "--mu", "1"], "does not apply"),
        (["solve", "--robot", "panda", *t, "--q0", "0,0"], "7"),
        (["solve", "--robot", "panda", *t, "--target", "x.csv"], "not both"),
        (["solve", "--robot", "nope", *t], "nope"),
        (["solve", "--robot", "panda", *t, "--joint-limits", "soft"], "clamp"),
        (["solve", "--robot", "panda", *t, "--restarts", "-1"], "--restarts"),
        (["solve", "--robot", "panda", *t, "--patience", "0"], "--patience"),
        (["solve", "--robot", "panda", *t, "--time-budget", "0"], "--time-budget"),
    ]
    for argv, word in cases:
        assert_bad_input(argv, capsys, word)


def test_solve_console_script(panda_target):
    proc = subprocess.run(
        [fpik_script(), "solve", "--robot", "panda", "--json", *_target_args(panda_target)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["converged"]


@pytest.mark.parametrize(("spec", "frame"), [("paper:nominal", "tool"), ("paper", "link5")])
def test_paper_specs_get_the_exact_paper_arm_as_twin_on_the_same_frame(spec, frame, capsys):
    q = np.full(fp.load_robot(spec, frame).nq, 0.3)
    target = fp.load_robot("paper:exact", frame).pose12(q)
    code, out, _ = run_cli(
        ["solve", "--robot", spec, "--frame", frame, "--json", *_target_args(target)], capsys
    )
    res = json.loads(out)
    assert (res["robot"], res["exact"], res["frame"]) == ("paper:nominal", "paper:exact", frame)
    assert code == 0 and len(res["q"]) == len(q)


#: The issue's pose: the old default (no limits) answered shoulder_lift -12.61, wrist_1 12.85.
UR5_POSE = ["--position", "0.3,-0.3,0.4", "--quat", "0,1,0,0"]


def test_solve_on_ur5_stays_within_the_limits_unless_asked(capsys):
    ur5 = fp.load_robot("ur5")
    rng = np.random.default_rng(16)
    targets = [UR5_POSE] + [
        ["--position=" + ",".join(f"{v:.4f}" for v in p), "--quat", "0,1,0,0"]
        for p in rng.uniform([-0.5, -0.5, 0.1], [0.5, 0.5, 0.6], (4, 3))
    ]
    for target in targets:
        code, out, _ = run_cli(["solve", "--robot", "ur5", *target, "--json"], capsys)
        res = json.loads(out)
        q = np.array(res["q"])
        assert np.all(q >= ur5.lower) and np.all(q <= ur5.upper), target
        assert res["within_limits"] and not res["warnings"]
    code, out, err = run_cli(
        ["solve", "--robot", "ur5", *UR5_POSE, "--joint-limits", "ignore", "--json"], capsys
    )
    res = json.loads(out)
    assert code == 0 and not res["within_limits"] and "outside its limits" in err
    assert any("shoulder_lift_joint" in w for w in res["warnings"])


def test_solve_restarts_and_seed(capsys):
    # From a start folded against the limits, one start fails and restarts succeed.
    argv = ["solve", "--robot", "ur5", *UR5_POSE, "--q0", "6.2,6.2,3.1,6.2,6.2,6.2",
            "--max-iter", "15", "--json"]  # fmt: skip
    code, out, err = run_cli(argv, capsys)
    one = json.loads(out)
    assert one["starts"] == 1
    if code == 1:
        assert "--restarts" in err  # the remedy is named
    code, out, _ = run_cli([*argv, "--restarts", "30", "--seed", "3"], capsys)
    many = json.loads(out)
    assert code == 0 and many["converged"] and many["starts"] >= 1
    again = json.loads(run_cli([*argv, "--restarts", "30", "--seed", "3"], capsys)[1])
    assert again["q"] == many["q"]  # the seed makes it repeat


def test_solve_a_position_only_task_on_a_five_joint_arm(capsys):
    # so100 cannot also hold the orientation asked; F = 0 on the rotation leaves it free.
    F = ",".join(["0"] * 9 + ["1"] * 3)
    argv = ["solve", "--robot", "so100", "--position", "0.1,0,0.1", "--quat", "0,0,0,1"]
    code, out, err = run_cli([*argv, "--F", F, "--restarts", "10"], capsys)
    assert code == 0, err
    assert "converged" in out and "not asked" in out


def test_a_target_far_out_of_reach_is_bad_input_as_in_track(tmp_path, capsys):
    # Millimetres given for metres; before, the run diverged with a hint to restart.
    far = ["solve", "--robot", "panda", "--position", "400,100,500", "--quat", "0,0,0,1"]
    assert_bad_input(far, capsys, "from the first joint of panda", "metres")
    panda = fp.Robot.from_example_robot_data("panda")
    x = panda.pose12(np.array([0.2, -0.3, 0.1, -2.0, 0.3, 1.8, 0.5]))
    x[9:] *= 1000
    write_csv(tmp_path / "mm.csv", np.zeros(1), x[None, :])
    argv = ["solve", "--robot", "panda", "--target", tmp_path / "mm.csv"]
    assert_bad_input(argv, capsys, "mm.csv", "from the first joint of panda")


def test_the_remedy_line_always_names_a_remedy(tmp_path, capsys):
    from tests.helpers import chain_urdf

    planar = [("revolute", [0, 0, 0], [0, 0, 1]), ("revolute", [0.3, 0, 0], [0, 0, 1])]
    path = tmp_path / "planar.urdf"
    path.write_text(chain_urdf(planar, tool=[0.3, 0, 0]))
    # Out of the arm's plane: every start stalls, with the restarts and solver already advised.
    argv = ["solve", "--urdf", path, "--position", "0.3,0.2,0.1", "--quat", "0,0,0,1",
            "--F", "0,0,0,0,0,0,0,0,0,1,1,1", "--restarts", "20", "--patience", "5"]  # fmt: skip
    code, _, err = run_cli(argv, capsys)
    assert code == 1
    line = err.strip().splitlines()[-1]
    assert line.endswith("check that the target is reachable within the joint limits"), line
    assert "--position alone" not in line  # the task is position-only already


def test_a_full_pose_for_an_arm_of_fewer_than_six_joints_suggests_the_position_alone(
    tmp_path, capsys
):
    from tests.helpers import chain_urdf

    planar = [("revolute", [0, 0, 0], [0, 0, 1]), ("revolute", [0.3, 0, 0], [0, 0, 1])]
    path = tmp_path / "planar.urdf"
    path.write_text(chain_urdf(planar, tool=[0.3, 0, 0]))
    # In the arm's plane and within reach, but turned about x: no q holds that rotation.
    argv = ["solve", "--urdf", path, "--position", "0.2,0.3,0", "--quat", "0.7071068,0,0,0.7071068",
            "--restarts", "2", "--max-iter", "50"]  # fmt: skip
    code, _, err = run_cli(argv, capsys)
    assert code == 1
    line = err.strip().splitlines()[-1]
    assert "--position alone (a 2-joint arm reaches few full poses" in line, line


def test_a_q0_outside_the_limits_is_refused_unless_they_are_ignored(capsys, panda_target):
    argv = ["solve", "--robot", "panda", *_target_args(panda_target), "--q0", "0,0,0,-4,0,2,0"]
    assert_bad_input(argv, capsys, "--q0: panda_joint4 = -4 rad is outside its limits")
    code, out, _ = run_cli([*argv, "--joint-limits", "ignore", "--json"], capsys)
    assert code in (0, 1) and len(json.loads(out)["q"]) == 7


def test_a_position_alone_is_a_position_only_target(tmp_path, capsys):
    from tests.helpers import chain_urdf

    planar = [("revolute", [0, 0, 0], [0, 0, 1]), ("revolute", [0.3, 0, 0], [0, 0, 1])]
    path = tmp_path / "planar.urdf"
    path.write_text(chain_urdf(planar, tool=[0.3, 0, 0]))
    code, out, _ = run_cli(["solve", "--urdf", path, "--position", "0.2,0.3,0", "--json"], capsys)
    res = json.loads(out)
    assert code == 0 and res["converged"] and res["position_error"] <= SOLVE_TOL
    assert_bad_input(["solve", "--urdf", path, "--position", "0.2,0.3,0", "--F", "1"], capsys,
                     "--F weights the rotation but no --quat was given")  # fmt: skip


def test_a_quiet_solve_that_did_not_converge_still_says_why(capsys):
    """With --quiet, exit 1 came with q on stdout and no reason anywhere."""
    argv = ["solve", "--robot", "ur5", "--position", "5,0,0", "--max-iter", "5", "--quiet"]
    code, out, err = run_cli(argv, capsys)
    assert code == 1 and len(out.strip().split(",")) == 6  # --quiet: still just q
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fpik solve: not converged"), err
