"""Property-based tests (hypothesis) on random serial chains and the n-dimensional rotations.

* Random chains of 2 to 10 revolute / prismatic / continuous joints with random axes and
  offsets are written as URDF files, loaded, and checked against an independent forward
  kinematics and against finite differences.
* Every solver returns finite steps for random (often unreachable) targets on random chains.
* The abstract rotation keeps the augmented norm R_a at every scale; ``plane_rotation`` is
  orthogonal even for near-parallel vectors and extreme magnitudes.

test_rotations.py covers the same two rotation properties at moderate scales; here the
strategies reach the degenerate corners. Kept fast: a few dozen examples each, no deadline.
"""

from __future__ import annotations

import tempfile
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import fpik_pin as fp
from fpik_pin.rotations import PlaneRotation, abstract_rotation, plane_rotation
from tests.helpers import FD_TOL, FK_TOL, chain_urdf, finite_difference_jacobian

#: Orthogonality of plane rotations: max |OᵀO - I| entry.
ORTHO_TOL = 1e-12
#: Relative deviation of the augmented norm from R_a.
NORM_RTOL = 1e-12
#: Joint limits that chain_urdf writes [rad or m].
CHAIN_LIMIT = 2.0

SETTINGS = settings(
    max_examples=50,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)

unit_floats = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def unit_axes(draw) -> np.ndarray:
    v = np.array([draw(unit_floats) for _ in range(3)])
    assume(np.linalg.norm(v) > 0.1)
    return v / np.linalg.norm(v)


@st.composite
def chains(draw, min_joints: int = 2, max_joints: int = 10):
    """(joints, tool): joints are (type, origin xyz [m], unit axis)."""
    n = draw(st.integers(min_joints, max_joints))
    joints = []
    for _ in range(n):
        kind = draw(st.sampled_from(["revolute", "prismatic", "continuous"]))
        offset = np.array([draw(st.floats(-0.5, 0.5)) for _ in range(3)])
        joints.append((kind, offset, draw(unit_axes())))
    tool = np.array([draw(st.floats(-0.3, 0.3)) for _ in range(3)])
    return joints, tool


def load_chain(joints, tool) -> fp.Robot:
    """Writes the chain as a URDF file and loads it back."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "random_chain.urdf"
        path.write_text(chain_urdf(joints, tool=tool))
        return fp.Robot.from_urdf(path, frame="tool")


def reference_pose12(joints, tool, q: np.ndarray) -> np.ndarray:
    """Forward kinematics straight from the chain's definition (no Pinocchio model)."""
    M = pin.SE3.Identity()
    for (kind, offset, axis), qi in zip(joints, q, strict=True):
        M = M * pin.SE3(np.eye(3), np.asarray(offset, float))
        if kind == "prismatic":
            M = M * pin.SE3(np.eye(3), qi * axis)
        else:
            M = M * pin.SE3(pin.exp3(qi * axis), np.zeros(3))
    M = M * pin.SE3(np.eye(3), tool)
    return np.concatenate([M.rotation.reshape(9), M.translation])


def random_q(draw, n: int) -> np.ndarray:
    return np.array([draw(st.floats(-CHAIN_LIMIT, CHAIN_LIMIT)) for _ in range(n)])


# --------------------------------------------------------------------------- random chains
@SETTINGS
@given(chains(), st.data())
def test_random_chains_load_with_correct_kinematics(chain, data):
    joints, tool = chain
    robot = load_chain(joints, tool)
    assert robot.nq == len(joints)
    assert robot.joint_types == [kind for kind, _, _ in joints]
    q = random_q(data.draw, robot.nq)
    np.testing.assert_allclose(robot.pose12(q), reference_pose12(joints, tool, q), atol=FK_TOL)
    J = robot.jacobian12(q)
    np.testing.assert_allclose(J, finite_difference_jacobian(robot, q), atol=FD_TOL)
    x, J2 = robot.pose12_and_jacobian12(q)
    np.testing.assert_array_equal(J2, J)
    np.testing.assert_array_equal(x, robot.pose12(q))


def solver_for(name: str, robot: fp.Robot) -> fp.Solver:
    return fp.make_solver(name, exact=robot)


@st.composite
def random_targets(draw) -> np.ndarray:
    """A random rotation and a position up to 3 m away (often out of reach)."""
    w = np.array([draw(st.floats(-np.pi, np.pi)) for _ in range(3)])
    p = np.array([draw(st.floats(-3.0, 3.0)) for _ in range(3)])
    return np.concatenate([pin.exp3(w).reshape(9), p])


#: Iterations each solver takes toward a random target.
SOLVER_STEPS = 8


