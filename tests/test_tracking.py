"""The tracking driver, results on disk, point IK."""

from __future__ import annotations

import re

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.solvers.base import Solver, StepResult
from tests.helpers import Q0, Sensor, scenario1_targets

SMALL = fp.Schedule(first=5, first_points=2, rest=3)


class ExplodingSolver(Solver):
    """Doubles its distance from q0 each step, then returns NaN."""

    name = "exploding"

    def __init__(self, nan_after=None):
        super().__init__()
        self.nan_after = nan_after
        self.calls = 0

    def step(self, robot, q, measured, target):
        self.calls += 1
        if self.nan_after is not None and self.calls > self.nan_after:
            return StepResult(np.full_like(q, np.nan))
        return StepResult(q + 10.0 * (1 + np.abs(q)))


def test_paper_schedule_is_60_then_10():
    assert [fp.PAPER_SCHEDULE(k) for k in (0, 9, 10, 500)] == [60, 60, 10, 10]


def test_bad_schedule_is_rejected():
    with pytest.raises(fp.ParameterError, match="schedule rest"):
        fp.Schedule(rest=0)


def test_result_fields_and_counts(nominal, exact):
    targets = scenario1_targets(nominal, 12)
    r = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.PseudoinverseSolver(), SMALL)
    assert r.q.shape == (12, 8) and r.measured.shape == (12, 12)
    assert r.iterations.tolist() == [5, 5] + [3] * 10
    assert r.measurements == 1 + r.iterations.sum()
    assert len(r.diagnostics["step_norm"]) == r.iterations.sum()
    assert r.diagnostics["grid_index"][-1] == 11
    np.testing.assert_allclose(r.s, np.arange(12) * 1e-3)
    assert r.robot["frame"] == "tool" and r.solver == "pinv"
    # The measured pose at each grid point is the exact arm's pose at q.
    np.testing.assert_allclose(r.measured[-1], exact.pose12(r.q[-1]), atol=1e-12)
    assert r.joint_steps.shape == (12,)


@pytest.mark.parametrize("lane", ["compiled", "generic"])
def test_a_result_owns_its_arrays_the_callers_can_change(nominal, exact, lane):
    """A caller that refills its targets or grid for the next run changes no earlier result."""
    targets, s = scenario1_targets(nominal, 6), np.linspace(0.0, 5e-3, 6)
    plant = fp.ModelPlant(exact) if lane == "compiled" else Sensor(exact)
    r = fp.track(nominal, plant, targets, Q0, fp.FPISolver(), SMALL, s=s)
    kept = r.targets.copy(), r.s.copy()
    targets[:] = 0.0
    s[:] = -1.0
    np.testing.assert_array_equal(r.targets, kept[0])
    np.testing.assert_array_equal(r.s, kept[1])


def test_divergence_stops_cleanly_without_nan(nominal, exact):
    targets = scenario1_targets(nominal, 10)
    # Growth past DIVERGED_Q needs the paper's unclamped driver (clamping holds q in range).
    r = fp.track(
        nominal, fp.ModelPlant(exact), targets, Q0, ExplodingSolver(), SMALL, joint_limits="ignore"
    )
    assert r.status.startswith("diverged")
    assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.measured))
    r = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, ExplodingSolver(nan_after=0), SMALL)
    assert r.status.startswith("non-finite step at grid point 0")
    assert r.q.shape == (0, 8)


def test_save_load_round_trip(nominal, exact, tmp_path):
    r = fp.track(
        nominal, fp.ModelPlant(exact), scenario1_targets(nominal, 6), Q0, fp.FPISolver(), SMALL
    )
    path = r.save(tmp_path / "run.npz")
    back = fp.TrackResult.load(path)
    for name in ("q", "targets", "measured", "position_error", "orientation_error", "iterations"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name))
    for key, value in r.diagnostics.items():
        np.testing.assert_array_equal(back.diagnostics[key], value)
    assert back.solver_params == r.solver_params
    assert back.schedule == SMALL.to_dict()
    assert not list(tmp_path.glob("*.tmp"))


