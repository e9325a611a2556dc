"""The compiled lane: a solver's kernel on plants that measure by forward kinematics.

A run goes here when its solver offers a compiled kernel
(:meth:`~fpik_pin.solvers.base.Solver.compiled_step`), its plant hands out kinematics buffers
(:meth:`~fpik_pin.plant.ModelPlant.kinematics_buffers`: a model plant) and only the grid
points are recorded. Per iteration, for one run or a lockstep group: one compiled call
(:func:`fpik_pin.kernels.lockstep.lockstep_next`) makes every run's measurement, step and commit,
reading Pinocchio's results in place; then every plant's ``forwardKinematics`` and every
nominal model's ``computeJointJacobians``, each routine for all runs back to back. The loop,
statuses and results are the driver's (:func:`fpik_pin.tracking.driver.drive`).

A model with continuous joints reads its own Pinocchio configuration (cos and sin of their
angles), which the compiled call writes from the committed q; the commit judges their angles
less whole turns, as the Tracker does (:mod:`fpik_pin.kernels.turning`). Without continuous
joints Pinocchio reads the run's q in the workspace itself.

The measured frame pose is composed in the kernel from the parent joint's placement and the
frame's offset, so it can differ from :meth:`ModelPlant.measure` in the last bit. A noisy
model plant's noise is drawn ahead, one row per reading the run can take
(:meth:`~fpik_pin.plant.ModelPlant.draw_noise`: the normals ``measure`` would draw, in its
order), and the kernel applies row m to reading m as :func:`~fpik_pin.plant.with_noise` does;
when the run ends the plant's generator is advanced past the readings taken, so the next run on
that plant continues the stream as in the generic lane. A run's numbers do not depend on the
other runs of its group; a noisy run joins one only when no other task of its chunk reads its
generator (two runs sharing one would need the first's readings counted before the second's
are drawn: :func:`lockstep_key`'s ``noise``), else ``run_chunk`` runs it alone, in task order.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from fpik_pin.exceptions import ParameterError
from fpik_pin.kernels import common as kc
from fpik_pin.kernels import lockstep, turning
from fpik_pin.kernels import measure as reading
from fpik_pin.robot import KinematicsBuffers
from fpik_pin.tracking.commit import stop_status
from fpik_pin.tracking.driver import drive
from fpik_pin.tracking.lane import Outcome
from fpik_pin.tracking.result import TrackResult
from fpik_pin.tracking.run import Run

if TYPE_CHECKING:
    from fpik_pin.solvers.base import CompiledStep

#: The largest workspace a lockstep group may allocate [bytes]: every run's row holds its
#: targets, records and per-iteration diagnostics, and a noisy run's noise drawn ahead.
MAX_WORKSPACE_BYTES = 2**30


def noise_bytes(run: Run) -> int:
    """The size of the noise a run's plant draws ahead [bytes]: 6 normals per reading."""
    return 8 * 6 * (1 + sum(run.counts)) if noisy(run) else 0


def row_bytes(run: Run) -> int:
    """The memory one run takes in the compiled lane [bytes] (the run is fusable)."""
    compiled = run.solver.compiled_step()
    n_diag = len(compiled.diag_keys) + 1
    _, width = kc.layout(
        run.robot.nq, len(run.targets), sum(run.counts), compiled.par.size,
        compiled.state.size, n_diag,
    )  # fmt: skip
    return 8 * width + noise_bytes(run)


