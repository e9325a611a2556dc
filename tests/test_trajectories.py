"""Trajectory files (CSV / NPZ), generated trajectories and the start configuration."""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.catalog import EXAMPLE_ARMS, load_robot
from fpik_pin.exceptions import PoseError, TrajectoryError
from fpik_pin.pose import to_quaternion
from fpik_pin.trajectories import (
    dexterity,
    generate,
    grid,
    home_configuration,
    is_generated,
    load,
    parse_joint_spec,
    read_csv,
    read_npz,
    read_trajectory,
    write_csv,
)

#: Round trip through a CSV written with repr() floats.
ROUNDTRIP_TOL = 1e-12
#: Geometry of generated paths [m].
PATH_TOL = 1e-12


@pytest.fixture(scope="module")
def panda():
    return fp.Robot.from_example_robot_data("panda")


@pytest.fixture
def poses(nominal, rng):
    q0 = nominal.random_configuration(rng) * 0.3
    qs = q0 + np.outer(np.linspace(0, 0.2, 6), np.ones(nominal.nq))
    return np.linspace(0, 0.5, 6), np.array([nominal.pose12(q) for q in qs])


def _write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize("quaternion", [True, False])
def test_csv_round_trip(tmp_path, poses, quaternion):
    s, P = poses
    write_csv(tmp_path / "t.csv", s, P, quaternion=quaternion)
    traj = read_trajectory(tmp_path / "t.csv")
    np.testing.assert_allclose(traj.s, s, atol=0)
    np.testing.assert_allclose(traj.poses, P, atol=ROUNDTRIP_TOL)
    assert not list(tmp_path.glob("*.tmp"))


def test_csv_columns_in_any_order_case_and_comments(tmp_path, poses):
    s, P = poses
    quats = [to_quaternion(x) for x in P]
    lines = ["# a comment", " QW, z ,y,x,S,qx,qy,qz", ""]
    for sk, x, q in zip(s, P, quats, strict=True):
        lines.append(",".join(repr(float(v)) for v in [q[3], x[11], x[10], x[9], sk, *q[:3]]))
    traj = read_csv(_write(tmp_path / "t.csv", "\n".join(lines)))
    np.testing.assert_allclose(traj.poses, P, atol=ROUNDTRIP_TOL)


def test_csv_normalizes_slightly_off_quaternions(tmp_path):
    path = _write(tmp_path / "t.csv", "s,x,y,z,qx,qy,qz,qw\n0,1,2,3,0,0,0,1.0004\n")
    R = read_csv(path).poses[0, :9].reshape(3, 3)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-15)


HEADER = "s,x,y,z,qx,qy,qz,qw\n"


@pytest.mark.parametrize(
    ("text", "error", "words"),
    [
        ("", TrajectoryError, ["empty"]),
        (HEADER, TrajectoryError, ["no data rows"]),
        ("s,x,y,z\n0,1,2,3\n", TrajectoryError, ["missing", "qx", "orientation"]),
        ("s,x,y,qx,qy,qz,qw\n0,0,0,0,0,0,1\n", TrajectoryError, ["missing", "z"]),
        ("s,x,y,z,qx,qy,qz,qw,speed\n0,0,0,0,0,0,0,1,2\n", TrajectoryError, ["unknown", "speed"]),
        ("s,x,y,z,qx,qy,qz,qw,r11\n0,0,0,0,0,0,0,1,1\n", TrajectoryError, ["not both"]),
        ("s,x,x,y,z,qx,qy,qz,qw\n", TrajectoryError, ["twice", "x"]),
        (HEADER + "0,0,0,0,0,0,0\n", TrajectoryError, ["line 2", "7 fields"]),
        (HEADER + "0,0,0,0,0,0,0,1\n1,0,abc,0,0,0,0,1\n", TrajectoryError, ["line 3", "y", "abc"]),
        (HEADER + "0,0,0,nan,0,0,0,1\n", TrajectoryError, ["line 2", "z", "not finite"]),
        (HEADER + "0,0,0,0,0,0,0,0.5\n", PoseError, ["line 2", "norm 0.5", "unit"]),
        (HEADER + "0,0,0,0,0,0,0,1\n0,0,0,0,0,0,0,1\n", TrajectoryError, ["line 3", "increase"]),
        (
            "s,x,y,z,"
            + ",".join(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))
            + "\n0,0,0,0,1,0,0,0,1,0,0,0,2\n",
            PoseError,
            ["line 2", "not a rotation"],
        ),
    ],
)
def test_csv_errors_name_the_problem(tmp_path, text, error, words):
    path = _write(tmp_path / "bad.csv", text)
    with pytest.raises(error) as info:
        read_csv(path)
    for word in words:
        assert word in str(info.value)


