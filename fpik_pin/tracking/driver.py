"""The tracking driver: a grid of targets, internal iterations, one measurement per iteration.

The paper (Section 4.1) maps a Cartesian trajectory x^N(s) on a grid of s to joint positions:
at each grid point the solver iterates, warm-started from the previous grid point's answer, and
every iteration reads the real arm's pose once. :func:`track` does exactly that.

One loop (:func:`drive`) owns the grid, the schedule, the stop statuses, the progress bar and the
result assembly. What one iteration is comes from a lane: the generic lane (any solver, any
plant: ``solver.step``, then ``plant.measure``, here) or the compiled lane
(:mod:`fpik_pin.tracking.fast`: a solver's compiled kernel on a plant that measures by the
model's forward kinematics, one run or many in lockstep). Both judge a proposal by the same
rule, :func:`fpik_pin.kernels.common.commit_rule`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any, Literal, NamedTuple, Protocol

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import ConfigurationError, MeasurementError, ParameterError
from fpik_pin.kernels.common import DIVERGED_Q, NON_FINITE, commit_proposal
from fpik_pin.metrics import run_warnings
from fpik_pin.plant import ModelPlant, Plant
from fpik_pin.pose import (
    check_pose_array,
    frobenius_orientation_error,
    orientation_error,
    position_error,
)
from fpik_pin.robot import Robot
from fpik_pin.solvers import PseudoinverseSolver, Solver
from fpik_pin.tracking.result import TrackResult, package_versions, robot_info
from fpik_pin.tracking.schedule import PAPER_SCHEDULE, Schedule, iteration_counts
from fpik_pin.tracking.sensor import Reader, first_reading

#: What the driver does with joint limits: nothing (the paper), or clamp each proposed q.
JointLimits = Literal["ignore", "clamp"]
JOINT_LIMITS: tuple[str, ...] = ("ignore", "clamp")
#: What a run keeps: the grid points (q, measured), or also every iteration's pair.
Record = Literal["grid", "iterations"]
RECORDS: tuple[str, ...] = ("grid", "iterations")


class Run(NamedTuple):
    """One tracking run's inputs, checked, with the solver reset at q0 (see :func:`prepare`)."""

    robot: Robot
    plant: Plant
    solver: Solver
    targets: np.ndarray
    q0: np.ndarray
    s: np.ndarray
    schedule: Schedule | Callable[[int], int]
    counts: list[int]
    joint_limits: str
    limits: np.ndarray  # (lower, upper) concatenated, shape (2 nq,)
    record: str = "grid"


def check_robot(robot: Any) -> None:
    """Raises ParameterError unless ``robot`` is a :class:`~fpik_pin.robot.Robot`."""
    if not isinstance(robot, Robot):
        raise ParameterError(f"robot must be a fpik_pin Robot, got {type(robot).__name__}")


def check_inputs(robot: Robot, plant: Plant, q0: np.ndarray) -> np.ndarray:
    """q0 checked against the nominal model and the plant's size (a copy).

    Raises:
        ParameterError: ``robot`` is not a Robot.
        ConfigurationError: A bad q0, a plant without ``measure``, or of another size.
    """
    check_robot(robot)
    if not callable(getattr(plant, "measure", None)):
        raise ConfigurationError(
            f"plant must have a measure(q) method (the Plant protocol), got {type(plant).__name__}"
        )
    q0 = robot.check_q(q0)
    nq = getattr(plant, "nq", None)
    if isinstance(nq, bool) or nq != robot.nq:
        raise ConfigurationError(
            f"plant has nq = {nq!r}, the nominal robot {robot.name} has nq = {robot.nq}"
        )
    return q0.copy()


def rangeless_joints(robot: Robot) -> list[str]:
    """Joints whose URDF range is empty (lower >= upper): clamping leaves them free.

    A URDF ``<limit>`` without lower/upper reads as [0, 0]; clamping into it would freeze the
    joint, so such a joint is treated like a continuous one (no limit) and runs say so.
    """
    ranges = zip(robot.joint_names, robot.lower, robot.upper, strict=True)
    return [name for name, lo, hi in ranges if lo >= hi]