def group_size(run: Run) -> int:
    """How many runs like this one fit in one lockstep group's workspace (at least 1)."""
    return max(1, MAX_WORKSPACE_BYTES // row_bytes(run))


_NONE: list[tuple[int, str]] = []  # iterate()'s "no run stopped" (never mutated)


def _noise_address(run: Run, draws: Any, rows: int) -> int:
    """The address of a plant's noise draws (C-ordered float64, ``rows`` × 6), which a kernel reads.

    Raises:
        ParameterError: The draws are not that: the kernel would read past them (too few
            rows) or misread them.
    """
    values = getattr(draws, "values", None)
    if not (
        isinstance(values, np.ndarray)
        and values.shape == (rows, 6)
        and values.flags.c_contiguous
        and values.dtype == np.float64
    ):
        got = (
            f"shape {values.shape}, {values.dtype}" if isinstance(values, np.ndarray)
            else type(values).__name__
        )  # fmt: skip
        raise ParameterError(
            f"{type(run.plant).__name__}.draw_noise({rows}) gave draws of {got}; the compiled "
            f"lane reads one row per reading: C-ordered float64 of shape ({rows}, 6)"
        )
    return values.ctypes.data


def noisy(run: Run) -> bool:
    """Whether the run's plant adds noise that the compiled lane draws ahead."""
    return bool(getattr(run.plant, "noisy", False))


def fusable(run: Run, noise: bool = True) -> bool:
    """Whether the compiled lane runs this (the generic lane's numbers, to rounding).

    ``noise``: whether a noisy model plant may take it (point IK's loop has no noise).
    """
    return _fusable(run, run.solver.compiled_step(), noise)


def _fusable(run: Run, compiled: CompiledStep | None, noise: bool) -> bool:
    """:func:`fusable` with the solver's ``compiled_step()`` already made."""
    buffers = getattr(run.plant, "kinematics_buffers", None)
    return (
        run.record == "grid"
        and run.guards.off  # the kernels have none of the Tracker's guards
        and (noise or not noisy(run))
        and compiled is not None
        and compiled.core in lockstep.KERNELS
        and callable(buffers)
        and isinstance(buffers(), KinematicsBuffers)  # anything else: the generic lane
        and (compiled.exact is None or getattr(run.plant, "robot", None) is compiled.exact)
    )


def lockstep_key(run: Run, noise: bool = False) -> tuple | None:
    """What runs must share to go in lockstep (None: the run cannot).

    ``noise``: a noisy model plant may go in a group (its noise drawn ahead when the group
    starts, after the runs before it in task order: only for a generator no other run
    reads). Default: a noisy run runs alone.
    """
    return _key(run, run.solver.compiled_step(), noise)


def _key(run: Run, compiled: CompiledStep | None, noise: bool) -> tuple | None:
    """:func:`lockstep_key` with the solver's ``compiled_step()`` already made."""
    if not _fusable(run, compiled, noise):
        return None
    assert compiled is not None
    return (run.robot.nq, tuple(run.counts), compiled.core, compiled.par.size, compiled.state.size)


class CompiledLane:
    """One run or a lockstep group in the compiled lane (see the module doc).

    Args:
        runs: The runs (see :func:`fusable` and :func:`lockstep_key`).
        view: For one run: told its (q, target, measured) at every grid point, e.g. a
            :class:`fpik_pin.viz.stream.LiveView`.
        turns: Whether a continuous joint's commit is judged on its angle less whole turns,
            as the Tracker's (tracking; default), or on the angle itself, as point IK's
            generic loop judges it (:func:`fpik_pin.tracking.commit.commanded`).
    """

    def __init__(self, runs: Sequence[Run], view: Any = None, turns: bool = True):
        first = runs[0]
        if view is not None and len(runs) != 1:
            raise ParameterError(f"a view watches one run, not a group of {len(runs)}")
        # Made once per run: a solver's compiled_step() packs its constants anew each call.
        self.compiled = [run.solver.compiled_step() for run in runs]
        if len(runs) > 1:
            # One layout, one kernel and one schedule for all: the first run's.
            key = _key(first, self.compiled[0], noise=True)
            for b, run in enumerate(runs[1:], start=1):
                if key is None or _key(run, self.compiled[b], noise=True) != key:
                    raise ParameterError(
                        f"run {b} cannot go in lockstep with run 0: the runs of a group share "
                        "nq, the iteration counts, the solver's kernel and its sizes, and take "
                        "the compiled lane (see lockstep_key)"
                    )
        self.runs = runs
        self.view = view
        c0 = self.compiled[0]
        n, K = first.robot.nq, len(first.targets)
        self.n, self.K, self.total = n, K, sum(first.counts)
        self.n_diag = len(c0.diag_keys) + 1
        at, width = kc.layout(n, K, self.total, c0.par.size, c0.state.size, self.n_diag)
        self.at = at
        B = len(runs)
        need = 8 * B * width + sum(noise_bytes(run) for run in runs)
        if need > MAX_WORKSPACE_BYTES:
            raise ParameterError(
                f"{B} run(s) of {len(first.targets)} grid points and {self.total} iterations "
                f"need {need / 2**30:.3g} GiB of workspace; the compiled lane allows "
                f"{MAX_WORKSPACE_BYTES / 2**30:g} GiB (fewer iterations or grid points, or "
                "several shorter runs)"
            )
        W = np.zeros((B, width))
        tab = np.zeros((B, kc.TAB_WIDTH), dtype=np.int64)
        tab[:, kc.T_N] = n
        tab[:, kc.T_Q : kc.T_Q + len(kc.FIELDS)] = [at[name] for name in kc.FIELDS]
        tab[:, kc.T_NDIAG] = self.n_diag
        self.buffers, self.plants, self.nominals, self._maps = [], [], [], []
        self.noise = [run.plant.draw_noise(1 + self.total) if noisy(run) else None for run in runs]
        for b, (run, compiled) in enumerate(zip(runs, self.compiled, strict=True)):
            nominal = own = run.robot.kinematics_buffers()
            real = run.plant.kinematics_buffers()
            w = W[b]
            w[0] = 1.0
            q = w[at["q"] : at["q"] + n]
            q[:] = run.q0
            w[at["offset"] : at["offset"] + 12] = nominal.offset
            w[at["plant_offset"] : at["plant_offset"] + 12] = real.offset
            w[at["par"] : at["st"]] = compiled.par
            w[at["st"] : at["xm"]] = compiled.state
            w[at["targets"] : at["q_rec"]] = run.targets.reshape(-1)
            w[at["limits"] : at["limits"] + 2 * n] = run.limits
            tab[b, kc.T_CLAMP] = run.joint_limits == "clamp"
            if self.noise[b] is not None:
                tab[b, kc.T_NOISE] = _noise_address(run, self.noise[b], 1 + self.total)
                tab[b, kc.T_NOISE_ROWS] = 1 + self.total
            if compiled.exact is not None:
                # The solver reads the exact model: the plant's Jacobians, no nominal call.
                w[at["offset"] : at["offset"] + 12] = real.offset
                nominal = real
            arrays = (nominal.J, nominal.joint_R, nominal.joint_p, real.joint_R, real.joint_p)
            for column, array in enumerate(arrays, start=kc.T_J):
                if not (array.flags.f_contiguous and array.dtype == np.float64):
                    raise RuntimeError("Pinocchio's arrays are not column-major float64 memory")
                tab[b, column] = array.ctypes.data
            # Continuous joints: the kernel writes each model's own configuration from q.
            plant_q = _configuration(tab, b, kc.T_PPIN_Q, real, q)
            nominal_q = (
                plant_q if nominal is real else _configuration(tab, b, kc.T_PIN_Q, nominal, q)
            )
            if turns and own.continuous:
                tab[b, kc.T_TURNS] = own.q_map.ctypes.data
            self.buffers.append((nominal, real))  # keeps the Pinocchio data behind the addresses
            self._maps.append(own)  # keeps the turning joints' map behind its address
            if nominal is real:
                self.plants.append((real.jacobians, plant_q))
                self.nominals.append(None)
            else:
                self.plants.append((real.forward, plant_q))
                self.nominals.append((nominal.jacobians, nominal_q))
        self.W, self.tab = W, tab
        self._configured = bool(tab[:, kc.T_PIN_Q].any() or tab[:, kc.T_PPIN_Q].any())
        self.kernel = lockstep.kernel_id(c0.core)
        # One array per call (the context: W's and tab's addresses, the kernel, i, k), to the
        # compiled function itself: numba's dispatch of five arguments cost 0.2 µs more.
        self.ctx = lockstep.context(tab, W, self.kernel)
        self._next = kc.direct(lockstep.lockstep_next, self.ctx)
        self.iterations = [self.total] * B
        # Reading m of a grid point's record: the iterations made so far (see kernels.measure).
        self._readings = np.cumsum(first.counts)
        self.done = [K] * B
        self.live_runs = list(range(B))
        w = W[0]  # the watched run's records, (K, n) and (K, 12) views
        self._watched = (
            w[at["q_rec"] : at["q_rec"] + n * K].reshape(K, n),
            w[at["m_rec"] : at["m_rec"] + 12 * K].reshape(K, 12),
        )
        self._index_nominals()
        self._kinematics()

    def _index_nominals(self) -> None:
        # The live runs' Pinocchio calls in order: all plants', then the nominal models' (not
        # for a kernel that reads the plant's Jacobians, as the oracle's): each routine back
        # to back. Rebuilt only when a run stops.
        calls = [self.plants[b] for b in self.live_runs]
        calls += [self.nominals[b] for b in self.live_runs if self.nominals[b] is not None]
        self._calls = calls

    def _kinematics(self) -> None:
        """The live runs' Pinocchio calls at their q (its configurations written first)."""
        if self._configured:
            turning.load_configurations(self.tab, self.W)
        for call, q in self._calls:
            call(q)

    def live(self) -> bool:
        """See :meth:`~fpik_pin.tracking.lane.Lane.live`."""
        return bool(self.live_runs)

    def iterate(self, i: int, k: int) -> list[tuple[int, str]]:
        """See :meth:`~fpik_pin.tracking.lane.Lane.iterate`."""
        ctx = self.ctx
        ctx[lockstep.CTX_I], ctx[lockstep.CTX_K] = i, k
        if not self._next(ctx):
            for call, q in self._calls:
                call(q)
            return _NONE
        return self._stops(i, k)

    def point(self, i: int, k: int, count: int) -> tuple[int, list[tuple[int, str]]]:
        """See :meth:`~fpik_pin.tracking.lane.Lane.point`: iterate()'s work, in one loop."""
        step, ctx = self._next, self.ctx
        ctx[lockstep.CTX_K] = k
        stopped: list[tuple[int, str]] = []
        end = i + count
        while i < end:
            ctx[lockstep.CTX_I] = i  # the kernel counts it on while no run stops
            calls = self._calls
            if len(calls) == 2:  # one run: its two Pinocchio calls unrolled, no inner loop
                (first, q1), (second, q2) = calls
                for _ in range(end - i):
                    if step(ctx):
                        break
                    first(q1)
                    second(q2)
            else:
                for _ in range(end - i):
                    if step(ctx):
                        break
                    for call, q in calls:
                        call(q)
            i = int(ctx[lockstep.CTX_I])
            if i == end:
                break
            stopped += self._stops(i, k)  # runs stopped in iteration i
            if not self.live_runs:
                break
            i += 1
        return i, stopped

    def _stops(self, i: int, k: int) -> list[tuple[int, str]]:
        """After a step in which runs stopped: who and why; the live runs' Pinocchio calls."""
        stopped = []
        for b in self.live_runs:
            if self.W[b, 0] == 0.0:
                self.iterations[b], self.done[b] = i, k
                stopped.append((b, stop_status(int(self.W[b, 1]), k)))
        self.live_runs = [b for b in self.live_runs if self.W[b, 0] != 0.0]
        self._index_nominals()
        if self.live_runs:
            self._kinematics()
        return stopped

    def record(self, k: int) -> None:
        """See :meth:`~fpik_pin.tracking.lane.Lane.record`."""
        reading.lockstep_record(self.tab, self.W, k, self._readings[k])
        if self.view is not None:
            q_rec, m_rec = self._watched
            self.view.update(q_rec[k], self.runs[0].targets[k], m_rec[k])

    def outcome(self, b: int) -> Outcome:
        """See :meth:`~fpik_pin.tracking.lane.Lane.outcome`."""
        at, n, K = self.at, self.n, self.K
        w, it, d = self.W[b], self.iterations[b], self.done[b]
        compiled, run = self.compiled[b], self.runs[b]
        compiled.state[:] = w[at["st"] : at["xm"]]
        run.plant.calls += 1 + it
        if self.noise[b] is not None:
            self.noise[b].commit(1 + it)  # the generator as after 1 + it readings
        diag = w[at["diag"] : at["diag"] + self.n_diag * self.total].reshape(self.total, -1)
        keys = (*compiled.diag_keys, "step_norm")
        diagnostics = {key: diag[:it, c].copy() for c, key in enumerate(keys)}
        diagnostics["grid_index"] = np.repeat(np.arange(K), run.counts)[:it].astype(float)
        if compiled.finish is not None:
            compiled.finish(diagnostics)
        return Outcome(
            w[at["q_rec"] : at["q_rec"] + n * K].reshape(K, n)[:d].copy(),
            w[at["m_rec"] : at["m_rec"] + 12 * K].reshape(K, 12)[:d].copy(),
            diagnostics,
            1 + it,
            0,
            np.zeros((0, n)),
            np.zeros((0, 12)),
        )


def _configuration(
    tab: np.ndarray, b: int, column: int, buffers: KinematicsBuffers, q: np.ndarray
) -> np.ndarray:
    """The configuration a model's Pinocchio calls read: q, or with continuous joints its own.

    For the latter, run b's table gets (address, size, map address) from ``column`` on.
    """
    if not buffers.continuous:
        return q
    qp, where = buffers.q, buffers.q_map
    if not (qp.flags.c_contiguous and qp.dtype == np.float64 and where.dtype == np.int64):
        raise RuntimeError("a configuration buffer is not contiguous float64 with an int64 map")
    tab[b, column : column + 3] = qp.ctypes.data, qp.size, where.ctypes.data
    return qp


def track_compiled(
    runs: Sequence[Run], *, progress: bool = False, view: Any = None, keep_going: bool = False
) -> list[TrackResult | Exception]:
    """Fusable runs (see :func:`fusable`) sharing nq, grid and schedule, in lockstep.

    ``view`` (one run only): see :class:`CompiledLane`. ``keep_going``: see
    :func:`~fpik_pin.tracking.driver.drive` (a run's exception in its result's place).
    """
    return drive(runs, CompiledLane(runs, view), progress=progress, keep_going=keep_going)


__all__ = [
    "MAX_WORKSPACE_BYTES",
    "CompiledLane",
    "fusable",
    "group_size",
    "lockstep_key",
    "noise_bytes",
    "row_bytes",
    "track_compiled",
]
