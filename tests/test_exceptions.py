"""The exception hierarchy."""

from __future__ import annotations

import pytest

import fpik_pin as fp
from fpik_pin import exceptions as ex


@pytest.mark.parametrize("name", ex.__all__)
def test_every_error_is_an_fpik_error(name):
    assert issubclass(getattr(ex, name), fp.FpikError)


def test_frame_not_found_elides_long_lists():
    err = ex.FrameNotFoundError("x", [f"f{i}" for i in range(100)])
    assert "more" in str(err) and "f0" in str(err) and "f99" in str(err)
    assert err.valid[0] == "f0"
