"""A solver's run state saved and put back (solvers/run_state.py, Solver.checkpoint/rollback)."""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.solvers import run_state
from tests.helpers import Q0


class Holder:
    """An object with run state of every supported kind."""

    run_state = ("arr", "pair", "count", "inner", "nothing")

    def __init__(self):
        self.arr = np.arange(3.0)
        self.pair = (np.ones(2), 5)
        self.count = 1
        self.inner = Inner()
        self.nothing = None


class Inner:
    run_state = ("values",)

    def __init__(self):
        self.values = np.zeros(2)


def test_restore_refills_arrays_in_place_and_rebinds_what_was_rebound():
    h = Holder()
    arr, first, inner = h.arr, h.pair[0], h.inner
    saved = run_state.save(h, Holder.run_state)
    h.arr += 1.0  # in place: a kernel's state array
    h.pair = (np.full(2, 9.0), 6)  # rebound
    first[:] = -1.0  # the saved pair's array changed in place after the save
    h.count, h.nothing = 2, np.ones(1)
    h.inner.values[:] = 3.0
    h.inner = Inner()
    run_state.restore(h, saved)
    assert h.arr is arr and h.pair[0] is first and h.inner is inner
    np.testing.assert_array_equal(h.arr, np.arange(3.0))
    np.testing.assert_array_equal(h.pair[0], np.ones(2))
    np.testing.assert_array_equal(h.inner.values, np.zeros(2))
    assert h.pair[1] == 5 and h.count == 1 and h.nothing is None


def test_a_value_that_is_no_run_state_is_named():
    h = Holder()
    h.count = [1, 2]  # a mutable container: its contents would not be saved
    with pytest.raises(TypeError, match=r"Holder\.count is a list"):
        run_state.save(h, Holder.run_state)


@pytest.mark.parametrize("name", [*fp.SOLVERS])
def test_every_solvers_run_state_can_be_saved(nominal, exact, name):
    solver = fp.make_solver(name, plant=fp.ModelPlant(exact))
    solver.reset(nominal, Q0)
    target = nominal.pose12(Q0 + 0.01)
    for _ in range(3):  # past the first step: the previous pair, the filters started
        solver.checkpoint()
        solver.step(nominal, Q0, exact.pose12(Q0), target)
    solver.rollback()


def test_rollback_needs_a_checkpoint_of_this_run(nominal, exact):
    solver = fp.FPISolver()
    solver.reset(nominal, Q0)
    with pytest.raises(fp.ConfigurationError, match="without a checkpoint"):
        solver.rollback()
    solver.checkpoint()
    solver.step(nominal, Q0, exact.pose12(Q0), nominal.pose12(Q0 + 0.01))
    before = solver.state
    solver.rollback()
    assert solver.state.q_prev is None and before.q_prev is not None
    solver.checkpoint()
    solver.reset(nominal, Q0)  # another run: the checkpoint was the earlier run's
    with pytest.raises(fp.ConfigurationError, match="without a checkpoint"):
        solver.rollback()
