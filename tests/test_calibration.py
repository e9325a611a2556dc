"""Calibration: exact recovery, base parameters, Jacobians, URDF output, bad inputs."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import fpik_pin as fp
from fpik_pin.calibration import (
    CalibrationResult,
    CalibrationWarning,
    calibrate,
    calibrate_results,
    excitation_poses,
)
from fpik_pin.calibration.identification import (
    Samples,
    regressor,
    residuals,
    residuals_and_jacobian,
)
from fpik_pin.calibration.parameters import Parameterization
from fpik_pin.perturb import perturbed_twin
from fpik_pin.plant import ModelPlant
from fpik_pin.robot import chain_placements, corrected_robot
from tests.helpers import FK_TOL, chain_urdf, quiet_calibrate

#: Noise-free identification: model error at unseen q [m] and [rad] (the issue's goal 1).
RECOVERY_TOL = 1e-12
#: Relative agreement of an analytic Jacobian with central differences (weights ~1e4).
FD_REL_TOL = 1e-7
#: Test poses for the model error (the benchmark uses 1000).
TEST_POSES = 200


@pytest.fixture(scope="module")
def panda() -> fp.Robot:
    return fp.Robot.from_example_robot_data("panda")


@pytest.fixture(scope="module")
def ur5() -> fp.Robot:
    return fp.Robot.from_example_robot_data("ur5")


def _measure(exact: fp.Robot, q: np.ndarray) -> np.ndarray:
    return np.array([exact.pose12(qk) for qk in q])


def _test_q(robot, seed=99):
    rng = np.random.default_rng(seed)
    return np.array([robot.random_configuration(rng) for _ in range(TEST_POSES)])


# ------------------------------------------------------------------ Jacobians and kinematics
@pytest.mark.parametrize("measure", ["pose", "position"])
def test_residual_jacobian_matches_finite_differences(nominal, rng, measure):
    param = Parameterization(nominal, ("placements", "offsets", "tool", "base"))
    q = np.array([nominal.random_configuration(rng) for _ in range(6)])
    X = _measure(fp.paper_arm("exact"), q)
    data = Samples(q, X[:, :9].reshape(-1, 3, 3), X[:, 9:], measure, 1e-3, 2e-3)
    x = rng.normal(scale=0.05, size=len(param))  # away from zero: Jexp6 and Jlog3 matter
    _, J = residuals_and_jacobian(param, x, data)
    h = 1e-6
    fd = np.empty_like(J)
    for j in range(len(param)):
        e = np.zeros(len(param))
        e[j] = h
        fd[:, :, j] = (residuals(param, x + e, data) - residuals(param, x - e, data)) / (2 * h)
    assert np.abs(J - fd).max() <= FD_REL_TOL * np.abs(J).max()


def test_regressor_matches_finite_differences_of_the_prediction(panda, rng):
    param = Parameterization(panda, ("placements", "offsets", "tool", "base"))
    q = np.array([panda.random_configuration(rng) for _ in range(5)])
    data = Samples(q, np.tile(np.eye(3), (5, 1, 1)), np.zeros((5, 3)), "pose", 1e-3, 2e-3)
    x = rng.normal(scale=0.05, size=len(param))
    J = regressor(param, x, data)
    h = 1e-6
    fd = np.empty_like(J)
    for j in range(len(param)):
        e = np.zeros(len(param))
        e[j] = h
        Rp, pp = param.predict(x + e, q)
        Rm, pm = param.predict(x - e, q)
        fd[:, :3, j] = (pp - pm) / (2 * h) / 1e-3
        turn = [pin.log3(a @ b.T) for a, b in zip(Rp, Rm, strict=True)]
        fd[:, 3:, j] = np.array(turn) / (2 * h) / 2e-3
    assert np.abs(J - fd).max() <= FD_REL_TOL * np.abs(J).max()


def test_chain_placements_match_pinocchio(panda, rng):
    joints = rng.normal(scale=0.02, size=(panda.nq, 6))
    tool = rng.normal(scale=0.02, size=6)
    robot = corrected_robot(panda, joints, tool)
    q = np.array([panda.random_configuration(rng) for _ in range(20)])
    _, T = chain_placements(panda, q, joints, tool)
    for qk, Tk in zip(q, T, strict=True):
        assert np.abs(robot.placement(qk).homogeneous - Tk).max() <= FK_TOL


def test_chain_placements_handle_continuous_and_prismatic_joints(rng):
    xml = chain_urdf(
        [
            ("continuous", [0, 0, 0.1], [0, 0, 1]),
            ("prismatic", [0.2, 0, 0], [0.3, 1, 0]),
            ("revolute", [0, 0.3, 0], [1, 1, 0]),
        ],
        tool=[0.1, 0, 0.05],
    )
    robot = fp.Robot.from_urdf_string(xml, frame="tool")
    joints = rng.normal(scale=0.05, size=(3, 6))
    corrected = corrected_robot(robot, joints)
    q = np.array([[1.0, 0.3, -0.4], [-2.5, -0.1, 1.2]])
    _, T = chain_placements(robot, q, joints)
    for qk, Tk in zip(q, T, strict=True):
        assert np.abs(corrected.placement(qk).homogeneous - Tk).max() <= FK_TOL


# ------------------------------------------------------------------ exact recovery
def _twin(robot, seed=3, **kw):
    return perturbed_twin(robot, np.random.default_rng(seed), **kw)[0]


@pytest.mark.parametrize("arm", ["paper", "panda", "ur5"])
def test_noise_free_data_recover_the_exact_arm(arm, request):
    if arm == "paper":
        nominal, exact = fp.paper_arm("nominal"), fp.paper_arm("exact")
    else:
        nominal = request.getfixturevalue(arm)
        exact = _twin(nominal)
    q = excitation_poses(nominal, 20, rng=np.random.default_rng(1))
    result = calibrate(nominal, q, _measure(exact, q))
    assert result.identifiable and result.converged
    assert result.structural_rank == 4 * nominal.nq + 6
    err = result.error_against(exact, _test_q(nominal))
    assert err["position_max"] <= RECOVERY_TOL
    assert err["orientation_max"] <= RECOVERY_TOL
    assert result.after.position.max() <= RECOVERY_TOL < result.before.position.max()


@pytest.mark.parametrize("arm", ["paper", "panda"])
def test_position_only_data_recover_every_position(arm, request):
    if arm == "paper":
        nominal, exact = fp.paper_arm("nominal"), fp.paper_arm("exact")
    else:
        nominal = request.getfixturevalue(arm)
        exact = _twin(nominal)
    q = excitation_poses(nominal, 20, rng=np.random.default_rng(2))
    result = calibrate(nominal, q, _measure(exact, q)[:, 9:])
    assert result.measure == "position"
    assert result.structural_rank == 4 * nominal.nq + 3
    err = result.error_against(exact, _test_q(nominal))
    assert err["position_max"] <= RECOVERY_TOL
    no_effect = {p.name for p in result.parameters if p.reason == "no effect"}
    assert {"tool.rx", "tool.ry", "tool.rz"} & no_effect  # the tool's turn is not seen


def test_every_unidentified_parameter_is_named_with_a_reason(panda):
    exact = _twin(panda)
    q = excitation_poses(panda, 20, rng=np.random.default_rng(4))
    result = calibrate(panda, q, _measure(exact, q))
    missing = [p for p in result.parameters if not p.identified]
    assert len(missing) == result.n_parameters - (4 * panda.nq + 6) == 2 * panda.nq
    for p in missing:
        assert p.value == 0.0 and np.isnan(p.std)
        assert p.reason == "redundant" and p.redundant_with
        assert all(name in result_names(result, identified=True) for name in p.redundant_with)
    text = result.table()
    assert all(p.name in text for p in result.parameters)


def result_names(result, identified):
    return {p.name for p in result.parameters if p.identified == identified}


def test_joint_offsets_alone_are_recovered_from_an_offset_only_twin(panda):
    exact = _twin(panda, axis_deg=0, offset_mm=0, length_pct=0, tool_mm=0, zero_deg=3.0)
    q = excitation_poses(panda, 10, rng=np.random.default_rng(5))
    result = calibrate(panda, q, _measure(exact, q), params="offsets")
    assert result.n_parameters == panda.nq
    err = result.error_against(exact, _test_q(panda))
    assert err["position_max"] <= RECOVERY_TOL and err["orientation_max"] <= RECOVERY_TOL


def test_base_registration_with_the_tool_recovers_a_sensor_frame(ur5, rng):
    exact = _twin(ur5, seed=8)
    sensor = pin.SE3(pin.exp3(np.array([0.3, -0.2, 1.0])), np.array([1.5, -0.7, 0.4]))
    q = excitation_poses(ur5, 20, rng=np.random.default_rng(6))
    seen = []
    for x in _measure(exact, q):
        M = sensor * pin.SE3(x[:9].reshape(3, 3), x[9:])
        seen.append(np.concatenate((M.rotation.reshape(9), M.translation)))
    result = calibrate(ur5, q, np.array(seen), params="placements,tool,base")
    assert result.structural_rank == 4 * ur5.nq + 6
    assert all(p.identified for p in result.parameters if p.group == "base")
    assert not any(p.identified for p in result.parameters if p.name.startswith(ur5.joint_names[0]))
    qt = _test_q(ur5)
    predicted = result.predict(qt)
    truth = []
    for x in _measure(exact, qt):
        M = sensor * pin.SE3(x[:9].reshape(3, 3), x[9:])
        truth.append(M.translation)
    assert np.abs(predicted[:, 9:] - np.array(truth)).max() <= RECOVERY_TOL


# ------------------------------------------------------------------ URDF and files
def test_urdf_loads_back_to_the_identified_model(panda):
    exact = _twin(panda, seed=11)
    q = excitation_poses(panda, 20, rng=np.random.default_rng(7))
    result = calibrate(panda, q, _measure(exact, q))
    identified = corrected_robot(panda, result.joint_corrections, result.tool_correction)
    reloaded = fp.Robot.from_urdf_string(result.urdf(), frame=panda.frame)
    for qk in _test_q(panda)[:50]:
        assert np.abs(reloaded.pose12(qk) - identified.pose12(qk)).max() <= RECOVERY_TOL
    text = result.urdf()
    assert "<calibration" not in text
    nominal_text = panda.urdf_xml
    for tag in ("<mesh", "<limit", "<mimic", "<inertial"):
        assert text.count(tag) == nominal_text.count(tag) > 0
    assert text.count("<joint") == nominal_text.count("<joint")


def test_result_round_trips_through_its_file(tmp_path, ur5):
    exact = _twin(ur5)
    q = excitation_poses(ur5, 30, rng=np.random.default_rng(8))
    plant = ModelPlant(exact, 1e-4, 1e-4, rng=np.random.default_rng(9))
    X = np.array([plant.measure(qk) for qk in q])
    result = quiet_calibrate(ur5, q, X, holdout=0.2)
    path = result.save(tmp_path / "cal.json")
    loaded = CalibrationResult.load(path)
    assert loaded.to_dict() == result.to_dict()
    assert np.array_equal(loaded.joint_corrections, result.joint_corrections)
    assert [p.name for p in loaded.parameters] == [p.name for p in result.parameters]
    assert loaded.urdf() == result.urdf()


def test_holdout_validates_on_unseen_samples(ur5):
    exact = _twin(ur5)
    q = excitation_poses(ur5, 60, rng=np.random.default_rng(10))
    plant = ModelPlant(exact, 1e-4, 1e-4, rng=np.random.default_rng(11))
    X = np.array([plant.measure(qk) for qk in q])
    result = quiet_calibrate(ur5, q, X, holdout=0.25, rng=np.random.default_rng(1))
    assert len(result.holdout_index) == 15 and len(result.train_index) == 45
    assert not set(result.holdout_index) & set(result.train_index)
    before, after = result.holdout_before.summary(), result.holdout_after.summary()
    assert after["position_rms"] < 5e-4 < before["position_rms"]


def test_a_corrupted_sample_is_flagged_as_an_outlier(ur5):
    exact = _twin(ur5)
    q = excitation_poses(ur5, 50, rng=np.random.default_rng(12))
    plant = ModelPlant(exact, 1e-4, 1e-4, rng=np.random.default_rng(13))
    X = np.array([plant.measure(qk) for qk in q])
    X[17, 9:] += 0.01  # a 1 cm glitch, 100 sigma
    with pytest.warns(CalibrationWarning, match="outlier"):
        result = calibrate(ur5, q, X)
    assert result.outliers[17] and result.outliers.sum() <= 2


def test_a_base_registration_is_part_of_the_error_against_the_exact_arm(ur5):
    # Data in the exact arm's own frame with the base group asked for: the registration takes
    # the first joint's placement (by design), so the URDF alone is off by it; what the
    # calibration predicts, registration included, is the exact arm (before: 3 cm off).
    exact = _twin(ur5, seed=8)
    q = excitation_poses(ur5, 20, rng=np.random.default_rng(6))
    result = calibrate(ur5, q, _measure(exact, q), params="placements,tool,base")
    err = result.error_against(exact, _test_q(ur5))
    assert err["position_max"] <= RECOVERY_TOL and err["orientation_max"] <= RECOVERY_TOL


def test_prismatic_joints_keep_two_base_parameters_and_are_recovered(rng):
    # A prismatic joint's three translations and its turn about the axis commute with its
    # motion: 2 base parameters (the axis direction) against a revolute joint's 4.
    xml = chain_urdf(
        [
            ("revolute", [0, 0, 0.1], [0, 0, 1]),
            ("prismatic", [0.2, 0, 0], [0.3, 1, 0]),
            ("revolute", [0, 0.3, 0], [1, 1, 0]),
            ("revolute", [0.1, 0.0, 0.2], [0, 1, 0]),
            ("prismatic", [0, 0.1, 0.1], [0, 0, 1]),
            ("revolute", [0.1, 0.1, 0], [1, 0, 0.2]),
        ],
        tool=[0.1, 0, 0.05],
    )
    nominal = fp.Robot.from_urdf_string(xml, frame="tool")
    exact = corrected_robot(
        nominal, rng.normal(scale=0.01, size=(6, 6)), rng.normal(scale=0.01, size=6)
    )
    q = excitation_poses(nominal, 40, rng=np.random.default_rng(1))
    X = _measure(exact, q)
    q_test = _test_q(nominal)
    for measure, count in (("pose", 4 * 4 + 2 * 2 + 6), ("position", 4 * 4 + 2 * 2 + 3)):
        result = quiet_calibrate(nominal, q, X, measure=measure)
        assert result.structural_rank == result.rank == count
        err = result.error_against(exact, q_test)
        assert err["position_max"] <= RECOVERY_TOL
        if measure == "pose":
            assert err["orientation_max"] <= RECOVERY_TOL


def test_locked_joints_are_calibrated_and_locked_again(panda, tmp_path):
    # Locked joints fold into the next joint's placement; its correction acts on the right of
    # that joint's own <origin>, so the URDF is right at the same locked values.
    lock = {"panda_joint3": 0.4, "panda_joint7": -0.3}
    nominal, exact = panda.with_locked_joints(lock), _twin(panda).with_locked_joints(lock)
    q = excitation_poses(nominal, 30, rng=np.random.default_rng(21))
    result = quiet_calibrate(nominal, q, _measure(exact, q))
    assert result.structural_rank == 4 * nominal.nq + 6
    q_test = _test_q(nominal)
    for calibrated in (
        result.robot(),
        CalibrationResult.load(result.save(tmp_path / "c.json")).robot(),
    ):
        assert calibrated.joint_names == nominal.joint_names
        assert calibrated.locked_joints == lock
        err = result.error_against(exact, q_test)
        model = np.array([calibrated.pose12(qk) for qk in q_test])
        assert np.abs(model - _measure(exact, q_test)).max() <= RECOVERY_TOL
        assert err["position_max"] <= RECOVERY_TOL


# ------------------------------------------------------------------ excitation
def test_excitation_poses_stay_within_joint_limits(panda):
    for method in fp.calibration.EXCITATION_METHODS:
        q = excitation_poses(panda, 12, method, rng=np.random.default_rng(14), candidates=300)
        assert q.shape == (12, panda.nq)
        assert np.all(q >= panda.lower) and np.all(q <= panda.upper)


def test_d_optimal_poses_carry_more_information_than_random_ones(ur5):
    def logdet(q):
        param = Parameterization(ur5)
        n = len(q)
        data = Samples(q, np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), "pose", 1.0, 1.0)
        _, J = residuals_and_jacobian(param, np.zeros(len(param)), data)
        J = J.reshape(-1, len(param))
        s = np.linalg.svd(J, compute_uv=False)
        return np.sum(np.log(s[: 4 * ur5.nq + 6]))

    rng = np.random.default_rng(15)
    d_opt = excitation_poses(ur5, 10, "d-optimal", rng=rng, candidates=300)
    rand = excitation_poses(ur5, 10, "random", rng=rng)
    assert logdet(d_opt) > logdet(rand)


def test_i_optimal_poses_predict_positions_better_than_random_ones(ur5):
    # tr(F⁻¹ A): the average variance of the predicted tool position at random poses
    # (A from poses the design never saw), over the structural base parameters.
    param = Parameterization(ur5)
    ref = _test_q(ur5, seed=31)

    def blocks(q):
        n = len(q)
        data = Samples(q, np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), "pose", 1.0, 1.0)
        return regressor(param, np.zeros(len(param)), data)

    cols = [
        k
        for k, p in enumerate(quiet_calibrate(ur5, ref, _measure(ur5, ref)).parameters)
        if p.identified
    ]
    D = blocks(ref)[:, :3, cols]
    A = np.einsum("nij,nik->jk", D, D) / len(ref)

    def variance(q):
        J = blocks(q)[:, :, cols].reshape(-1, len(cols))
        return np.trace(np.linalg.solve(J.T @ J, A))

    rng = np.random.default_rng(32)
    i_opt = excitation_poses(ur5, 10, "i-optimal", rng=rng, candidates=300, starts=1)
    rand = excitation_poses(ur5, 10, "random", rng=rng)
    assert variance(i_opt) < variance(rand)


# ------------------------------------------------------------------ tracking results
def _fake_result(robot, q, measured, *, iteration=None):
    k = len(q)
    result = fp.TrackResult(
        s=np.linspace(0, 1, k),
        targets=measured,
        q=q,
        measured=measured,
        position_error=np.zeros(k),
        orientation_error=np.zeros(k),
        orientation_error_frobenius=np.zeros(k),
        iterations=np.ones(k, dtype=int),
        diagnostics={},
        q0=q[0],
        measurements=k,
        dropped=0,
        status="ok",
        solver="pinv",
        solver_params={},
        robot={"name": robot.name, "frame": robot.frame, "joint_names": robot.joint_names},
    )
    if iteration is not None:
        result.iteration_q, result.iteration_measured = iteration
    return result


def test_calibration_from_tracking_results_prefers_every_iteration(ur5):
    exact = _twin(ur5)
    rng = np.random.default_rng(16)
    q_grid = np.tile(ur5.middle_configuration(), (5, 1))  # a run that never moved
    q_iter = excitation_poses(ur5, 25, rng=rng)
    grid_only = _fake_result(ur5, q_grid, _measure(exact, q_grid))
    with pytest.warns(CalibrationWarning, match="not excited"):
        assert not calibrate_results(ur5, [grid_only]).identifiable
    rich = _fake_result(
        ur5, q_grid, _measure(exact, q_grid), iteration=(q_iter, _measure(exact, q_iter))
    )
    result = calibrate_results(ur5, [rich, grid_only])
    assert len(result.train_index) == 30
    assert result.error_against(exact, _test_q(ur5))["position_max"] <= RECOVERY_TOL


def test_poorly_excited_data_name_what_they_cannot_identify(ur5):
    exact = _twin(ur5)
    rng = np.random.default_rng(17)
    q = np.tile(ur5.middle_configuration(), (40, 1))
    q[:, 0] += rng.uniform(-1, 1, 40)  # only the first joint moves
    with pytest.warns(CalibrationWarning, match="not excited"):
        result = calibrate(ur5, q, _measure(exact, q))
    assert not result.identifiable and result.rank < result.structural_rank
    unexcited = [p for p in result.parameters if p.reason == "not excited"]
    assert len(unexcited) == result.structural_rank - result.rank
    assert any(p.redundant_with for p in unexcited)


def test_noisy_barely_moving_joints_are_reported_as_poorly_determined(ur5):
    exact = _twin(ur5)
    rng = np.random.default_rng(21)
    q = np.tile(ur5.middle_configuration(), (200, 1))
    q[:, 0] += rng.uniform(-1, 1, 200)
    q[:, 1:] += rng.normal(scale=1e-3, size=(200, ur5.nq - 1))  # the rest barely moves
    plant = ModelPlant(exact, 1e-4, 1e-4, rng=np.random.default_rng(22))
    X = np.array([plant.measure(qk) for qk in q])
    with pytest.warns(CalibrationWarning, match="poorly determined"):
        result = calibrate(ur5, q, X)
    assert result.predicted_error > 10 * 1e-4
    assert any(p.identified and p.effect > 10 * 1e-4 for p in result.parameters)
    q_good = excitation_poses(ur5, 50, rng=rng)
    good = quiet_calibrate(ur5, q_good, np.array([plant.measure(qk) for qk in q_good]))
    assert good.predicted_error < 2e-4
    assert not any("poorly determined" in w for w in good.warnings)


def test_tracking_result_files_are_read(tmp_path, ur5):
    exact = _twin(ur5)
    q = excitation_poses(ur5, 20, rng=np.random.default_rng(18))
    path = _fake_result(ur5, q, _measure(exact, q)).save(tmp_path / "run.npz")
    result = calibrate_results(ur5, path)
    assert result.error_against(exact, _test_q(ur5))["position_max"] <= RECOVERY_TOL


def test_pose_csv_files_are_read(tmp_path, ur5):
    exact = _twin(ur5)
    q = excitation_poses(ur5, 20, rng=np.random.default_rng(19))
    X = _measure(exact, q)[:, 9:]
    path = tmp_path / "poses.csv"
    header = ",".join([*ur5.joint_names, "x", "y", "z"])
    rows = "\n".join(",".join(repr(float(v)) for v in row) for row in np.hstack((q, X)))
    path.write_text(header + "\n" + rows + "\n")
    result = calibrate_results(ur5, [path])
    assert result.measure == "position"
    assert result.error_against(exact, _test_q(ur5))["position_max"] <= RECOVERY_TOL


# ------------------------------------------------------------------ bad inputs
def _one_line(exc_info):
    text = str(exc_info.value)
    assert "\n" not in text and text
    return text


def test_bad_inputs_raise_one_line_errors(tmp_path, ur5):
    exact = _twin(ur5)
    q = excitation_poses(ur5, 20, rng=np.random.default_rng(20))
    X = _measure(exact, q)
    with pytest.raises(fp.PoseError) as e:
        calibrate(ur5, q, X[:-1])
    assert "19" in _one_line(e) and "20" in _one_line(e)
    bad = X.copy()
    bad[3, 10] = np.nan
    with pytest.raises(fp.PoseError) as e:
        calibrate(ur5, q, bad)
    assert "row 3" in _one_line(e)
    qbad = q.copy()
    qbad[4, 1] = np.inf
    with pytest.raises(fp.ConfigurationError) as e:
        calibrate(ur5, qbad, X)
    assert "row 4" in _one_line(e)
    with pytest.raises(fp.ParameterError) as e:
        calibrate(ur5, q[:4], X[:4])
    assert "too few poses" in _one_line(e)
    with pytest.raises(fp.ParameterError) as e:
        calibrate(ur5, q, X, params="placements,wrists")
    assert "placements, offsets, tool, base" in _one_line(e)
    with pytest.raises(fp.ConfigurationError) as e:
        calibrate(ur5, q[:, :5], X)
    _one_line(e)
    with pytest.raises(fp.ConfigurationError) as e:
        calibrate(ur5, q, X + np.r_[np.zeros(9), 10.0, 0.0, 0.0])  # 10 m away: another robot
    assert "do not belong" in _one_line(e)
    garbage = tmp_path / "broken.npz"
    garbage.write_bytes(b"not a zip file")
    with pytest.raises(fp.ResultFileError) as e:
        calibrate_results(ur5, garbage)
    _one_line(e)
    with pytest.raises(fp.ResultFileError) as e:
        calibrate_results(ur5, tmp_path / "missing.npz")
    _one_line(e)
    panda = fp.Robot.from_example_robot_data("panda")
    other = _fake_result(panda, np.zeros((3, 7)), np.tile(panda.pose12(np.zeros(7)), (3, 1)))
    with pytest.raises(fp.ResultFileError) as e:
        calibrate_results(ur5, other)
    assert "does not match" in _one_line(e)
    # The same joints measured at another frame: the message names the frame to load it with.
    wrist = fp.Robot.from_example_robot_data("panda", frame="panda_link7")
    with pytest.raises(fp.ResultFileError) as e:
        calibrate_results(wrist, other)
    assert f'--frame "{panda.frame}", frame="{panda.frame}"' in _one_line(e)
    with pytest.raises(fp.ParameterError) as e:
        calibrate(ur5, q, X, holdout=1.0)
    _one_line(e)
    with pytest.raises(fp.ParameterError) as e:
        calibrate(ur5, q, X, sigma_position=0.0)
    _one_line(e)
    # A noise std far below rounding weighs the residuals by an overflowing 1/σ².
    for name in ("sigma_position", "sigma_rotation"):
        with pytest.raises(fp.ParameterError, match=f"{name} must be .*>= 1e-15") as e:
            calibrate(ur5, q, X, **{name: 1e-300})
        _one_line(e)
        with pytest.raises(fp.ParameterError, match=f"{name} must be .*>= 1e-15"):
            excitation_poses(ur5, 5, "d-optimal", **{name: 1e-300})
    with pytest.raises(fp.ParameterError):
        excitation_poses(ur5, 0)
    with pytest.raises(fp.ParameterError):
        excitation_poses(ur5, 5, "sobol")
    with pytest.raises(fp.ParameterError, match="robot") as e:
        excitation_poses(None, 5)
    _one_line(e)
    with pytest.raises(fp.ParameterError) as e:
        calibrate(ur5, q, X, params="placements,links")
    assert _one_line(e).startswith("unknown parameter group 'links'; groups: placements")
