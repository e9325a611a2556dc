"""The tracking driver: a grid of targets, internal iterations, one measurement per iteration.

The paper (Section 4.1) maps a Cartesian trajectory x^N(s) on a grid of s to joint positions:
at each grid point the solver iterates, warm-started from the previous grid point's answer, and
every iteration reads the real arm's pose once. :func:`track` does exactly that.

One loop (:func:`drive`) owns the grid, the schedule, the stop statuses, the progress bar and the
result assembly. What one iteration is comes from a lane (:mod:`fpik_pin.tracking.lane`): the
generic lane (any solver, any plant: ``solver.step``, then ``plant.measure``) or the compiled lane
(:mod:`fpik_pin.tracking.fast`: a solver's compiled kernel on a plant that measures by the
model's forward kinematics, one run or many in lockstep). Both judge a proposal by the same
rule, :func:`fpik_pin.kernels.commit.commit_rule`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import ParameterError
from fpik_pin.metrics import run_warnings
from fpik_pin.plant import ModelPlant, Plant
from fpik_pin.pose import (
    frobenius_orientation_error,
    orientation_error,
    position_error,
)
from fpik_pin.progress import progress_bar
from fpik_pin.robot import Robot
from fpik_pin.solvers import PseudoinverseSolver, Solver
from fpik_pin.tracking.guards import Guards, check_guards
from fpik_pin.tracking.lane import GenericLane, Lane, Outcome, iterate_point
from fpik_pin.tracking.result import TrackResult, package_versions, robot_info
from fpik_pin.tracking.run import (
    JointLimits,
    Record,
    Run,
    prepare,
    rangeless_joints,
)
from fpik_pin.tracking.schedule import PAPER_SCHEDULE, Schedule
from fpik_pin.tracking.sensor import Reader


def drive(
    runs: Sequence[Run], lane: Lane, *, progress: bool = False, keep_going: bool = False
) -> list[TrackResult | Exception]:
    """The one tracking loop: the grid, the schedule, stop statuses, results.

    The runs share the grid size and the iteration counts (one run, or a lockstep group).
    ``keep_going``: a run whose result cannot be made (its outcome or assembly raises, e.g.
    a warning filtered into an error) gets the exception in its place, and the group's
    other runs still get theirs (False: it propagates).
    """
    first = runs[0]
    counts, K = first.counts, len(first.counts)
    status = ["ok"] * len(runs)
    bar = None
    if progress:
        bar = progress_bar(total=K, desc=f"track ({first.solver.name})", unit="pt", leave=False)
    t0 = time.perf_counter()
    i = 0
    for k in range(K):
        # A lane makes a grid point's iterations in its own loop (the compiled lane's is tight).
        i, stopped = lane.point(i, k, counts[k])
        for b, why in stopped:
            status[b] = why
        if not lane.live():
            break
        lane.record(k)
        if bar is not None:
            bar.update(1)
    wall = (time.perf_counter() - t0) / len(runs)
    if bar is not None:
        bar.close()
    results: list[TrackResult | Exception] = []
    for b, run in enumerate(runs):
        try:
            results.append(assemble(run, lane.outcome(b), status[b], wall))
        except Exception as exc:  # this run's alone: the others' outcomes are theirs
            if not keep_going:
                raise
            results.append(exc)
    return results


def true_poses(plant: Plant, Q: np.ndarray) -> tuple[np.ndarray | None, list[str]]:
    """The plant's true pose12 at each row of Q, if it tells one (``true_pose(q)``).

    Returns:
        (the poses, shape (len(Q), 12), or None; a warning when ``true_pose`` failed or
        returned something unusable: the run is kept, without true errors).
    """
    true_pose = getattr(plant, "true_pose", None)
    if not callable(true_pose) or not len(Q):
        return None, []
    try:
        truth = checks.real_array("true_pose", [true_pose(q.copy()) for q in Q])
    except Exception as exc:  # the caller's plant; the tracking itself is not lost
        why = f"{type(exc).__name__}: {' '.join(str(exc).split())[:80]}"
    else:
        if truth.shape == (len(Q), 3):  # a position-only sensor's truth
            truth = np.hstack((np.tile(np.eye(3).ravel(), (len(Q), 1)), truth))
        if truth.shape == (len(Q), 12) and np.isfinite(truth).all():
            return truth, []
        why = f"shape {truth.shape[1:]} or non-finite entries; a pose12 (12,) is needed"
    name = type(plant).__name__
    return None, [f"{name}.true_pose failed ({why}): the true errors are left out"]


def assemble(run: Run, out: Outcome, status: str, wall: float) -> TrackResult:
    """A :class:`TrackResult` from a run's outcome: errors, truth, metadata, warnings."""
    robot, plant, solver, schedule = run.robot, run.plant, run.solver, run.schedule
    done = len(out.Q)
    T = run.targets[:done].copy()  # the caller may refill its array for the next run
    plant_params = plant.params() if hasattr(plant, "params") else {"type": type(plant).__name__}
    true_pe, true_oe = np.zeros(0), np.zeros(0)
    truth, truth_fault = true_poses(plant, out.Q)
    if truth is not None:
        true_pe, true_oe = position_error(T, truth), orientation_error(T, truth)
    oe = orientation_error(T, out.M) if done else np.zeros(0)
    ofe = frobenius_orientation_error(T, out.M)
    if out.position_only:  # the readings had no rotation: there is no orientation error to tell
        oe, ofe, true_oe = np.full_like(oe, np.nan), np.full_like(ofe, np.nan), true_oe * np.nan
    meta = {"versions": package_versions(), "joint_limits": run.joint_limits}
    if not run.guards.off:  # what the guards set changed of the run
        meta["guards"] = run.guards.settings()
    result = TrackResult(
        s=run.s[:done].copy(),
        targets=T,
        q=out.Q,
        measured=out.M,
        position_error=position_error(T, out.M),
        orientation_error=oe,
        orientation_error_frobenius=ofe,
        iterations=np.array(run.counts[:done], dtype=int),
        diagnostics=out.diagnostics,
        q0=run.q0.copy(),
        measurements=out.measurements,
        dropped=out.dropped,
        status=status,
        solver=solver.name,
        solver_params=solver.params(),
        robot=robot_info(robot),
        plant=plant_params,
        schedule=schedule.to_dict() if isinstance(schedule, Schedule) else {},
        wall_time=wall,
        meta=meta,
        true_position_error=true_pe,
        true_orientation_error=true_oe,
        iteration_q=out.iteration_q,
        iteration_measured=out.iteration_measured,
    )
    result.warnings = run_warnings(result, (robot.lower, robot.upper)) + truth_fault
    free = rangeless_joints(robot) if run.joint_limits == "clamp" else []
    if free:
        result.warnings.append(
            f"joints {', '.join(free)} have no range in the URDF (lower >= upper): not clamped"
        )
    where = robot.outside_limits(run.q0) if run.joint_limits == "clamp" else None
    if where is not None:  # the arm jumped into them at the first command
        result.warnings.append(
            f"q0 is outside the joint limits: {where}; the first command was clamped into them"
        )
    return result


