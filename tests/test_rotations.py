"""Plane rotations (2.10)-(2.11) and the abstract rotation (AdaptiveDeform)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fpik_pin.exceptions import ParameterError
from fpik_pin.rotations import PlaneRotation, abstract_rotation, plane_rotation

ORTHO_TOL = 1e-12
FIRST_ORDER_RTOL = 1e-3

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)


def vectors(n):
    return arrays(np.float64, n, elements=finite)


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 12).flatmap(lambda n: st.tuples(vectors(n), vectors(n))), st.floats(-2, 2))
def test_plane_rotation_is_orthogonal_with_det_one(uv, fraction):
    u, v = uv
    O = plane_rotation(u, v, fraction)
    np.testing.assert_allclose(O.T @ O, np.eye(u.size), atol=ORTHO_TOL)
    assert np.linalg.det(O) == pytest.approx(1.0, abs=1e-9)


def test_full_rotation_maps_u_direction_onto_v_direction(rng):
    for n in (2, 3, 8, 12):
        u, v = rng.normal(size=n), rng.normal(size=n)
        O = plane_rotation(u, v)
        np.testing.assert_allclose(O @ (u / np.linalg.norm(u)), v / np.linalg.norm(v), atol=1e-12)


def test_fraction_turns_part_of_the_angle(rng):
    u, v = rng.normal(size=6), rng.normal(size=6)
    full = np.arccos(u @ v / np.linalg.norm(u) / np.linalg.norm(v))
    w = plane_rotation(u, v, 0.25) @ u
    got = np.arccos(u @ w / np.linalg.norm(u) / np.linalg.norm(w))
    assert got == pytest.approx(0.25 * full, rel=1e-9)


def test_vectors_orthogonal_to_the_plane_are_unchanged(rng):
    u, v = rng.normal(size=8), rng.normal(size=8)
    basis = np.linalg.qr(np.column_stack([u, v, rng.normal(size=(8, 6))]))[0]
    O = plane_rotation(u, v)
    for k in range(2, 8):
        np.testing.assert_allclose(O @ basis[:, k], basis[:, k], atol=1e-12)


@pytest.mark.parametrize(
    ("u", "v"),
    [
        (np.zeros(4), np.ones(4)),
        (np.ones(4), np.zeros(4)),
        (np.ones(4), 3 * np.ones(4)),
        (np.ones(4), -np.ones(4)),
    ],
)
def test_degenerate_planes_give_identity(u, v):
    rot = PlaneRotation.between(u, v)
    assert rot.angle == 0.0
    np.testing.assert_array_equal(rot.matrix(), np.eye(4))


def test_apply_form_equals_matrix(rng):
    for _ in range(20):
        u, v, x = rng.normal(size=(3, 9))
        rot = PlaneRotation.between(u, v, rng.uniform(-1, 1))
        np.testing.assert_allclose(rot.apply(x), rot.matrix() @ x, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(2, 10).flatmap(lambda n: st.tuples(vectors(n), vectors(n), vectors(n))),
    st.floats(1e-4, 1.0),
)
def test_abstract_rotation_preserves_augmented_norm(vecs, lam):
    b, c, a = vecs
    R = 100.0  # all vectors are shorter than R here
    res = abstract_rotation(b, c, a, R, lam, eps_a=0.0)
    assert not res.overflow
    assert np.all(np.isfinite(res.augmented))
    assert np.linalg.norm(res.augmented) == pytest.approx(R, rel=1e-12)
    np.testing.assert_array_equal(res.deformed, res.augmented[:-1])


def test_abstract_rotation_is_lambda_step_for_short_vectors(rng):
    n = 8
    R = 1e4
    b = rng.normal(size=n)
    a = b + 1e-3 * rng.normal(size=n)
    c = rng.normal(size=n)
    lam = 5e-4
    res = abstract_rotation(b, c, a, R, lam)
    np.testing.assert_allclose(res.deformed - c, lam * (a - b), rtol=FIRST_ORDER_RTOL, atol=1e-12)


def test_fixed_point_when_realized_equals_desired(rng):
    b = rng.normal(size=8)
    c = rng.normal(size=8)
    res = abstract_rotation(b, c, b.copy(), 100.0, 0.5)
    assert res.angle == 0.0
    np.testing.assert_array_equal(res.deformed, c)


def test_orthogonal_rule_rotates_b_exactly_onto_a_listing_does_not(rng):
    b, a = 5 * rng.normal(size=(2, 8))
    ours = abstract_rotation(b, b, a, 100.0, 1.0)
    listing = abstract_rotation(b, b, a, 100.0, 1.0, aortb="listing")
    np.testing.assert_allclose(ours.deformed, a, atol=1e-10)
    assert np.linalg.norm(listing.deformed - a) > 1e-6


def test_rules_agree_to_second_order_for_small_differences(rng):
    b, c = rng.normal(size=(2, 8))
    a = b + 1e-3 * rng.normal(size=8)
    ours = abstract_rotation(b, c, a, 100.0, 0.1)
    listing = abstract_rotation(b, c, a, 100.0, 0.1, aortb="listing")
    step = np.linalg.norm(ours.deformed - c)
    assert np.linalg.norm(ours.deformed - listing.deformed) < 1e-6 * step


def test_overflow_is_flagged_beyond_the_radius(rng):
    b = 200 * rng.normal(size=8)
    res = abstract_rotation(b, np.zeros(8), b + 1, 100.0, 0.1)
    assert res.overflow


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_bad_radius_is_rejected(bad):
    with pytest.raises(ParameterError, match="R_a"):
        abstract_rotation(np.ones(3), np.ones(3), np.ones(3), bad, 0.1)


def test_unknown_aortb_rule_lists_valid():
    with pytest.raises(ParameterError, match="orthogonal, listing"):
        abstract_rotation(np.ones(3), np.ones(3), np.ones(3), 10.0, 0.1, aortb="other")
