"""The paper arm: committed URDFs, and FK against an independent implementation of (3.12)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin import paper_arms as pa
from tests.helpers import FK_TOL

ROBOTS = Path(__file__).resolve().parent.parent / "robots"

# The tables typed again from the paper, independently of the library's copy.
S2, S3 = 1 / np.sqrt(2), 1 / np.sqrt(3)
E_BREVE = np.array(
    [
        [0, 0, 0, S2, S2, 0, S3, S3],
        [0, 1, 1, 0, 0, 1, S3, -S3],
        [1, 0, 0, -S2, S2, 0, S3, S3],
    ]
)
TABLE1 = 2 * np.array(
    [
        [0.10, 0.09, 0.08],
        [0.02, 0.02, 0.0],
        [0.02, 0.03, 0.07],
        [0.08, 0.06, 0.04],
        [0.05, 0.01, 0.07],
        [0.03, 0.01, 0.06],
        [0.06, 0.06, 0.08],
        [0.04, 0.01, 0.10],
    ]
)


def shifts(L1, L2, L3):
    return np.array(
        [
            [0, L1, L1, L1, L3, L3, L1, L3],
            [0, 0, 0, 0, 0, L3, -L2, L2],
            [L1, 0, 0, L2, L3, 0, L3, -L1],
        ]
    )


def rodrigues(e, xi):
    """Eq. (4.17): O = I + [e]x sin(xi) + (e eᵀ - I)(1 - cos(xi))."""
    e1, e2, e3 = e
    skew = np.array([[0, -e3, e2], [e3, 0, -e1], [-e2, e1, 0]])
    sym = np.outer(e, e) - np.eye(3)
    return np.eye(3) + skew * np.sin(xi) + sym * (1 - np.cos(xi))


def exact_axes_reference():
    X = np.eye(3)
    cols = []
    for i in range(8):
        O = (
            rodrigues(X[0], TABLE1[i, 0])
            @ rodrigues(X[1], TABLE1[i, 1])
            @ rodrigues(X[2], TABLE1[i, 2])
        )
        cols.append(O @ E_BREVE[:, i])
    return np.array(cols).T


def fk_reference(E, Rs, tool, q):
    """Eq. (3.12) with 4x4 homogeneous matrices; returns pose12."""
    H = np.eye(4)
    for i in range(8):
        Hi = np.eye(4)
        Hi[:3, :3] = rodrigues(E[:, i], q[i])
        Hi[:3, 3] = Rs[:, i]
        H = H @ Hi
    r = H @ np.append(tool, 1.0)
    return np.concatenate([H[:3, :3].reshape(9), r[:3]])


ARMS = {
    "nominal": (E_BREVE, shifts(1.0, 1.5, 2.0), np.array([2.5, 2.5, 2.5])),
    "exact": (exact_axes_reference(), shifts(1.2, 1.8, 2.2), np.array([2.6, 2.4, 2.3])),
}


@pytest.mark.parametrize("variant", ["nominal", "exact"])
def test_committed_urdf_is_regenerated_exactly(variant, tmp_path):
    written = pa.write_arm_urdfs(tmp_path)
    new = (tmp_path / f"8dof_{variant}.urdf").read_text()
    assert len(written) == 2
    assert new == (ROBOTS / f"8dof_{variant}.urdf").read_text()


@pytest.mark.parametrize("variant", ["nominal", "exact"])
@pytest.mark.parametrize("from_file", [False, True])
def test_fk_matches_independent_numpy_chain(variant, from_file, rng):
    robot = (
        fp.Robot.from_urdf(ROBOTS / f"8dof_{variant}.urdf", frame="tool")
        if from_file
        else fp.paper_arm(variant)
    )
    E, Rs, tool = ARMS[variant]
    for _ in range(120):
        q = rng.uniform(-np.pi, np.pi, 8)
        np.testing.assert_allclose(
            robot.pose12(q), fk_reference(E, Rs, tool, q), atol=FK_TOL, rtol=0
        )


def test_library_tables_match_the_paper():
    np.testing.assert_allclose(pa.E_NOMINAL, E_BREVE, atol=0)
    np.testing.assert_allclose(pa.exact_axes(), exact_axes_reference(), atol=1e-15)
    np.testing.assert_allclose(pa.shift_matrix(pa.LENGTHS_EXACT), shifts(1.2, 1.8, 2.2), atol=0)


def test_home_pose_is_sum_of_shifts_plus_tool(exact, nominal):
    for robot, (_, Rs, tool) in ((nominal, ARMS["nominal"]), (exact, ARMS["exact"])):
        x = robot.pose12(robot.neutral())
        np.testing.assert_allclose(x[:9], np.eye(3).reshape(9), atol=FK_TOL)
        np.testing.assert_allclose(x[9:], Rs.sum(axis=1) + tool, atol=FK_TOL)


def test_exact_axes_are_unit_and_tilted():
    E = pa.exact_axes()
    np.testing.assert_allclose(np.linalg.norm(E, axis=0), 1.0, atol=1e-15)
    tilt = np.degrees(np.arccos(np.clip(np.sum(E * E_BREVE, axis=0), -1, 1)))
    assert np.all(tilt > 0.5)  # every axis is tilted by Table 1
    assert np.all(tilt < 25.0)


def test_paper_arm_is_revolute_with_wide_limits(nominal):
    assert nominal.nq == 8
    assert nominal.frame == "tool"
    assert nominal.joint_types == ["revolute"] * 8
    assert np.all(nominal.lower == -pa.JOINT_LIMIT) and np.all(nominal.upper == pa.JOINT_LIMIT)


def test_unknown_variant_is_rejected():
    with pytest.raises(fp.FpikError, match="nominal, exact"):
        fp.paper_arm("approximate")