def run_one(
    run: Run, *, progress: bool = False, lockstep: bool = True, view: Any = None
) -> TrackResult:
    """A prepared run in the compiled lane when it can, else the generic lane."""
    from fpik_pin.tracking import fast

    if lockstep and fast.fusable(run):
        return fast.track_compiled([run], progress=progress, view=view)[0]
    return drive([run], GenericLane(run, view), progress=progress)[0]


def track(
    robot: Robot,
    plant: Plant,
    targets: np.ndarray,
    q0: np.ndarray,
    solver: Solver | None = None,
    schedule: Schedule | Callable[[int], int] = PAPER_SCHEDULE,
    *,
    s: np.ndarray | None = None,
    progress: bool = False,
    joint_limits: JointLimits = "clamp",
    record: Record = "grid",
    view: Any = None,
    max_step: Any = None,
    max_lost: int | None = None,
    repeated: str = "accept",
    max_innovation: float | None = None,
    max_position_error: float | None = None,
    max_orientation_error: float | None = None,
    max_model_residual: float | None = None,
) -> TrackResult:
    """Tracks a trajectory of target poses with measured-pose feedback.

    Args:
        robot: The nominal model (the only model the solver sees).
        plant: The real arm as a sensor.
        targets: Target poses x^N over the grid of s, pose12 rows, shape (K, 12).
        q0: Start configuration, shape (nq,); its measured pose need not equal targets[0].
        solver: Default: the paper's :class:`~fpik_pin.solvers.FPISolver`.
        schedule: Iterations per grid point; default the paper's 60 × 10 then 10.
        s: Grid values, shape (K,); default 0, 1e-3, 2e-3, ... (the paper's resolution).
        progress: Show a tqdm progress bar over the grid points (on a terminal only).
        joint_limits: ``"clamp"`` (default, safe for a real arm): every proposed q is clamped
            into the nominal model's joint limits before it is commanded (continuous joints,
            and joints whose URDF range is empty, lower >= upper, have none and are left
            free; the result warns about the latter; q0 is taken as given). The finite and
            divergence checks judge the proposal before clamping. ``"ignore"``: the paper's
            driver, q is whatever the solver proposes (``fpik paper`` uses it).
        record: ``"grid"`` (the q and measurement of each grid point) or ``"iterations"``:
            also every accepted measurement with its q (``iteration_q``,
            ``iteration_measured``), e.g. as calibration data.
        view: Told the run's (q, target, measured) as it goes, e.g. a
            :class:`fpik_pin.viz.stream.LiveView`: after every reading in the generic lane,
            at every grid point in the compiled lane (which a view does not slow down).
        max_step: None (default), or the largest change of a joint between two consecutive
            iterations' commands [rad or m], one number or one per joint.
        max_lost: None (default), or how many readings in a row the plant may lose; the one
            after stops the run.
        repeated: ``"accept"`` (default) or ``"drop"``: a reading equal, bit for bit, to the
            last accepted one although the command moved is lost.
        max_innovation: None (default), or a distance [m] beyond a link-length bound on the
            tool's move that a reading's position may jump; farther, it is lost.
        max_position_error: None (default), or a bound [m] on the tracking error of every
            accepted reading against its iteration's target; beyond it the run stops.
        max_orientation_error: The same [rad], on the rotation's angle (< π).
        max_model_residual: None (default), or a bound [m] on an accepted reading's distance
            from the nominal model's tool position at its q (a sensor that drifted or
            slipped); beyond it the run stops.

            These are the :class:`~fpik_pin.tracking.online.Tracker`'s guards, each off by
            default (their rules in full: :func:`fpik_pin.tracking.guards.check_guards`), for
            a plant that is a real sensor. A run with any of them set takes the generic lane
            (the compiled one has none): on a model plant its numbers then match the compiled
            lane's to rounding, not bit for bit.

    Returns:
        The result. A run whose step turns non-finite or diverges stops there, keeps the grid
        points already tracked and says why in ``status``; ``q`` never contains NaN. So does
        a run a watchdog stops (``max_lost``, ``max_position_error``,
        ``max_orientation_error``, ``max_model_residual``): its status starts
        ``"watchdog at grid point k: "``.

    Raises:
        PoseError: Targets of the wrong shape, non-finite or not rotations.
        ConfigurationError: Bad q0, or a plant of another size.
        ParameterError: A bad schedule, s (K finite values, strictly increasing), solver,
            joint_limits, record, progress or guard.
    """
    from fpik_pin.tracking.online import check_view

    progress = checks.flag("progress", progress)
    view = check_view(view)  # the compiled lane tells it too
    guards = {
        "max_step": max_step,
        "max_lost": max_lost,
        "repeated": repeated,
        "max_innovation": max_innovation,
        "max_position_error": max_position_error,
        "max_orientation_error": max_orientation_error,
        "max_model_residual": max_model_residual,
    }
    run = prepare(
        robot, plant, targets, q0, solver, schedule, s, joint_limits, record, guards=guards
    )
    return run_one(run, progress=progress, view=view)