def test_loading_bad_files_raises_result_file_error(tmp_path):
    with pytest.raises(fp.ResultFileError, match="does not exist"):
        fp.TrackResult.load(tmp_path / "none.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(fp.ResultFileError, match="unreadable or truncated"):
        fp.TrackResult.load(junk)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(fp.ResultFileError, match="missing"):
        fp.TrackResult.load(other)


def test_truncated_result_file(nominal, exact, tmp_path):
    r = fp.track(
        nominal,
        fp.ModelPlant(exact),
        scenario1_targets(nominal, 4),
        Q0,
        fp.PseudoinverseSolver(),
        SMALL,
    )
    path = r.save(tmp_path / "run.npz")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(fp.ResultFileError):
        fp.TrackResult.load(path)


@pytest.mark.parametrize(
    ("targets", "match"),
    [
        (np.zeros((0, 12)), "empty"),
        (np.zeros((3, 11)), r"\(K, 12\)"),
        (np.full((2, 12), np.nan), "non-finite"),
        (np.tile(np.r_[2 * np.eye(3).ravel(), 0, 0, 0], (2, 1)), "not a rotation"),
    ],
)
def test_bad_targets_are_rejected_first(nominal, exact, targets, match):
    with pytest.raises(fp.PoseError, match=match):
        fp.track(nominal, fp.ModelPlant(exact), targets, Q0)


def test_plant_of_another_size_is_rejected(nominal):
    panda = fp.ModelPlant(fp.Robot.from_example_robot_data("panda"))
    with pytest.raises(fp.ConfigurationError, match="nq = 7"):
        fp.track(nominal, panda, scenario1_targets(nominal, 2), Q0)


class DroppingPlant:
    def __init__(self, robot, every):
        self.robot, self.nq, self.every, self.calls = robot, robot.nq, every, 0

    def measure(self, q):
        self.calls += 1
        if self.calls % self.every == 0:
            raise fp.MeasurementError("lost")
        if self.calls % self.every == 1 and self.calls > 1:
            return np.full(12, np.nan)
        return self.robot.pose12(q)


def test_lost_and_nan_measurements_are_counted_and_survived(nominal, exact):
    plant = DroppingPlant(exact, every=7)
    r = fp.track(
        nominal, plant, scenario1_targets(nominal, 30), Q0, fp.PseudoinverseSolver(), SMALL
    )
    assert r.ok and r.dropped > 0
    assert np.all(np.isfinite(r.q))
    assert r.position_error[-1] < 1e-3


def test_point_ik_converges_on_the_exact_model(exact, rng):
    target = exact.pose12(Q0 + 0.1)
    res = fp.solve(exact, fp.ModelPlant(exact), target, Q0)
    assert res.converged and res.position_error < 1e-6 and res.orientation_error < 1e-6
    assert res.measurements == res.iterations + 1
    already = fp.solve(exact, fp.ModelPlant(exact), exact.pose12(Q0), Q0)
    assert already.converged and already.iterations == 0


def test_point_ik_reports_max_iter(nominal, exact):
    from fpik_pin.solvers.fpi import AbstractRadiusWarning

    # A target 0.5 rad per joint away: J̆ᵀ F x is longer than the paper's R_a = 100 here.
    with pytest.warns(AbstractRadiusWarning, match="longer than R_a = 100"):
        res = fp.solve(
            nominal, fp.ModelPlant(exact), exact.pose12(Q0 + 0.5), Q0, fp.FPISolver(), max_iter=3
        )
    assert res.status == "max_iter" and res.iterations == 3


def test_summary_reports_joint_travel(nominal, exact):
    from fpik_pin.metrics import summary

    targets = scenario1_targets(nominal, 12)
    r = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.PseudoinverseSolver(), SMALL)
    m = summary(r)
    assert m["joint_travel"] == pytest.approx(np.abs(r.q - Q0).max())
    assert m["measurements"] == r.measurements


class FaultyPlant:
    """Good readings for ``good`` calls, then a fault (an exception or a wrong shape)."""

    def __init__(self, robot, good, fault):
        self.robot, self.nq, self.good, self.fault, self.calls = robot, robot.nq, good, fault, 0

    def measure(self, q):
        self.calls += 1
        if self.calls <= self.good:
            return self.robot.pose12(q)
        if self.fault == "crash":
            raise RuntimeError("USB tracker unplugged")
        return self.robot.pose12(q)[:9]


@pytest.mark.parametrize(
    ("fault", "cause"),
    [("crash", "RuntimeError: USB tracker unplugged"), ("shape", r"shape \(9,\)")],
)
def test_a_plant_fault_mid_run_keeps_the_tracked_points(nominal, exact, fault, cause):
    plant = FaultyPlant(exact, good=1 + 2 * 5 + 3 * 3, fault=fault)  # through grid point 4
    r = fp.track(
        nominal, plant, scenario1_targets(nominal, 12), Q0, fp.PseudoinverseSolver(), SMALL
    )
    assert r.status.startswith("plant fault at grid point 5")
    assert re.search(cause, r.status)
    assert len(r.q) == 5 and np.all(np.isfinite(r.q))
    with pytest.raises(fp.MeasurementError, match="USB tracker"):
        fp.track(nominal, FaultyPlant(exact, 0, "crash"), scenario1_targets(nominal, 3), Q0)


