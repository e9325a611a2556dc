"""The shared parameter checks (fpik_pin/checks.py)."""

from __future__ import annotations

import numpy as np
import pytest

from fpik_pin import checks
from fpik_pin.exceptions import ConfigurationError, ParameterError


@pytest.mark.parametrize(
    "value, shape, words",
    [
        (np.zeros((3, 5)), (3, 6), r"twists \[m, rad\] of shape \(3, 6\), got shape \(3, 5\)"),
        (np.zeros(6), (3, 6), r"of shape \(3, 6\), got shape \(6,\)"),
        (np.zeros((2, 12)), (None, 6), r"of shape \(any, 6\), got shape \(2, 12\)"),
        (
            np.array([[0.0, np.nan], [np.inf, 1.0]]),
            (2, 2),
            r"non-finite entries at \[\(0, 1\), \(1, 0\)\]",
        ),
        (np.full(9, np.nan), (9,), r"non-finite entries at \[0, 1, 2, 3\] \.\.\."),
        ("abc", (3,), "real numbers"),
        ([1.0, 2j], (2,), "real numbers"),
        ([True, False], (2,), "real numbers"),
    ],
    ids=["columns", "ndim", "any-rows", "nan-inf", "many", "text", "complex", "bools"],
)
def test_finite_array_names_the_shape_and_the_bad_entries(value, shape, words):
    with pytest.raises(ParameterError, match=words) as e:
        checks.finite_array("x", value, shape, what="twists [m, rad]")
    assert str(e.value).startswith("x must ")  # names the parameter first


def test_finite_array_gives_floats_of_the_shape_and_the_error_asked():
    out = checks.finite_array("q", [1, 2, 3], (3,))
    assert out.dtype == np.float64 and out.tolist() == [1.0, 2.0, 3.0]
    rows = np.zeros((4, 6))
    assert checks.finite_array("x", rows, (None, 6)) is rows  # a float array is not copied
    with pytest.raises(ConfigurationError, match=r"q must be finite joint values of shape \(2,\)"):
        checks.finite_array("q", [1.0], (2,), ConfigurationError, what="joint values")