def track_open_loop(
    robot: Robot,
    plant: Plant,
    targets: np.ndarray,
    q0: np.ndarray,
    solver: Solver | None = None,
    schedule: Schedule | Callable[[int], int] = PAPER_SCHEDULE,
    **kwargs: Any,
) -> TrackResult:
    """IK on the nominal model alone (no feedback), then evaluated on the real arm.

    What the model error costs: the trajectory is solved with the nominal model as its own
    plant (default solver: pseudoinverse), and the answers q are measured once each on
    ``plant``. ``measurements`` counts only those K readings of the real arm.

    Raises:
        ParameterError: A guard that judges readings (any but ``max_step``, which bounds the
            commands and is taken): the IK reads no sensor, so it would never act.
    """
    given = {name: kwargs[name] for name in Guards._fields if name in kwargs}
    reading_guards = [
        name for name in check_guards(robot, **given).settings() if name != "max_step"
    ]
    if reading_guards:
        raise ParameterError(
            f"track_open_loop takes no reading guard ({', '.join(reading_guards)} given): its "
            "IK runs on the nominal model and reads no sensor; of the guards only max_step "
            "applies (use track for a guarded run on the real arm)"
        )
    solver = solver if solver is not None else PseudoinverseSolver()
    result = track(robot, ModelPlant(robot), targets, q0, solver, schedule, **kwargs)
    reader = Reader(plant)
    measured = []
    for q in result.q:
        f = reader.read(q)
        measured.append(np.full(12, np.nan) if f is None else f)
    M = np.array(measured).reshape(len(result.q), 12)
    result.measured = M
    result.position_error = position_error(result.targets, M)
    result.orientation_error = orientation_error(result.targets, M) if len(M) else np.zeros(0)
    result.orientation_error_frobenius = frobenius_orientation_error(result.targets, M)
    result.true_position_error = result.true_orientation_error = np.zeros(0)
    truth, truth_fault = true_poses(plant, result.q)
    if truth is not None:
        result.true_position_error = position_error(result.targets, truth)
        result.true_orientation_error = orientation_error(result.targets, truth)
    if reader.position_only:  # as in track: the readings had no rotation to judge
        for name in ("orientation_error", "orientation_error_frobenius", "true_orientation_error"):
            setattr(result, name, np.full_like(getattr(result, name), np.nan))
    result.measurements = reader.measurements
    result.dropped = reader.dropped
    result.solver = f"open-loop-{solver.name}"
    result.plant = plant.params() if hasattr(plant, "params") else {"type": type(plant).__name__}
    result.warnings = run_warnings(result, (robot.lower, robot.upper)) + truth_fault
    return result


__all__ = [
    "GenericLane",
    "Lane",
    "Outcome",
    "assemble",
    "drive",
    "iterate_point",
    "run_one",
    "track",
    "track_open_loop",
]
