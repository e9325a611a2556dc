"""One start of point IK: iterations from one q0 toward one target, until a rule ends them.

The rules (:class:`StartRules`): both tolerances hold (converged), the error stalls
(``patience``), the iterations run out, the time budget is spent (checked every
:data:`CLOCK_EVERY` iterations), or the commit rule stops the run. A solver with a compiled
twin on a noise-free model plant runs the compiled loop (:class:`CompiledStarts`: per
iteration one compiled call, :func:`fpik_pin.kernels.lockstep.point_step`, and the two
Pinocchio calls; one workspace for every start, its records of at most :data:`RECORD_ROWS`
iterations reused round by round by a longer start); any other solver or plant runs the same
loop in Python (:func:`generic_start`). Restarts, the joint-limit modes and the API are
:mod:`fpik_pin.tracking.point`'s.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fpik_pin.exceptions import MeasurementError
from fpik_pin.kernels import lockstep
from fpik_pin.kernels.commit import OK
from fpik_pin.kernels.common import T_CLAMP
from fpik_pin.pose import orientation_error, position_error
from fpik_pin.tracking import fast
from fpik_pin.tracking.commit import commanded, stop_status
from fpik_pin.tracking.result import SolveResult
from fpik_pin.tracking.run import Run
from fpik_pin.tracking.sensor import Reader, check_position_task, first_reading

if TYPE_CHECKING:
    from fpik_pin.solvers.base import CompiledStep

#: Statuses of a start that stalled, or ran out of its time budget.
STALLED = "stalled"
OUT_OF_TIME = "time budget spent"
#: The time budget is checked every this many iterations (a clock read costs ~50 ns).
CLOCK_EVERY = 8
#: The compiled loop's workspace holds the records (diagnostics) of at most this many
#: iterations; a longer start reuses them round by round, so a large ``max_iter`` costs no
#: memory until it is used (10**7 allocated 150 MB before its first iteration). A multiple
#: of :data:`CLOCK_EVERY`, so the clock is read at the same iterations.
RECORD_ROWS = 1024


@dataclass(frozen=True)
class StartRules:
    """What ends a start (see the module doc), as :class:`~fpik_pin.tracking.PointIK` checked it.

    Attributes:
        max_iter: Iterations per start.
        tol_p: Position tolerance [m].
        tol_o: Orientation tolerance [rad] (inf: a position-only task).
        patience: Iterations without a 1 % fall of the error before a stall (0: never).
        rotation_weighted: Whether the solver's F weights a rotation entry (then a
            position-only reading is refused).
    """

    max_iter: int
    tol_p: float
    tol_o: float
    patience: int
    rotation_weighted: bool


def _no_call(q: object) -> None:
    """A run whose kernel reads the plant's Jacobians makes one Pinocchio call, not two."""