def test_a_reading_that_is_not_a_rotation_is_dropped(nominal, exact):
    class Skewed:
        nq, calls = 8, 0

        def measure(self, q):
            self.calls += 1
            x = exact.pose12(q)
            if self.calls % 5 == 0:
                x[:9] *= 2.0  # scaled "rotation"
            return x

    r = fp.track(
        nominal, Skewed(), scenario1_targets(nominal, 10), Q0, fp.PseudoinverseSolver(), SMALL
    )
    assert r.ok and r.dropped == (r.measurements // 5)


def test_the_scalar_rotation_check_is_the_matrix_rule(rng):
    from fpik_pin.tracking.sensor import MEASURED_ROTATION_TOL, is_rotation

    seen = set()
    for _ in range(200):
        R = fp.pose.small_rotation(rng, 2.0)
        R = R * rng.choice([1.0, -1.0]) + rng.normal(0, 0.3 * MEASURED_ROTATION_TOL, (3, 3))
        expected = bool(
            np.abs(R.T @ R - np.eye(3)).max() <= MEASURED_ROTATION_TOL and np.linalg.det(R) > 0
        )
        assert is_rotation(R.reshape(9).tolist()) == expected
        seen.add((expected, np.linalg.det(R) > 0))
    assert len(seen) == 3  # accepted, too skewed, reflected


def test_results_carry_package_versions(nominal, exact):
    r = fp.track(
        nominal,
        fp.ModelPlant(exact),
        scenario1_targets(nominal, 3),
        Q0,
        fp.PseudoinverseSolver(),
        SMALL,
    )
    assert r.meta["versions"]["pin"] == fp.tracking.package_versions()["pin"]
    assert "fpik_pin" in r.meta["versions"]


def test_clean_runs_have_no_warnings_a_noisy_textbook_broyden_has(nominal, exact):
    from fpik_pin.experiments.scenarios import SCENARIOS

    _, qs, targets = SCENARIOS["S1"].trajectory(nominal)
    targets = targets[:300]
    clean = fp.track(nominal, fp.ModelPlant(exact), targets, qs[0], fp.PseudoinverseSolver())
    assert clean.warnings == []
    plant = fp.ModelPlant(exact, 1e-3, 0.0, rng=np.random.default_rng(1))
    noisy = fp.track(nominal, plant, targets, qs[0], fp.BroydenSolver())
    assert noisy.ok  # it finishes ...
    assert any("position error grew" in w for w in noisy.warnings)  # ... but not silently
    assert any("away from q0" in w for w in noisy.warnings)


def test_warnings_survive_save_and_load(tmp_path):
    r = fp.TrackResult.load(
        fp.TrackResult(
            s=np.zeros(1), targets=np.zeros((1, 12)), q=np.zeros((1, 2)), measured=np.zeros((1, 12)),
            position_error=np.zeros(1), orientation_error=np.zeros(1),
            orientation_error_frobenius=np.zeros(1), iterations=np.ones(1, int), diagnostics={},
            q0=np.zeros(2), measurements=2, dropped=0, status="ok", solver="x", solver_params={},
            robot={}, warnings=["something"],
        ).save(tmp_path / "w.npz")
    )  # fmt: skip
    assert r.warnings == ["something"]


# ------------------------------------------------------------------------ joint limits
#: A few iterations per grid point, enough for the FPI to reach joint 4's limit.
LIMIT_SCHEDULE = fp.Schedule(first=20, first_points=2, rest=5)
#: Two implementations of the clamped FPI run (rounding-level differences, amplified by N).
LIMIT_RUN_TOL = 1e-10


@pytest.fixture(scope="module")
def limited_case():
    """A 6-DoF panda (joint 7 locked) asked to follow joint 4 past its upper limit."""
    arm = fp.Robot.from_example_robot_data("panda").with_locked_joints({"panda_joint7": 0.0})
    # Off the symmetric middle configuration, where N's direction hangs on rounding.
    q0 = arm.middle_configuration() + np.array([0.03, -0.02, 0.05, 0.01, -0.04, 0.02])
    goal = q0.copy()
    goal[3] = arm.upper[3] + 0.3
    targets = np.array([arm.pose12(q0 + t * (goal - q0)) for t in np.linspace(0, 1, 30)])
    return arm, q0, targets


def _within(arm, q):
    return bool(np.all(q >= arm.lower) and np.all(q <= arm.upper))


@pytest.mark.parametrize("name", ["fpi", "broyden"])
def test_clamped_runs_stay_within_the_joint_limits(limited_case, name):
    """The fused loop (fpi) and the generic loop (broyden): both follow joint 4 past its limit
    when free (pinv, dls and a slow JT take another IK branch or lag here)."""
    arm, q0, targets = limited_case

    def make():
        return fp.FPISolver(lambda_a=0.1) if name == "fpi" else fp.make_solver(name)

    free = fp.track(
        arm, fp.ModelPlant(arm), targets, q0, make(), LIMIT_SCHEDULE, joint_limits="ignore"
    )
    clamped = fp.track(arm, fp.ModelPlant(arm), targets, q0, make(), LIMIT_SCHEDULE)  # default
    assert not _within(arm, free.q)  # the paper's driver follows the targets past the limit
    assert _within(arm, clamped.q) and clamped.ok
    assert np.isclose(clamped.q[:, 3].max(), arm.upper[3], rtol=0, atol=1e-9)  # held there
    assert free.meta["joint_limits"] == "ignore" and clamped.meta["joint_limits"] == "clamp"
    assert any("panda_joint4 left its limits" in w for w in free.warnings)
    assert not any("left its limits" in w for w in clamped.warnings)


def test_clamped_compiled_lane_matches_the_generic_lane(limited_case):
    arm, q0, targets = limited_case

    def run(plant):
        solver = fp.FPISolver(lambda_a=0.1)
        return fp.track(arm, plant, targets, q0, solver, LIMIT_SCHEDULE, joint_limits="clamp")

    compiled, generic = run(fp.ModelPlant(arm)), run(Sensor(arm))
    assert np.isclose(compiled.q[:, 3].max(), arm.upper[3], atol=1e-9)  # the clamp was active
    assert generic.status == compiled.status and generic.measurements == compiled.measurements
    # N's angle amplifies rounding ~10x here (q0 one ulp away moves q by ~5e-13).
    np.testing.assert_allclose(generic.q, compiled.q, rtol=0, atol=LIMIT_RUN_TOL)
    for key in ("abstract_angle", "step_norm"):
        np.testing.assert_allclose(
            generic.diagnostics[key], compiled.diagnostics[key], rtol=0, atol=LIMIT_RUN_TOL
        )


def test_clamped_point_ik_and_a_bad_mode(limited_case):
    arm, q0, targets = limited_case
    res = fp.solve(arm, fp.ModelPlant(arm), targets[-1], q0, joint_limits="clamp", max_iter=50)
    assert _within(arm, res.q)
    with pytest.raises(fp.ParameterError, match="ignore, clamp"):
        fp.track(arm, fp.ModelPlant(arm), targets, q0, joint_limits="limit")
    with pytest.raises(fp.ParameterError, match="ignore, clamp"):
        fp.solve(arm, fp.ModelPlant(arm), targets[-1], q0, joint_limits="soft")


def test_clamping_leaves_a_joint_without_a_range_free_and_says_so():
    import io

    import yourdfpy

    from tests.helpers import chain_urdf

    xml = chain_urdf([("revolute", [0, 0, 0.3], [0, 0, 1]), ("revolute", [0.3, 0, 0], [0, 1, 0])],
                     tool=[0.2, 0, 0])  # fmt: skip
    urdf = yourdfpy.URDF.load(io.StringIO(xml), build_scene_graph=False, load_meshes=False)
    urdf.robot.joints[0].limit.lower = urdf.robot.joints[0].limit.upper = None
    arm = fp.Robot.from_urdf_string(urdf.write_xml_string().decode())
    assert arm.rangeless_joints == ["j1"]  # Pinocchio reads the missing range as [0, 0]
    q0 = np.array([0.3, 0.2])
    targets = np.array([arm.pose12(q0)])
    result = fp.track(arm, fp.ModelPlant(arm), targets, q0, fp.PseudoinverseSolver(), SMALL)
    assert result.q[-1, 0] == pytest.approx(0.3, abs=1e-6)  # not frozen at the [0, 0] "range"
    assert any("j1 have no range in the URDF" in w for w in result.warnings)
    assert not any("left its limits" in w for w in result.warnings)  # no range, no limit
    ignored = fp.track(arm, fp.ModelPlant(arm), targets, q0, None, SMALL, joint_limits="ignore")
    assert not any("no range" in w for w in ignored.warnings)


def test_a_q0_outside_the_limits_is_named_in_the_results_warnings():
    arm = fp.Robot.from_example_robot_data("panda")
    inside = arm.middle_configuration()
    q0 = inside.copy()
    q0[3] = arm.upper[3] + 0.3  # beyond panda_joint4's upper limit
    targets = np.array([arm.pose12(inside)])
    run = fp.track(arm, fp.ModelPlant(arm), targets, q0, fp.PseudoinverseSolver(), SMALL)
    said = [w for w in run.warnings if w.startswith("q0 is outside the joint limits")]
    assert len(said) == 1 and "panda_joint4" in said[0] and "clamped" in said[0]
    assert np.all(run.q <= arm.upper) and np.all(run.q >= arm.lower)  # the clamp held
    free = fp.track(arm, fp.ModelPlant(arm), targets, q0, None, SMALL, joint_limits="ignore")
    assert not any(w.startswith("q0 is outside") for w in free.warnings)
    within = fp.track(arm, fp.ModelPlant(arm), targets, inside, None, SMALL)
    assert not any(w.startswith("q0 is outside") for w in within.warnings)