def test_missing_files_and_unknown_suffix(tmp_path):
    for reader in (read_csv, read_npz, read_trajectory):
        with pytest.raises(TrajectoryError, match="does not exist"):
            reader(tmp_path / "nope.csv")
    with pytest.raises(TrajectoryError, match="unknown kind"):
        read_trajectory(_write(tmp_path / "t.dat", "x"))


def test_npz_round_trip_and_errors(tmp_path, poses):
    s, P = poses
    np.savez(tmp_path / "t.npz", s=s, poses=P)
    traj = read_npz(tmp_path / "t.npz")
    np.testing.assert_allclose(traj.poses, P, atol=ROUNDTRIP_TOL)
    np.savez(tmp_path / "a.npz", s=s)
    with pytest.raises(TrajectoryError, match=r"missing array.*poses"):
        read_npz(tmp_path / "a.npz")
    np.savez(tmp_path / "b.npz", s=s, poses=P[:, :9])
    with pytest.raises(TrajectoryError, match=r"\(K, 12\)"):
        read_npz(tmp_path / "b.npz")
    bad = P.copy()
    bad[2, 10] = np.nan
    np.savez(tmp_path / "c.npz", s=s, poses=bad)
    with pytest.raises(TrajectoryError, match="row 2, column 10"):
        read_npz(tmp_path / "c.npz")
    bad = P.copy()
    bad[3, :9] *= 2
    np.savez(tmp_path / "d.npz", s=s, poses=bad)
    with pytest.raises(PoseError, match="row 3"):
        read_npz(tmp_path / "d.npz")
    np.savez(tmp_path / "e.npz", s=s[::-1], poses=P)
    with pytest.raises(TrajectoryError, match="increase"):
        read_npz(tmp_path / "e.npz")
    with pytest.raises(TrajectoryError, match="not a readable"):
        read_npz(_write(tmp_path / "f.npz", "garbage"))


def test_joint_spec_grammar():
    terms = parse_joint_spec("1:0.5sin, 3:-0.2cos2,2:1e-1ramp", nq=4)
    assert [(t.index, t.amplitude, t.shape, t.cycles) for t in terms] == [
        (0, 0.5, "sin", 1.0),
        (2, -0.2, "cos", 2.0),
        (1, 0.1, "ramp", 1.0),
    ]
    for bad, match in (
        ("0:0.5sin", "out of range"),
        ("5:1sin", "out of range"),
        ("1:0.5tri", "malformed"),
        ("1-0.5sin", "malformed"),
        ("", "malformed"),
    ):
        with pytest.raises(TrajectoryError, match=match):
            parse_joint_spec(bad, nq=4)


def test_generated_joint_motion_follows_the_nominal_model(nominal):
    q0 = home_configuration(nominal)
    traj = generate("joint:1:0.5sin,4:0.2cos", nominal, q0, duration=2.0, resolution=0.1)
    assert len(traj) == 21 and traj.s[-1] == pytest.approx(2.0)
    t = traj.s / 2.0
    np.testing.assert_allclose(traj.q[:, 0] - q0[0], 0.5 * np.sin(2 * np.pi * t), atol=1e-15)
    np.testing.assert_allclose(traj.q[:, 3] - q0[3], 0.1 * (1 - np.cos(2 * np.pi * t)), atol=1e-15)
    np.testing.assert_allclose(traj.poses, [nominal.pose12(q) for q in traj.q], atol=0)