def check_joint_limits(mode: str, robot: Robot) -> np.ndarray:
    """The (lower, upper) limits a run clamps into, checked for ``mode``, shape (2 nq,).

    Joints without a range (continuous, or lower >= upper: see :func:`rangeless_joints`)
    get (-inf, inf).

    Raises:
        ParameterError: An unknown mode.
    """
    check_robot(robot)
    checks.choice("joint_limits", mode, JOINT_LIMITS)
    lower, upper = np.array(robot.lower, dtype=float), np.array(robot.upper, dtype=float)
    free = lower >= upper
    lower[free], upper[free] = -np.inf, np.inf
    return np.ascontiguousarray(np.concatenate((lower, upper)), dtype=float)


def prepare(
    robot: Robot,
    plant: Plant,
    targets: np.ndarray,
    q0: np.ndarray,
    solver: Solver | None,
    schedule: Schedule | Callable[[int], int],
    s: np.ndarray | None,
    joint_limits: str = "clamp",
    record: str = "grid",
    *,
    checked: dict[int, np.ndarray] | None = None,
) -> Run:
    """:func:`track`'s inputs checked, defaults filled in, the solver reset at q0.

    ``checked`` maps ``id(targets)`` to an already validated copy: runs that share one
    targets array (a Monte-Carlo over model errors) check it once.
    """
    from fpik_pin.solvers import FPISolver

    limits = check_joint_limits(joint_limits, robot)
    checks.choice("record", record, RECORDS)
    if checked is None:
        targets = check_pose_array(targets, "targets")
    else:
        if id(targets) not in checked:
            checked[id(targets)] = check_pose_array(targets, "targets")
        targets = checked[id(targets)]
    q = check_inputs(robot, plant, q0)
    K = len(targets)
    s = np.arange(K) * 1e-3 if s is None else check_grid(s, K)
    counts = iteration_counts(schedule, K)
    solver = solver if solver is not None else FPISolver()
    if not isinstance(solver, Solver):
        raise ParameterError(f"solver must be a fpik_pin Solver, got {type(solver).__name__}")
    solver.reset(robot, q)
    return Run(robot, plant, solver, targets, q, s, schedule, counts, joint_limits, limits, record)


def check_grid(s: Any, K: int) -> np.ndarray:
    """The grid values s checked: K finite real numbers, strictly increasing (a copy).

    The rule of trajectory files: a grid point is a later point of the path.

    Raises:
        ParameterError: Another shape or dtype, a non-finite entry, or a step that is not
            forward.
    """
    s = checks.real_array("s", s).copy()
    if s.shape != (K,) or not np.all(np.isfinite(s)):
        raise ParameterError(f"s must be finite with shape ({K},), got shape {s.shape}")
    steps = np.diff(s)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise ParameterError(
            f"s must increase strictly: s[{k}] = {float(s[k])!r} is not greater than "
            f"s[{k - 1}] = {float(s[k - 1])!r}"
        )
    return s


def commanded(proposal: Any, q: np.ndarray, run: Run) -> tuple[np.ndarray, int, float]:
    """Point IK's commit: (the q to command, OK or why not, the step's norm).

    The rule is the compiled lane's (:func:`fpik_pin.kernels.common.commit_rule`).
    """
    prop = np.ascontiguousarray(proposal, dtype=float)
    if prop.shape != q.shape:
        raise ConfigurationError(
            f"solver {run.solver.name} proposed a q of shape {prop.shape}; expected {q.shape}"
        )
    out = np.empty_like(q)
    code, norm = commit_proposal(prop, q, run.limits, run.joint_limits == "clamp", out)
    return out, code, norm


def stop_status(code: int, k: int | None = None) -> str:
    """A run's status for a proposal that was not commanded (at grid point k, if given)."""
    where = "" if k is None else f" at grid point {k}"
    if code == NON_FINITE:
        return f"non-finite step{where}"
    return f"diverged{where}: |q| > {DIVERGED_Q:g}"


class Outcome(NamedTuple):
    """What a lane hands back for one run."""

    Q: np.ndarray
    M: np.ndarray
    diagnostics: dict[str, np.ndarray]
    measurements: int
    dropped: int
    iteration_q: np.ndarray
    iteration_measured: np.ndarray
    position_only: bool = False


