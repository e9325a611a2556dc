"""The exception hierarchy."""

from __future__ import annotations

import pickle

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


#: One instance of every error, as the package raises them (some carry fields).
_SAMPLES = {
    "BatchError": lambda: ex.BatchError("2 tasks failed", [None, 1.0], [(0, "X", "y")]),
    "FrameNotFoundError": lambda: ex.FrameNotFoundError("tool", ["a", "b"]),
    "RobotNotFoundError": lambda: ex.RobotNotFoundError("pandaa", ["panda"], "did you mean"),
    "StepRejectedError": lambda: ex.StepRejectedError("diverged", 2),
    "TrackingError": lambda: ex.TrackingError("tracking error 0.2 m", "position", 0.2, 0.1),
    "OutputError": lambda: ex.OutputError("cannot write out.npz"),
}


@pytest.mark.parametrize("name", ex.__all__)
def test_every_error_survives_pickling(name):
    # A process pool or a dask worker sends a task's exception back pickled.
    err = _SAMPLES.get(name, lambda: getattr(ex, name)("a message"))()
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is type(err) and str(back) == str(err)
    assert vars(back) == vars(err)