def test_generated_line_and_circle(panda):
    q0 = home_configuration(panda)
    start = panda.pose12(q0)
    line = generate("line:0.1,0,-0.05", panda, q0, resolution=0.1)
    np.testing.assert_allclose(line.poses[0], start, atol=PATH_TOL)
    np.testing.assert_allclose(line.poses[-1, 9:] - start[9:], [0.1, 0, -0.05], atol=PATH_TOL)
    np.testing.assert_allclose(line.poses[:, :9], np.tile(start[:9], (len(line), 1)), atol=0)
    circle = generate("circle:0.05:yz:2", panda, q0, resolution=0.01)
    p = circle.poses[:, 9:]
    center = start[9:] - [0, 0.05, 0]
    np.testing.assert_allclose(np.linalg.norm(p - center, axis=1), 0.05, atol=PATH_TOL)
    np.testing.assert_allclose(p[:, 0], start[9], atol=PATH_TOL)  # stays in the yz plane
    np.testing.assert_allclose(p[0], p[-1], atol=PATH_TOL)
    np.testing.assert_allclose(p[25], p[75], atol=PATH_TOL)  # two turns


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("circle:0", "radius"),
        ("circle:0.1:ab", "plane"),
        ("circle:x", "numbers"),
        ("circle:0.1:xy:0", "turns"),
        ("line:0,1", "3"),
        ("line:a,b,c", "numbers"),
        ("spiral:1", "unknown"),
    ],
)
def test_generated_spec_errors(panda, spec, match):
    with pytest.raises(TrajectoryError, match=match):
        generate(spec, panda, home_configuration(panda))


def test_grid_and_spec_detection():
    np.testing.assert_allclose(grid(1.0, 0.25), [0, 0.25, 0.5, 0.75, 1.0])
    for d, r in ((0.0, 0.1), (1.0, -1.0), (float("nan"), 0.1), (0.1, 1.0), (1e9, 1e-9)):
        with pytest.raises(TrajectoryError):
            grid(d, r)
    assert is_generated("joint:1:0.5sin") and is_generated("Circle:0.1")
    assert not is_generated("path/to/file.csv") and not is_generated("joint")


def test_load_dispatches(tmp_path, panda, nominal, poses):
    q0 = home_configuration(panda)
    assert load("line:0,0,0.01", panda, q0, resolution=0.5).source == "line:0,0,0.01"
    s, P = poses  # poses of the paper arm: load them for it (panda cannot reach 14 m)
    write_csv(tmp_path / "t.csv", s, P)
    assert len(load(str(tmp_path / "t.csv"), nominal, nominal.neutral())) == len(s)


@pytest.mark.parametrize("name", ["paper", *EXAMPLE_ARMS])
def test_home_configuration_is_a_sensible_start_on_every_arm(name):
    """Issue 16: ur5's generated circle started with the tool 0.27 m below its base (and
    talos_arm's 0.14 rad from a wrist limit, which clamped the circle)."""
    robot = load_robot(name)
    q = home_configuration(robot)
    span = np.where(np.isfinite(robot.upper - robot.lower), robot.upper - robot.lower, np.inf)
    room = np.minimum(q - robot.lower, robot.upper - q)
    assert np.all(room >= 0.25 * span - 1e-12)  # the middle half of every joint's range
    assert dexterity(robot, q) > 0.05
    assert dexterity(robot, q) > dexterity(robot, robot.neutral())
    base = robot.joint_positions(robot.neutral())[0]
    for spec in ("circle:0.05:yz", "line:0,0.05,0"):
        start = generate(spec, robot, q, resolution=0.1).poses[0, 9:]
        np.testing.assert_allclose(start, robot.pose12(q)[9:], atol=PATH_TOL)
        assert start[2] > base[2], f"{spec} starts {base[2] - start[2]:.3f} m below the base"