class CompiledStarts:
    """Point IK's compiled loop: one run's workspace, built at the first start, reused after."""

    def __init__(self) -> None:
        self.lane: fast.CompiledLane | None = None

    def _fits(self, run: Run, compiled: CompiledStep, rows: int) -> bool:
        """Whether the workspace built for an earlier start can take this one.

        The kernel writes a record row per iteration without bounds checks: a workspace with
        fewer than ``rows``, another kernel or other state sizes would be written out of
        bounds.
        """
        lane = self.lane
        if lane is None:
            return False
        first = lane.runs[0]
        return (
            first.robot is run.robot
            and first.plant is run.plant
            and first.limits is run.limits
            and lockstep.kernel_id(compiled.core) == lane.kernel
            and compiled.par.size == lane.compiled[0].par.size
            and compiled.state.size == lane.compiled[0].state.size
            and len(compiled.diag_keys) + 1 == lane.n_diag
            and rows <= lane.total
        )

    def run(
        self, run: Run, compiled: CompiledStep | None, rules: StartRules, deadline: float | None
    ) -> SolveResult | None:
        """One start of ``run`` (its one target) until ``rules`` or ``deadline`` end it.

        Args:
            run: A fusable run (:func:`fast.fusable`).
            compiled: Its solver's ``compiled_step()`` (made after the solver's reset).
            rules: What ends the start.
            deadline: ``time.perf_counter()`` value at which it ends; None: none.

        Returns:
            Its result; None when the compiled loop cannot take it (the caller runs
            :func:`generic_start`): its plant is noisy now (the loop has no noise; read at
            every start, as a plant's noise may be switched on after the first), its
            solver has no twin for its parameters now, or its workspace would exceed the
            compiled lane's bound (:data:`fast.MAX_WORKSPACE_BYTES`).
        """
        if compiled is None or compiled.core not in lockstep.KERNELS or fast.noisy(run):
            return None
        tol_p, tol_o, patience = rules.tol_p, rules.tol_o, rules.patience
        rows = min(rules.max_iter, RECORD_ROWS)  # reused round by round by a longer start
        if not self._fits(run, compiled, rows):
            sized = run._replace(counts=[rows])
            if fast.row_bytes(sized) > fast.MAX_WORKSPACE_BYTES:
                return None
            # Continuous joints' angles are judged as they are, as generic_start's commit does.
            self.lane = lane = fast.CompiledLane([sized], turns=False)
            compiled = lane.compiled[0]
            at, w = lane.at, lane.W[0]
            self._views = (w[at["q"] : at["q"] + lane.n], w[at["par"] : at["st"]],
                           w[at["st"] : at["xm"]], w[at["targets"] : at["targets"] + 12])  # fmt: skip
        else:  # the same workspace: a fresh target, q and solver state
            lane = self.lane
            lane.compiled[0] = compiled
            w, (q, par, st, xt) = lane.W[0], self._views
            w[0], w[1] = 1.0, 0.0
            q[:] = run.q0
            par[:] = compiled.par
            st[:] = compiled.state
            xt[:] = run.targets[0]
            lane.tab[0, T_CLAMP] = run.joint_limits == "clamp"
            lane._kinematics()
        tab, W, kernel, rows = lane.tab, lane.W, lane.kernel, lane.total
        calls = lane._calls  # the one run's Pinocchio calls, unrolled below
        (first, q1), (second, q2) = calls if len(calls) == 2 else (calls[0], (_no_call, None))
        probe = np.array([float(patience), math.inf, 0.0])
        step = lockstep.point_step
        status, code = "max_iter", lockstep.STEPPED
        stepped, max_iter = lockstep.STEPPED, rules.max_iter
        at = lane.at
        w = W[0]
        o_diag, n_diag = at["diag"], lane.n_diag
        records: list[np.ndarray] = []  # full records' rows, kept for the solver's finish
        done = 0  # iterations in earlier rounds of the records' rows
        while True:
            # The kernel writes record row r of iteration done + r: r < end <= the rows.
            r, end = 0, min(rows, max_iter - done)
            while r < end:
                code = step(tab, W, r, kernel, tol_p, tol_o, probe)
                if code != stepped:
                    break
                r += 1
                first(q1)
                second(q2)
                # (done is a multiple of CLOCK_EVERY: the same iterations read the clock)
                if deadline is not None and r % CLOCK_EVERY == 0 and time.perf_counter() > deadline:
                    status = OUT_OF_TIME
                    break
            if r < rows or status == OUT_OF_TIME or done + r == max_iter:
                break  # (a stop, or a start within the rows left, ends before the last row)
            # The rows are full and the start goes on: keep them if asked, then reuse them.
            if compiled.finish is not None:
                records.append(w[o_diag : o_diag + n_diag * rows].copy())
            done += rows
            probe[2] -= rows  # the stall rule's last improvement, in the next round's rows
        steps = it = done + r
        if code == lockstep.REACHED:
            status = "converged"
        elif code == lockstep.STALLED:
            status = STALLED
        elif code < 0:
            status, it = stop_status(-code), it + 1
        ep, eo = lockstep.point_errors(tab, W)
        if status in ("max_iter", OUT_OF_TIME) and ep <= tol_p and eo <= tol_o:
            status = "converged"
        compiled.state[:] = w[at["st"] : at["xm"]]
        if compiled.finish is not None:
            # One row per diagnostic; each round's records are let go once copied.
            diag = np.empty((n_diag, steps))
            records.append(w[o_diag : o_diag + n_diag * r])
            records.reverse()
            at_row = 0
            while records:
                rec = records.pop().reshape(-1, n_diag)
                diag[:, at_row : at_row + len(rec)] = rec.T
                at_row += len(rec)
            keys = (*compiled.diag_keys, "step_norm")
            compiled.finish({key: diag[c] for c, key in enumerate(keys)})
        if hasattr(run.plant, "calls"):
            run.plant.calls += 1 + steps
        return SolveResult(
            q=w[at["q"] : at["q"] + lane.n].copy(),
            position_error=ep,
            orientation_error=eo,
            iterations=it,
            measurements=1 + steps,
            status=status,
        )


def generic_start(run: Run, rules: StartRules, deadline: float | None) -> SolveResult:
    """One start of ``run`` in Python (``solver.step``, ``plant.measure``), the same rules."""
    robot, solver, target = run.robot, run.solver, run.targets[0]
    tol_p, tol_o, patience = rules.tol_p, rules.tol_o, rules.patience
    q = run.q0
    reader = Reader(run.plant)
    f = first_reading(reader, q)
    # A position-only reading's rotation entries are stand-ins: F must not weight them.
    guard = rules.rotation_weighted
    if guard and reader.position_only:
        check_position_task(solver.F, solver.name)  # raises
    best, since = math.inf, 0

    def errors(pose: np.ndarray) -> tuple[float, float]:
        return float(position_error(target, pose)), float(orientation_error(target, pose))

    it = 0
    status = "max_iter"
    while it < rules.max_iter:
        ep, eo = errors(f)
        if ep <= tol_p and eo <= tol_o:
            status = "converged"
            break
        if patience:
            e = max(ep / tol_p, eo / tol_o)
            if e < best * (1.0 - lockstep.STALL_GAIN):
                best, since = e, it
            elif it - since >= patience:
                status = STALLED
                break
        solver.checkpoint()  # a lost reading rolls the step back, as in the online loop
        q_new, code, _ = commanded(solver.step(robot, q, f, target).q, q, run)
        it += 1
        if code != OK:
            status = stop_status(code)
            break
        try:
            f_new = reader.read(q_new)
        except MeasurementError as exc:
            status = f"plant fault: {exc}"
            break
        if guard and reader.position_only:
            check_position_task(solver.F, solver.name)  # raises
        if f_new is not None:
            q, f = q_new, f_new
        else:
            solver.rollback()
        if deadline is not None and it % CLOCK_EVERY == 0 and time.perf_counter() > deadline:
            status = OUT_OF_TIME
            break
    if status in ("max_iter", OUT_OF_TIME):
        ep, eo = errors(f)
        if ep <= tol_p and eo <= tol_o:
            status = "converged"
    ep, eo = errors(f)
    return SolveResult(
        q=q,
        position_error=ep,
        # Position-only readings' rotations are stand-ins: nothing measured the orientation.
        orientation_error=math.nan if reader.position_only else eo,
        iterations=it,
        measurements=reader.measurements,
        status=status,
    )


__all__ = ["CLOCK_EVERY", "OUT_OF_TIME", "STALLED", "CompiledStarts", "StartRules", "generic_start"]
