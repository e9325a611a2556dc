"""``fpik calibrate`` through main(argv): simulation, data files, exit codes."""

from __future__ import annotations

import json

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.cli import main
from fpik_pin.perturb import perturbed_twin

from .test_calibration import _fake_result

#: A simulated noise-free calibration matches its twin to this [m].
TWIN_TOL = 1e-10
#: Sensor noise of the data files made here [m] and [rad].
NOISE = 1e-4
SHORT = ["--resolution", "0.05", "--iters-first", "20", "--first-points", "2", "--iters", "5"]


def run_cli(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_bad_input(argv, capsys, *words):
    code, _, err = run_cli(argv, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err, err


def test_simulated_calibration_writes_a_urdf_that_fpik_track_takes(tmp_path, capsys):
    out = tmp_path / "ur5_calibrated.urdf"
    save = tmp_path / "cal.json"
    code, stdout, err = run_cli(
        [
            "calibrate",
            "--robot",
            "ur5",
            "--perturb-seed",
            "1",
            "--excite",
            "20",
            "-o",
            out,
            "--save",
            save,
            "--json",
        ],
        capsys,
    )
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["identifiable"] and summary["rank"] == 30
    assert summary["against_exact"]["poses"] == 1000
    assert summary["against_exact"]["position_max"] <= TWIN_TOL
    assert "<calibration" not in out.read_text()
    assert summary["default_frame"] == summary["frame"] == "tool0"  # its chain tip: no note
    loaded = fp.calibration.CalibrationResult.load(save)
    assert loaded.rank == 30
    twin, _ = perturbed_twin(
        fp.Robot.from_example_robot_data("ur5"), np.random.default_rng(1), label=":seed1"
    )
    exact = tmp_path / "twin.urdf"
    exact.write_text(twin.urdf_xml)
    code, _, err = run_cli(
        [
            "track",
            "--urdf",
            out,
            "--frame",
            "tool0",
            "--exact",
            exact,
            "--trajectory",
            "joint:1:0.2sin",
            "--solver",
            "pinv",
            "--out",
            tmp_path / "run",
            "--quiet",
            *SHORT,
        ],
        capsys,
    )
    assert code == 0, err


def test_the_calibrated_urdf_finds_its_meshes_from_where_it_is_written(tmp_path, capsys):
    from tests.helpers import arm_with_meshes, mesh_names

    path = arm_with_meshes(tmp_path)
    out = tmp_path / "calibrated" / "arm.urdf"
    code = main(["calibrate", "--urdf", str(path), "--perturb-seed", "0", "--excite", "12",
                 "-o", str(out), "--quiet"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    names = mesh_names(out.read_text())
    assert (out.parent / names["base"]).resolve() == (tmp_path / "meshes" / "box.stl").resolve()
    assert names["l1"] == str((tmp_path / "pkg" / "meshes" / "box.stl").resolve())


def test_a_one_joint_arm_calibrates_from_poses_or_positions(tmp_path, capsys):
    from tests.helpers import chain_urdf

    path = tmp_path / "one.urdf"
    path.write_text(chain_urdf([("revolute", [0.3, 0, 0], [0, 0, 1])], tool=[0.2, 0, 0.1]))
    for measure in ("pose", "position"):
        code = main(["calibrate", "--urdf", str(path), "--perturb-seed", "0", "--excite", "12",
                     "--measure", measure, "-o", str(tmp_path / "cal.urdf")])  # fmt: skip
        out = capsys.readouterr().out
        assert code == 0, out
        if measure == "position":  # no "nan rad" for what position data cannot measure
            assert "orientation not measured (position data)" in out and "nan" not in out


def test_exit_1_when_the_tolerance_is_not_met(tmp_path, capsys):
    code, stdout, _ = run_cli(
        [
            "calibrate",
            "--robot",
            "ur5",
            "--perturb-seed",
            "1",
            "--excite",
            "20",
            "--noise-position",
            "1e-3",
            "--noise-rotation",
            "1e-3",
            "--holdout",
            "0.2",
            "--tolerance",
            "1e-6",
            "--json",
        ],
        capsys,
    )
    assert code == 1
    failures = json.loads(stdout)["failures"]
    assert any("hold-out" in f for f in failures)


def test_one_outlier_is_named_and_does_not_fail_the_fit(tmp_path, capsys):
    # The fit's residual judged with the flagged outlier in it: one sample 1 cm off among 200
    # failed a fit that explains the others to 2.2 noise stds (7.2, with it: exit 1, "the
    # model does not explain the data").
    ur5 = fp.Robot.from_example_robot_data("ur5")
    twin, _ = perturbed_twin(ur5, np.random.default_rng(1))
    q = fp.calibration.excitation_poses(ur5, 200, rng=np.random.default_rng(0))
    plant = fp.ModelPlant(twin, NOISE, NOISE, np.random.default_rng(2))
    X = np.array([plant.measure(qk) for qk in q])
    X[7, 9] += 100 * NOISE
    path = tmp_path / "pairs.npz"
    np.savez(path, q=q, measured=X)
    code, stdout, _ = run_cli(
        ["calibrate", "--robot", "ur5", "--data", path, "--sigma-position", NOISE,
         "--sigma-rotation", NOISE, "--json"],
        capsys,
    )  # fmt: skip
    summary = json.loads(stdout)
    assert code == 0, summary["failures"]
    assert "1 sample(s) flagged as outliers" in summary["warnings"]


def test_exit_1_when_the_data_cannot_identify_the_model(tmp_path, capsys):
    ur5 = fp.Robot.from_example_robot_data("ur5")
    twin, _ = perturbed_twin(ur5, np.random.default_rng(2))
    q = np.tile(ur5.middle_configuration(), (30, 1))
    q[:, 0] += np.linspace(-1, 1, 30)  # only the first joint moves
    X = np.array([twin.pose12(qk) for qk in q])
    path = _fake_result(ur5, q, X).save(tmp_path / "run.npz")
    code, stdout, err = run_cli(["calibrate", "--robot", "ur5", "--data", path, "--json"], capsys)
    assert code == 1, err
    summary = json.loads(stdout)
    assert not summary["identifiable"]
    assert any("not excited" in w for w in summary["warnings"])


def test_bad_inputs_exit_2_with_one_line(tmp_path, capsys):
    assert_bad_input(["calibrate", "--robot", "ur5"], capsys, "--data", "--excite")
    assert_bad_input(["calibrate", "--excite", "5"], capsys, "--robot")
    assert_bad_input(
        ["calibrate", "--robot", "ur5", "--data", tmp_path / "none.npz"], capsys, "does not exist"
    )
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"PK\x03\x04 truncated")
    assert_bad_input(["calibrate", "--robot", "ur5", "--data", broken], capsys, "broken.npz")
    text = tmp_path / "poses.txt"  # a name that says neither format
    text.write_text("0,0,0,0,0,0,1,0,0,0,1,0,0,0,1,0,0,0\n")
    assert_bad_input(["calibrate", "--robot", "ur5", "--data", text], capsys, ".csv, .npz")
    panda = fp.Robot.from_example_robot_data("panda")
    other = _fake_result(panda, np.zeros((3, 7)), np.tile(panda.pose12(np.zeros(7)), (3, 1)))
    assert_bad_input(
        ["calibrate", "--robot", "ur5", "--data", other.save(tmp_path / "panda.npz")],
        capsys,
        "does not match",
    )
    assert_bad_input(
        ["calibrate", "--robot", "ur5", "--excite", "20", "--params", "links"], capsys, "links"
    )
    assert_bad_input(
        ["calibrate", "--robot", "ur5", "--excite", "20", "--holdout", "1.5"], capsys, "holdout"
    )
    assert_bad_input(["calibrate", "--robot", "ur5", "--excite", "2"], capsys, "too few poses")
    assert_bad_input(["calibrate", "--robot", "ur5", "--excite", "1e9"], capsys, "--excite")
    assert_bad_input(["calibrate", "--robot", "ur5", "--excite", "1000000"], capsys, "--excite")
    assert_bad_input(["calibrate", "--study"], capsys, "--out")
    # the study is a fixed experiment: an option it would ignore is refused, by name
    assert_bad_input(
        ["calibrate", "--study", "--out", str(tmp_path / "s"), "--robot", "ur5"], capsys, "--robot"
    )
    assert_bad_input(
        ["calibrate", "--study", "--out", str(tmp_path / "s"), "--excite", "20", "--json"],
        capsys,
        "--excite, --json",
    )
    bad_csv = tmp_path / "poses.csv"
    bad_csv.write_text("1,2,3\n4,5,6\n")
    assert_bad_input(["calibrate", "--robot", "ur5", "--data", bad_csv], capsys, "columns")


def test_outputs_never_replace_the_inputs(tmp_path, capsys):
    """-o or --save naming a --data file or a model's URDF would destroy what they come from."""
    ur5 = fp.Robot.from_example_robot_data("ur5")
    q = np.array([ur5.random_configuration(np.random.default_rng(k)) for k in range(30)])
    data = tmp_path / "poses.csv"
    np.savetxt(data, np.hstack([q, [ur5.pose12(qk) for qk in q]]), delimiter=",")
    urdf = tmp_path / "ur5.urdf"
    urdf.write_text(ur5.urdf_xml)
    before = {p: p.read_bytes() for p in (data, urdf)}
    for flag, target in (("-o", data), ("--save", data), ("-o", urdf)):
        argv = ["calibrate", "--urdf", urdf, "--data", data, flag, target]
        assert_bad_input(argv, capsys, flag, target.name, "input")
    assert_bad_input(
        ["calibrate", "--urdf", urdf, "--exact", urdf, "--excite", "30", "-o", urdf],
        capsys,
        "-o",
    )
    assert {p: p.read_bytes() for p in before} == before


def test_a_base_registration_is_judged_with_it_and_printed_for_track(capsys):
    # Simulated data are in the exact arm's frame; the registration takes the first joint's
    # placement, so the twin is compared with it (before: 3 cm off, exit 1).
    argv = ["calibrate", "--robot", "ur5", "--perturb-seed", "0", "--excite", "40"]
    code, out, err = run_cli([*argv, "--params", "placements,tool,base", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(out)
    assert summary["against_exact"]["position_max"] <= TWIN_TOL
    base = np.array(summary["base_frame"])
    assert base.shape == (7,) and abs(np.linalg.norm(base[3:]) - 1) <= TWIN_TOL
    assert "--base-frame" in run_cli([*argv, "--params", "base,placements"], capsys)[1]


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--out", "study"], ("--out", "--study")),
        (["--quick"], ("--quick", "--study")),
        (["--grid-only"], ("--grid-only", "--data")),
    ],
)
def test_options_this_calibration_would_ignore_are_refused(tmp_path, capsys, extra, words):
    # They were ignored: --out wrote nothing and the user got no study; --excite has no grid.
    argv = ["calibrate", "--robot", "ur5", "--perturb-seed", "0", "--excite", "20"]
    assert_bad_input([*argv, *extra], capsys, *words)


@pytest.mark.parametrize(
    "extra, flags",
    [
        (["--noise-position", "1e-3"], ("--noise-position", "--sigma-position")),
        (["--noise-rotation", "1e-3", "--noise-seed", "4"], ("--noise-rotation", "--noise-seed")),
        (["--excite-seed", "3"], ("--excite-seed", "--excite N")),
        (["--excite-method", "d-optimal"], ("--excite-method",)),
    ],
)
def test_simulation_options_with_data_are_refused(tmp_path, capsys, extra, flags):
    # With --data they changed nothing: the fit used its own noise std, not --noise-position.
    ur5 = fp.Robot.from_example_robot_data("ur5")
    q = fp.calibration.excitation_poses(ur5, 20, rng=np.random.default_rng(0))
    path = _fake_result(ur5, q, np.array([ur5.pose12(qk) for qk in q])).save(tmp_path / "r.npz")
    assert_bad_input(["calibrate", "--robot", "ur5", "--data", path, *extra], capsys, *flags)


@pytest.mark.parametrize("mode", [[], ["--quiet"], ["--json"]])
def test_a_failed_calibration_says_why_on_stderr_last(tmp_path, capsys, mode):
    """Exit 1 gave its reason only in stdout's summary, and with --quiet nowhere at all."""
    ur5 = fp.Robot.from_example_robot_data("ur5")
    q = np.tile(ur5.middle_configuration(), (30, 1))
    q[:, 0] += np.linspace(-1, 1, 30)  # only the first joint moves: not identifiable
    path = _fake_result(ur5, q, np.array([ur5.pose12(qk) for qk in q])).save(tmp_path / "r.npz")
    code, out, err = run_cli(["calibrate", "--robot", "ur5", "--data", path, *mode], capsys)
    assert code == 1
    last = err.strip().splitlines()[-1]
    assert last.startswith("fpik calibrate: FAILED: the data identify"), err
    assert "FAILED" not in out
    if mode == ["--quiet"]:
        assert out == ""


def test_a_calibrated_urdf_whose_chain_tip_lies_past_the_frame_says_which_frame_to_give(
    tmp_path, capsys
):
    out = tmp_path / "panda_calibrated.urdf"
    argv = ["calibrate", "--robot", "panda", "--perturb-seed", "3", "--excite", "40", "-o", out]
    code, stdout, err = run_cli(argv, capsys)
    assert code == 0, err
    assert fp.Robot.from_urdf(out).frame == "panda_hand_tcp"  # the file's own default
    assert (
        f'note: {out} loads with frame "panda_hand_tcp" by default; give --frame panda_hand '
        "(frame= in Python) for the calibrated frame"
    ) in stdout