# ------------------------------------------------------------------ issue 16: more formats
def _pose_rows(k=3):
    rng = np.random.default_rng(16)
    from fpik_pin.pose import from_quaternion

    quats = rng.normal(size=(k, 4))
    quats /= np.linalg.norm(quats, axis=1)[:, None]
    return np.array([from_quaternion(rng.normal(size=3), q) for q in quats]), quats


@pytest.mark.parametrize("name", ["t", "time", "Time"])
def test_csv_time_column_aliases(tmp_path, name):
    poses, _ = _pose_rows()
    path = tmp_path / "a.csv"
    write_csv(path, np.array([0.0, 0.1, 0.2]), poses)
    text = path.read_text().replace("s,x", f"{name},x", 1)
    path.write_text(text)
    traj = read_trajectory(path)
    np.testing.assert_allclose(traj.s, [0.0, 0.1, 0.2])
    np.testing.assert_allclose(traj.poses, poses, atol=1e-12)


def test_csv_s_and_time_together_is_a_duplicate(tmp_path):
    path = tmp_path / "a.csv"
    path.write_text("s,time,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,0,1\n")
    with pytest.raises(fp.TrajectoryError, match="appears twice"):
        read_trajectory(path)


@pytest.mark.parametrize("quaternion", [True, False])
def test_headerless_csv_in_the_documented_order(tmp_path, quaternion):
    poses, _ = _pose_rows()
    path = tmp_path / "a.csv"
    write_csv(path, np.array([0.0, 0.1, 0.2]), poses, quaternion=quaternion)
    path.write_text("# exported without a header\n" + path.read_text().split("\n", 1)[1])
    traj = read_trajectory(path)
    np.testing.assert_allclose(traj.poses, poses, atol=1e-12)
    bad = tmp_path / "b.csv"
    bad.write_text("0,1,2,3,4\n")
    with pytest.raises(fp.TrajectoryError, match="without a header needs 8 fields"):
        read_trajectory(bad)


def test_tum_files(tmp_path):
    poses, quats = _pose_rows()
    lines = ["# timestamp tx ty tz qx qy qz qw", ""]
    for k, (x, q) in enumerate(zip(poses, quats, strict=True)):
        lines.append(" ".join(f"{v:.17g}" for v in (1.5 + k * 0.01, *x[9:], *q)) + "  # ok")
    for suffix in (".tum", ".txt"):
        path = tmp_path / f"mocap{suffix}"
        path.write_text("\n".join(lines) + "\n")
        traj = read_trajectory(path)
        np.testing.assert_allclose(traj.s, [1.5, 1.51, 1.52])
        np.testing.assert_allclose(traj.poses, poses, atol=1e-12)
    bad = tmp_path / "bad.tum"
    bad.write_text("0 1 2 3\n")
    with pytest.raises(fp.TrajectoryError, match="timestamp tx ty tz qx qy qz qw"):
        read_trajectory(bad)
    bad.write_text("0 1 2 3 0 0 0 2\n")
    with pytest.raises(fp.PoseError, match="unit quaternion"):
        read_trajectory(bad)
    bad.write_text("0 1 2 3 0 0 0 1\n0 1 2 3 0 0 0 1\n")
    with pytest.raises(fp.TrajectoryError, match="increase strictly"):
        read_trajectory(bad)


@pytest.mark.parametrize("spec", ["line:100,0,0", "circle:50:yz", "line:1e200,0,0"])
def test_a_generated_path_far_out_of_reach_is_refused_as_a_file_is(spec):
    # Millimetres for metres in a spec, as in a file; before, the run diverged (|q| > 1e4)
    # or missed by metres, with a hint about smaller steps.
    panda = load_robot("panda")
    with pytest.raises(TrajectoryError, match="m from the first joint of panda"):
        load(spec, panda, home_configuration(panda), duration=0.01)
    assert len(load("line:0.5,0,0", panda, home_configuration(panda), duration=0.01)) == 11