class Lane(Protocol):
    """One way of making iterations: see :class:`GenericLane` and the compiled lane."""

    def live(self) -> bool:
        """Whether any run is still going."""
        ...

    def iterate(self, i: int, k: int) -> list[tuple[int, str]]:
        """Iteration i (at grid point k) of every live run: the runs that stopped, and why."""
        ...

    def record(self, k: int) -> None:
        """Grid point k is done: keep every live run's q and measured pose."""
        ...

    def outcome(self, b: int) -> Outcome:
        """Run b's recorded arrays, diagnostics and counts."""
        ...


class GenericLane:
    """Any solver, any plant, one run: an online Tracker fed by ``plant.measure``."""

    def __init__(self, run: Run, view: Any = None):
        from fpik_pin.tracking.online import Tracker

        self.run = run
        self.reader = Reader(run.plant)
        f0 = first_reading(self.reader, run.q0)
        self.tracker = Tracker(
            run.robot,
            run.solver,
            joint_limits=run.joint_limits,
            record=run.record == "iterations",
            view=view,
        )
        self.tracker.position_only = self.reader.position_only
        self.tracker.start(run.q0.copy(), f0)  # the solver was reset at q0 by prepare()
        self.going = True
        self.Q: list[np.ndarray] = []
        self.M: list[np.ndarray] = []
        self.infos: list[dict[str, float]] = []

    def live(self) -> bool:
        """See :meth:`Lane.live`."""
        return self.going

    def iterate(self, i: int, k: int) -> list[tuple[int, str]]:
        """See :meth:`Lane.iterate`."""
        from fpik_pin.tracking.online import StepRejectedError

        tracker = self.tracker
        try:
            command = tracker.step(self.run.targets[k], checked=True)
        except StepRejectedError as exc:
            self.going = False
            return [(0, stop_status(exc.code, k))]
        self.infos.append({**tracker.last_info, "grid_index": k})
        try:
            f_new = self.reader.read(command)
        except MeasurementError as exc:  # a plant fault: keep what was tracked, say why
            self.going = False
            return [(0, f"plant fault at grid point {k}: {exc}")]
        tracker.observe(f_new)  # a lost reading keeps the last measured state
        return []

    def record(self, k: int) -> None:
        """See :meth:`Lane.record`."""
        self.Q.append(self.tracker.q.copy())
        self.M.append(self.tracker.measured.copy())

    def outcome(self, b: int) -> Outcome:
        """See :meth:`Lane.outcome`."""
        n, done = self.run.robot.nq, len(self.Q)
        # step_norm and grid_index exist even when no step was taken, as in the compiled lane.
        keys = dict.fromkeys(("step_norm", "grid_index", *(k for i in self.infos for k in i)))
        diagnostics = {
            key: np.array([info.get(key, np.nan) for info in self.infos], dtype=float)
            for key in keys
        }
        iq, im = self.tracker.history
        return Outcome(
            np.array(self.Q).reshape(done, n),
            np.array(self.M).reshape(done, 12),
            diagnostics,
            self.reader.measurements,
            self.reader.dropped,
            iq,
            im,
            self.reader.position_only,
        )


def drive(runs: Sequence[Run], lane: Lane, *, progress: bool = False) -> list[TrackResult]:
    """The one tracking loop: the grid, the schedule, stop statuses, results.

    The runs share the grid size and the iteration counts (one run, or a lockstep group).
    """
    first = runs[0]
    counts, K = first.counts, len(first.counts)
    status = ["ok"] * len(runs)
    bar = None
    if progress:
        from tqdm import tqdm

        # disable=None: a bar on a terminal only, never in a log file.
        bar = tqdm(
            total=K, desc=f"track ({first.solver.name})", unit="pt", leave=False, disable=None
        )
    t0 = time.perf_counter()
    i = 0
    iterate, live = lane.iterate, lane.live  # bound once: this is the hot loop
    for k in range(K):
        for _ in range(counts[k]):
            for b, why in iterate(i, k):
                status[b] = why
            if not live():
                break
            i += 1
        if not lane.live():
            break
        lane.record(k)
        if bar is not None:
            bar.update(1)
    wall = (time.perf_counter() - t0) / len(runs)
    if bar is not None:
        bar.close()
    return [assemble(run, lane.outcome(b), status[b], wall) for b, run in enumerate(runs)]


