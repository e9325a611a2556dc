"""Every compiled kernel stays inside its run's fields of the workspace (kernels.common.layout).

numba checks no bounds in the kernels (:mod:`fpik_pin.kernels.rows`): a kernel that wrote past
its state, its constants or its diagnostics would overwrite the next field, the next run of
its lockstep group or the heap. Here each field in turn is moved to the end of the row between
two stretches of canaries (the table holds the offsets, so the kernels follow it) and the run
is made again: the canaries must be untouched and every record, diagnostic and final state
bit-identical to the run in the standard layout (a read outside the field would read a canary).
"""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.kernels import common as kc
from fpik_pin.kernels import lockstep, turning
from fpik_pin.kernels import measure as reading
from fpik_pin.perturb import perturbed_twin
from fpik_pin.solvers import (
    BroydenSolver,
    DampedLeastSquaresSolver,
    FPISolver,
    JacobianTransposeSolver,
    KrylovFPISolver,
    OracleSolver,
    PseudoinverseSolver,
    SecantSolver,
    TruncatedSVDSolver,
)
from fpik_pin.tracking import fast
from fpik_pin.tracking.run import prepare
from tests.helpers import chain_urdf

#: Canaries on each side of the moved field: a value no kernel computes.
PAD = 64
CANARY = 7.0e300
SCHEDULE = fp.Schedule(first=12, first_points=2, rest=6)
GRID_POINTS = 5

SOLVERS = {
    "fpi": lambda exact: FPISolver(),
    "fpi-task-position": lambda exact: FPISolver(counter_rotation="task", limiter="position"),
    "fpi-off-listing": lambda exact: FPISolver(counter_rotation="off", aortb="listing"),
    "jt": lambda exact: JacobianTransposeSolver(),
    "pinv": lambda exact: PseudoinverseSolver(gain=0.7),
    "dls": lambda exact: DampedLeastSquaresSolver(),
    "dls-adaptive": lambda exact: DampedLeastSquaresSolver(adaptive=True, sigma_threshold=2.0),
    "dls-error": lambda exact: DampedLeastSquaresSolver(error_damping=True, mu=1.0),
    "svd": lambda exact: TruncatedSVDSolver(threshold=0.3),
    "fpi-krylov": lambda exact: KrylovFPISolver(sweeps=3),
    "broyden": lambda exact: BroydenSolver(mu=1e-3),
    "broyden-none": lambda exact: BroydenSolver(anchor="none", reset_on_growth=2.0, mu=1e-3),
    "secant": lambda exact: SecantSolver(probe_at=1, uncertainty_damping=1.0, step_caution=1.0),
    "oracle": lambda exact: OracleSolver(exact),
}


def _chain(n: int, continuous: tuple[int, ...] = ()) -> fp.Robot:
    rng = np.random.default_rng(n)
    joints = [("continuous" if j in continuous else "revolute", [0.0, 0.0, 0.12],
               rng.standard_normal(3)) for j in range(n)]  # fmt: skip
    return fp.Robot.from_urdf_string(chain_urdf(joints, tool=[0.0, 0.05, 0.1], name=f"c{n}"))


@pytest.fixture(scope="module")
def arms():
    """(nominal, exact) pairs of 5, 6, 8 and 14 joints, and of 6 with two continuous ones."""
    out = {}
    for name, nominal in (("chain5", _chain(5)), ("chain6", _chain(6)), ("paper", fp.paper_arm("nominal")),
                          ("chain14", _chain(14)), ("turning6", _chain(6, (0, 4)))):  # fmt: skip
        out[name] = (nominal, perturbed_twin(nominal, np.random.default_rng(1))[0])
    return out


def _lane(nominal, exact, make):
    q0 = nominal.middle_configuration()
    rng = np.random.default_rng(2)
    path = q0 + np.linspace(0.05, 0.3, GRID_POINTS)[:, None] * rng.standard_normal(nominal.nq)
    targets = np.array([nominal.pose12(q) for q in path])
    run = prepare(nominal, fp.ModelPlant(exact), targets, q0, make(exact), SCHEDULE, None)
    assert fast.fusable(run), "the case must take the compiled lane"
    return fast.CompiledLane([run])


def _moved(lane, field):
    """The lane's workspace and table with ``field`` last, between canaries (None: as built)."""
    W, tab, at = lane.W, lane.tab, lane.at
    ends = [at[name] for name in kc.FIELDS[1:]] + [W.shape[1]]
    size = {name: end - at[name] for name, end in zip(kc.FIELDS, ends, strict=True)}
    order = [name for name in kc.FIELDS if name != field] + ([field] if field else [])
    width = W.shape[1] + 2 * PAD
    W2 = np.full((1, width), CANARY)
    W2[0, :2] = W[0, :2]
    tab2 = tab.copy()
    o = 2
    for name in order:
        if name == field:
            o += PAD
        W2[0, o : o + size[name]] = W[0, at[name] : at[name] + size[name]]
        tab2[0, kc.T_Q + kc.FIELDS.index(name)] = o
        o += size[name]
    guard = np.ones(width, dtype=bool)
    for name in order:
        o = tab2[0, kc.T_Q + kc.FIELDS.index(name)]
        guard[o : o + size[name]] = False
    guard[:2] = False
    return W2, tab2, guard, size


def _track(lane, W, tab):
    """The compiled lane's loop (fast.CompiledLane, drive) on workspace W with table tab."""
    q = W[0, tab[0, kc.T_Q] : tab[0, kc.T_Q] + lane.n]
    nominal, real = lane.buffers[0]  # the oracle's kernel reads the plant's Jacobians
    calls = [real.jacobians] if nominal is real else [real.forward, nominal.jacobians]
    # With continuous joints the kernel writes each model's own configuration from W's q.
    models = [real] if nominal is real else [real, nominal]
    configurations = [model.q if model.continuous else q for model in models]
    turning.load_configurations(tab, W)
    for call, qp in zip(calls, configurations, strict=True):
        call(qp)
    counts = lane.runs[0].counts
    readings = np.cumsum(counts)
    i = 0
    for k, count in enumerate(counts):
        for _ in range(count):
            if lockstep.lockstep_step(tab, W, i, k, lane.kernel):
                return
            i += 1
            for call, qp in zip(calls, configurations, strict=True):
                call(qp)
        reading.lockstep_record(tab, W, k, readings[k])


def _fields(W, tab, size):
    return {name: W[0, tab[0, kc.T_Q + j] : tab[0, kc.T_Q + j] + size[name]].copy()
            for j, name in enumerate(kc.FIELDS)}  # fmt: skip


@pytest.mark.parametrize("arm", ["chain5", "chain6", "paper", "chain14", "turning6"])
@pytest.mark.parametrize("name", list(SOLVERS))
def test_every_kernel_stays_inside_its_fields(arms, arm, name):
    nominal, exact = arms[arm]
    lane = _lane(nominal, exact, SOLVERS[name])
    W, tab, _, size = _moved(lane, None)
    _track(lane, W, tab)
    assert W[0, 0] == 1.0, f"the reference run stopped (code {W[0, 1]:g})"
    expected = _fields(W, tab, size)
    for field in kc.FIELDS:
        W2, tab2, guard, _ = _moved(lane, field)
        _track(lane, W2, tab2)
        touched = np.flatnonzero(W2[0, guard] != CANARY)
        assert not touched.size, f"{name} wrote outside its fields ({field} moved last)"
        got = _fields(W2, tab2, size)
        for key, value in expected.items():
            np.testing.assert_array_equal(got[key], value, err_msg=f"{key}, {field} moved")