@settings(max_examples=25, deadline=None, derandomize=True)
@given(chains(max_joints=8), random_targets(), st.data())
def test_every_solver_returns_finite_q_for_random_targets(chain, target, data):
    joints, tool = chain
    robot = load_chain(joints, tool)
    q0 = random_q(data.draw, robot.nq)
    for name in fp.SOLVERS:
        solver = solver_for(name, robot)
        solver.reset(robot, q0)
        q = q0.copy()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", fp.solvers.AbstractRadiusWarning)
            for _ in range(SOLVER_STEPS):
                step = solver.step(robot, q, robot.pose12(q), target)
                assert np.all(np.isfinite(step.q)), name
                assert all(np.isfinite(v) for v in step.info.values()), name
                q = step.q
        # The driver on the same problem: finite, and status says how it went.
        plant = fp.ModelPlant(robot)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", fp.solvers.AbstractRadiusWarning)
            r = fp.track(robot, plant, target[None], q0, solver_for(name, robot), fp.Schedule(5))
        assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.measured)), name


# --------------------------------------------------------------------------- rotations
@st.composite
def inside_sphere(draw):
    """(n, R_a, b, c, a, λ_a): three n-vectors strictly shorter than R_a, at any scale."""
    n = draw(st.integers(2, 12))
    R = 10.0 ** draw(st.floats(-3, 6))
    vecs = []
    for _ in range(3):
        v = draw(arrays(np.float64, n, elements=unit_floats))
        assume(np.linalg.norm(v) > 1e-6)
        length = draw(st.floats(0.0, 0.999))
        vecs.append(v / np.linalg.norm(v) * length * R)
    if draw(st.booleans()):  # desired almost equal to realized: the near-degenerate plane
        vecs[2] = vecs[0] * (1.0 + 1e-9 * draw(unit_floats))
    lam = draw(st.floats(1e-6, 1.0))
    return n, R, *vecs, lam


@settings(max_examples=80, deadline=None, derandomize=True)
@given(inside_sphere())
def test_abstract_rotation_preserves_the_augmented_norm_at_any_scale(case):
    _, R, b, c, a, lam = case
    res = abstract_rotation(b, c, a, R, lam, eps_a=0.0)
    assert not res.overflow
    assert np.all(np.isfinite(res.augmented))
    assert abs(np.linalg.norm(res.augmented) / R - 1.0) < NORM_RTOL
    # So the deformed vector (the FPI's next q) can never leave the ball of radius R_a.
    assert np.linalg.norm(res.deformed) <= R * (1.0 + NORM_RTOL)
    assert 0.0 <= res.angle <= lam * np.pi / 2 + 1e-15


@st.composite
def vector_pairs(draw):
    """(u, v) at independent scales 1e-10 ... 1e10, sometimes nearly (anti)parallel."""
    n = draw(st.integers(2, 12))
    u = draw(arrays(np.float64, n, elements=unit_floats))
    v = draw(arrays(np.float64, n, elements=unit_floats))
    how = draw(st.sampled_from(["random", "near-parallel", "near-antiparallel"]))
    if how != "random":
        sign = 1.0 if how == "near-parallel" else -1.0
        v = sign * u + 10.0 ** draw(st.floats(-12, -3)) * v
    u = u * 10.0 ** draw(st.floats(-10, 10))
    v = v * 10.0 ** draw(st.floats(-10, 10))
    return u, v


@settings(max_examples=80, deadline=None, derandomize=True)
@given(vector_pairs(), st.floats(-2.0, 2.0))
def test_plane_rotation_is_orthogonal_for_extreme_inputs(uv, fraction):
    u, v = uv
    O = plane_rotation(u, v, fraction)
    assert np.all(np.isfinite(O))
    np.testing.assert_allclose(O.T @ O, np.eye(u.size), atol=ORTHO_TOL)
    assert np.linalg.det(O) == pytest.approx(1.0, abs=1e-9)
    rot = PlaneRotation.between(u, v, fraction)
    x = np.linspace(-1.0, 1.0, u.size)
    np.testing.assert_allclose(rot.apply(x), O @ x, atol=1e-12)


def test_plane_rotation_of_nearly_antiparallel_vectors_is_orthogonal():
    """Regression: one Gram-Schmidt pass left O non-orthogonal by ~1e-3 here."""
    rng = np.random.default_rng(5)
    for _ in range(50):
        u, w = rng.normal(size=5), rng.normal(size=5)
        O = plane_rotation(u, -2.0 * u + 1e-13 * w)
        np.testing.assert_allclose(O.T @ O, np.eye(5), atol=ORTHO_TOL)