def assemble(run: Run, out: Outcome, status: str, wall: float) -> TrackResult:
    """A :class:`TrackResult` from a run's outcome: errors, truth, metadata, warnings."""
    robot, plant, solver, schedule = run.robot, run.plant, run.solver, run.schedule
    done = len(out.Q)
    T = run.targets[:done]
    plant_params = plant.params() if hasattr(plant, "params") else {"type": type(plant).__name__}
    true_pose = getattr(plant, "true_pose", None)
    true_pe, true_oe = np.zeros(0), np.zeros(0)
    if callable(true_pose) and done:
        truth = np.array([true_pose(q) for q in out.Q]).reshape(done, -1)
        if truth.shape[1] == 3:  # a position-only sensor's truth
            truth = np.hstack((np.tile(np.eye(3).ravel(), (done, 1)), truth))
        true_pe, true_oe = position_error(T, truth), orientation_error(T, truth)
    oe = orientation_error(T, out.M) if done else np.zeros(0)
    ofe = frobenius_orientation_error(T, out.M)
    if out.position_only:  # the readings had no rotation: there is no orientation error to tell
        oe, ofe, true_oe = np.full_like(oe, np.nan), np.full_like(ofe, np.nan), true_oe * np.nan
    result = TrackResult(
        s=run.s[:done],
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
        meta={"versions": package_versions(), "joint_limits": run.joint_limits},
        true_position_error=true_pe,
        true_orientation_error=true_oe,
        iteration_q=out.iteration_q,
        iteration_measured=out.iteration_measured,
    )
    result.warnings = run_warnings(result, (robot.lower, robot.upper))
    free = rangeless_joints(robot) if run.joint_limits == "clamp" else []
    if free:
        result.warnings.append(
            f"joints {', '.join(free)} have no range in the URDF (lower >= upper): not clamped"
        )
    return result


def run_one(
    run: Run, *, progress: bool = False, lockstep: bool = True, view: Any = None
) -> TrackResult:
    """A prepared run in the compiled lane when it can (and no ``view``), else the generic lane."""
    from fpik_pin.tracking import fast

    if view is None and lockstep and fast.fusable(run):
        return fast.track_compiled([run], progress=progress)[0]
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
        view: Told every iteration's (q, target, measured), e.g. a
            :class:`fpik_pin.viz.stream.LiveView` (the run then takes the generic lane).

    Returns:
        The result. A run whose step turns non-finite or diverges stops there, keeps the grid
        points already tracked and says why in ``status``; ``q`` never contains NaN.

    Raises:
        PoseError: Targets of the wrong shape, non-finite or not rotations.
        ConfigurationError: Bad q0, or a plant of another size.
        ParameterError: A bad schedule, s (K finite values, strictly increasing), solver,
            joint_limits, record or progress.
    """
    progress = checks.flag("progress", progress)
    run = prepare(robot, plant, targets, q0, solver, schedule, s, joint_limits, record)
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
    """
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
    true_pose = getattr(plant, "true_pose", None)
    if callable(true_pose) and len(result.q):
        truth = np.array([true_pose(q) for q in result.q])
        result.true_position_error = position_error(result.targets, truth)
        result.true_orientation_error = orientation_error(result.targets, truth)
    result.measurements = reader.measurements
    result.dropped = reader.dropped
    result.solver = f"open-loop-{solver.name}"
    result.plant = plant.params() if hasattr(plant, "params") else {"type": type(plant).__name__}
    result.warnings = run_warnings(result, (robot.lower, robot.upper))
    return result


__all__ = [
    "DIVERGED_Q",
    "JOINT_LIMITS",
    "RECORDS",
    "GenericLane",
    "Lane",
    "Outcome",
    "Run",
    "assemble",
    "check_grid",
    "check_inputs",
    "check_joint_limits",
    "check_robot",
    "commanded",
    "drive",
    "prepare",
    "rangeless_joints",
    "run_one",
    "stop_status",
    "track",
    "track_open_loop",
]
