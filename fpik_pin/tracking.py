"""The tracking driver: a grid of targets, internal iterations, one measurement per iteration.

The paper (Section 4.1) maps a Cartesian trajectory x^N(s) on a grid of s to joint positions:
at each grid point the solver iterates, warm-started from the previous grid point's answer, and
every iteration reads the real arm's pose once. :func:`track` does exactly that and returns a
:class:`TrackResult`; :func:`solve` is the single-target version (point IK).
"""

from __future__ import annotations

import functools
import json
import math
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np

from fpik_pin import _kernels, atomic
from fpik_pin.exceptions import (
    ConfigurationError,
    MeasurementError,
    ParameterError,
    ResultFileError,
)
from fpik_pin.plant import ModelPlant, Plant
from fpik_pin.pose import (
    check_pose12,
    check_pose_array,
    frobenius_orientation_error,
    orientation_error,
    position_error,
)
from fpik_pin.robot import Robot
from fpik_pin.solvers import PseudoinverseSolver, Solver

#: A measured rotation further than this from orthonormal (max |RᵀR - I|) is a dropped reading.
MEASURED_ROTATION_TOL = 1e-3
#: A joint coordinate beyond this magnitude [rad or m] means the iteration diverged.
DIVERGED_Q = 1e4
#: What the driver does with joint limits: nothing (the paper), or clamp each proposed q.
JointLimits = Literal["ignore", "clamp"]
JOINT_LIMITS: tuple[str, ...] = ("ignore", "clamp")


@dataclass(frozen=True)
class Schedule:
    """How many internal iterations each grid point gets.

    The paper (Section 3): 60 at the first 10 grid points, then 10.

    Attributes:
        first: Iterations at each of the first ``first_points`` grid points.
        first_points: How many grid points get ``first``.
        rest: Iterations at every later grid point.
    """

    first: int = 60
    first_points: int = 10
    rest: int = 10

    def __post_init__(self):
        for name in ("first", "first_points", "rest"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < (
                0 if name == "first_points" else 1
            ):
                raise ParameterError(f"schedule {name} must be an integer >= 1, got {value!r}")

    def __call__(self, k: int) -> int:
        """Iterations at grid point k."""
        return self.first if k < self.first_points else self.rest

    def to_dict(self) -> dict[str, int]:
        """For result metadata."""
        return {
            "first": int(self.first),
            "first_points": int(self.first_points),
            "rest": int(self.rest),
        }


PAPER_SCHEDULE = Schedule()


@dataclass
class TrackResult:
    """The outcome of :func:`track`.

    Arrays cover the grid points completed (all of them unless ``status != "ok"``).

    Attributes:
        s: Grid parameter values, shape (K,).
        targets: Target poses x^N, pose12, shape (K, 12).
        q: Joint positions after each grid point's iterations [rad or m], shape (K, nq).
        measured: Measured pose f(q) at each q, pose12, shape (K, 12).
        position_error: |p_target - p_measured| [m], shape (K,).
        orientation_error: Geodesic angle of R_targetᵀ R_measured [rad], shape (K,).
        orientation_error_frobenius: The paper's norm of the 9 rotation entries' difference.
        iterations: Internal iterations used at each grid point, shape (K,).
        diagnostics: Per-iteration values (``step_norm``, solver-specific keys such as
            ``n_angle`` and ``abstract_angle``; ``grid_index`` maps them to grid points).
        q0: The start configuration.
        measurements: How many times the plant was read.
        dropped: Measurements lost (MeasurementError or non-finite readings).
        status: ``"ok"`` or why the run stopped early.
        solver: The solver's name. solver_params: its parameters.
        robot: Name, source, frame, nq and joint names of the nominal model.
        plant: The plant's description (when it offers ``params()``).
        schedule: The iteration schedule.
        wall_time: Seconds spent in the loop.
        meta: Free-form extra metadata (scenario name, package versions, ...).
        warnings: What a run with status "ok" may still hide (see :func:`run_warnings`):
            an error that grew far above its best value (a jump or a divergence the solver
            recovered from, or not), joints wound far from q0, a grid point's q beyond the
            nominal model's joint limits.
    """

    s: np.ndarray
    targets: np.ndarray
    q: np.ndarray
    measured: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    orientation_error_frobenius: np.ndarray
    iterations: np.ndarray
    diagnostics: dict[str, np.ndarray]
    q0: np.ndarray
    measurements: int
    dropped: int
    status: str
    solver: str
    solver_params: dict[str, Any]
    robot: dict[str, Any]
    plant: dict[str, Any] = field(default_factory=dict)
    schedule: dict[str, int] = field(default_factory=dict)
    wall_time: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    _ARRAYS = (
        "s",
        "targets",
        "q",
        "measured",
        "position_error",
        "orientation_error",
        "orientation_error_frobenius",
        "iterations",
        "q0",
    )
    _SCALARS = (
        "measurements",
        "dropped",
        "status",
        "solver",
        "solver_params",
        "robot",
        "plant",
        "schedule",
        "wall_time",
        "meta",
        "warnings",
    )

    @property
    def ok(self) -> bool:
        """True when every grid point was tracked without a numerical failure."""
        return self.status == "ok"

    @property
    def joint_steps(self) -> np.ndarray:
        """|q_k - q_(k-1)|_∞ per grid point [rad or m], shape (K,) (the first from q0)."""
        prev = np.vstack([self.q0[None, :], self.q[:-1]])
        return np.abs(self.q - prev).max(axis=1) if len(self.q) else np.zeros(0)

    def save(self, path: str | Path) -> Path:
        """Writes the result as ``.npz`` (arrays + JSON metadata), atomically.

        Returns:
            The path written.
        """
        path = Path(path)
        arrays = {name: getattr(self, name) for name in self._ARRAYS}
        arrays.update({f"diag_{k}": v for k, v in self.diagnostics.items()})
        meta = {name: getattr(self, name) for name in self._SCALARS}
        arrays["meta_json"] = np.array(json.dumps(meta, default=_json_default))
        with atomic.atomic_path(path) as tmp, tmp.open("wb") as fh:
            np.savez_compressed(fh, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> TrackResult:
        """Reads a result written by :meth:`save`.

        Raises:
            ResultFileError: Missing, truncated or not a TrackResult file.
        """
        path = Path(path)
        if not path.is_file():
            raise ResultFileError(f"result file {str(path)!r} does not exist")
        try:
            with np.load(path, allow_pickle=False) as data:
                missing = [n for n in (*cls._ARRAYS, "meta_json") if n not in data.files]
                if missing:
                    raise ResultFileError(
                        f"{str(path)!r} is not a fpik_pin result: missing {', '.join(missing)}"
                    )
                arrays = {n: np.array(data[n]) for n in cls._ARRAYS}
                diagnostics = {
                    n.removeprefix("diag_"): np.array(data[n])
                    for n in data.files
                    if n.startswith("diag_")
                }
                meta = json.loads(str(data["meta_json"]))
        except ResultFileError:
            raise
        except (
            OSError,
            ValueError,
            zipfile.BadZipFile,
            EOFError,
            KeyError,
            json.JSONDecodeError,
        ) as exc:
            raise ResultFileError(
                f"result file {str(path)!r} is unreadable or truncated: {exc}"
            ) from exc
        return cls(
            **arrays, diagnostics=diagnostics, **{k: meta[k] for k in cls._SCALARS if k in meta}
        )


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return str(obj)


def robot_info(robot: Robot) -> dict[str, Any]:
    """The nominal model's identity for result metadata."""
    return {
        "name": robot.name,
        "source": robot.source,
        "frame": robot.frame,
        "nq": robot.nq,
        "joint_names": list(robot.joint_names),
    }


class _Reader:
    """Reads the plant, counting measurements and turning faults into drops."""

    def __init__(self, plant: Plant):
        self.plant = plant
        self.measurements = 0
        self.dropped = 0

    def read(self, q: np.ndarray) -> np.ndarray | None:
        self.measurements += 1
        try:
            reading = self.plant.measure(q)
        except MeasurementError:
            self.dropped += 1
            return None
        except Exception as exc:  # a plant fault, not a lost reading: stop with a clear error
            first_line = (str(exc).splitlines() or [""])[0]
            raise MeasurementError(
                f"{type(self.plant).__name__}.measure raised {type(exc).__name__}: {first_line}"
            ) from exc
        try:
            f = np.asarray(reading, dtype=float)
        except (TypeError, ValueError) as exc:
            raise MeasurementError(
                f"plant returned {type(reading).__name__} {reading!r:.40}, not a numeric pose"
            ) from exc
        if f.shape != (12,) or not np.isfinite(f).all():
            if f.shape != (12,):
                raise MeasurementError(
                    f"plant returned shape {f.shape}; a pose12 of shape (12,) is needed"
                )
            self.dropped += 1
            return None
        if not _is_rotation(f[:9].tolist()):
            self.dropped += 1  # a reading whose rotation is not one is as good as lost
            return None
        return f


def _is_rotation(r: list[float]) -> bool:
    """Whether row-major 3×3 entries are a rotation (max |RᵀR - I| within tolerance, det > 0).

    Scalar arithmetic: it runs once per measurement, where numpy's per-call cost would
    dominate. The tolerance is :data:`MEASURED_ROTATION_TOL`.
    """
    a, b, c, d, e, f, g, h, i = r
    gram = (
        a * a + d * d + g * g - 1.0, b * b + e * e + h * h - 1.0, c * c + f * f + i * i - 1.0,
        a * b + d * e + g * h, a * c + d * f + g * i, b * c + e * f + h * i,
    )  # fmt: skip
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return max(map(abs, gram)) <= MEASURED_ROTATION_TOL and det > 0


def _collect(infos: list[dict[str, float]]) -> dict[str, np.ndarray]:
    """Per-iteration dicts to arrays; a key missing in an iteration is NaN there."""
    keys = dict.fromkeys(k for info in infos for k in info)
    return {k: np.array([info.get(k, math.nan) for info in infos], dtype=float) for k in keys}


def _check_inputs(robot: Robot, plant: Plant, q0: np.ndarray) -> np.ndarray:
    q0 = robot.check_q(q0)
    nq = getattr(plant, "nq", None)
    if nq != robot.nq:
        raise ConfigurationError(
            f"plant has nq = {nq}, the nominal robot {robot.name} has nq = {robot.nq}"
        )
    return q0.copy()


def _prepare(
    robot: Robot,
    plant: Plant,
    targets: np.ndarray,
    q0: np.ndarray,
    solver: Solver | None,
    schedule: Schedule | Callable[[int], int],
    s: np.ndarray | None,
    joint_limits: str = "ignore",
    *,
    checked: dict[int, np.ndarray] | None = None,
) -> _Run:
    """:func:`track`'s inputs checked, defaults filled in, the solver reset at q0.

    ``checked`` maps ``id(targets)`` to an already validated copy: runs that share one
    targets array (a Monte-Carlo over model errors) check it once.
    """
    from fpik_pin.solvers import FPISolver

    _check_joint_limits(joint_limits, robot)
    if checked is None:
        targets = check_pose_array(targets, "targets")
    else:
        if id(targets) not in checked:
            checked[id(targets)] = check_pose_array(targets, "targets")
        targets = checked[id(targets)]
    q = _check_inputs(robot, plant, q0)
    K = len(targets)
    s = np.arange(K) * 1e-3 if s is None else np.asarray(s, dtype=float)
    if s.shape != (K,) or not np.all(np.isfinite(s)):
        raise ParameterError(f"s must be finite with shape ({K},), got shape {s.shape}")
    solver = solver if solver is not None else FPISolver()
    solver.reset(robot, q)
    return _Run(robot, plant, solver, targets, q, s, schedule, joint_limits)


def _check_joint_limits(mode: str, robot: Robot) -> None:
    if mode not in JOINT_LIMITS:
        raise ParameterError(f"joint_limits {mode!r} is not one of: {', '.join(JOINT_LIMITS)}")
    if mode == "clamp":
        # A URDF <limit> without lower/upper reads as [0, 0]: clamping would freeze the joint.
        ranges = zip(robot.joint_names, robot.lower, robot.upper, strict=True)
        stuck = [name for name, lo, hi in ranges if lo >= hi]
        if stuck:
            raise ParameterError(
                f"joint_limits='clamp' needs a range for every joint; {', '.join(stuck)} "
                "of the URDF have lower >= upper (a <limit> without lower/upper reads as 0, 0)"
            )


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
    joint_limits: JointLimits = "ignore",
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
        progress: Show a tqdm progress bar over the grid points.
        joint_limits: ``"ignore"`` (the paper: q is whatever the solver proposes) or
            ``"clamp"``: every proposed q is clamped into the nominal model's joint limits
            before it is commanded (continuous joints have none; q0 is taken as given).
            The finite and divergence checks judge the proposal before clamping. Not the
            paper's method: an option for real arms.

    Returns:
        The result. A run whose step turns non-finite or diverges stops there, keeps the grid
        points already tracked and says why in ``status``; ``q`` never contains NaN.

    Raises:
        PoseError: Targets of the wrong shape, non-finite or not rotations.
        ConfigurationError: Bad q0, or a plant of another size.
    """
    run = _prepare(robot, plant, targets, q0, solver, schedule, s, joint_limits)
    if _fusable(run):
        return _track_fused([run], progress=progress)[0]
    return _track_generic(run, progress=progress)


#: Why a solver's proposal is not commanded (see :func:`_commanded`).
_NON_FINITE, _DIVERGED = "non-finite", "diverged"


def _commanded(proposal: np.ndarray, robot: Robot, clamp: bool) -> tuple[np.ndarray, str]:
    """The q to command for a solver's proposal, and ``""`` or why there is none.

    The checks judge the proposal itself, before any clamping into the joint limits, so a
    blown-up step is reported rather than pinned to a limit (the fused kernel does the same).
    """
    q_new = np.asarray(proposal, dtype=float)
    if not np.isfinite(q_new).all():
        return q_new, _NON_FINITE
    if abs(q_new).max() > DIVERGED_Q:
        return q_new, _DIVERGED
    return (np.clip(q_new, robot.lower, robot.upper) if clamp else q_new), ""


def _failure_status(failure: str, k: int | None = None) -> str:
    """A run's status for a proposal that was not commanded (at grid point k, if given)."""
    where = "" if k is None else f" at grid point {k}"
    if failure == _NON_FINITE:
        return f"non-finite step{where}"
    return f"diverged{where}: |q| > {DIVERGED_Q:g}"


def _track_generic(run: _Run, *, progress: bool = False) -> TrackResult:
    """:func:`track`'s loop for any plant and solver: ``solver.step``, then ``plant.measure``."""
    robot, plant, solver, schedule = run.robot, run.plant, run.solver, run.schedule
    targets, q = run.targets, run.q0.copy()
    clamp = run.joint_limits == "clamp"
    K = len(targets)
    reader = _Reader(plant)
    f = reader.read(q)
    if f is None:
        raise MeasurementError("the first measurement (at q0) failed; cannot start")
    Q, M, iters = [], [], []
    infos: list[dict[str, float]] = []
    status = "ok"
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=K, desc=f"track ({solver.name})", unit="pt", leave=False)
    t0 = time.perf_counter()
    for k in range(K):
        n_it = int(schedule(k))
        for _ in range(n_it):
            result = solver.step(robot, q, f, targets[k])
            q_new, failure = _commanded(result.q, robot, clamp)
            if failure:
                status = _failure_status(failure, k)
                break
            infos.append(
                {**result.info, "step_norm": float(np.linalg.norm(q_new - q)), "grid_index": k}
            )
            try:
                f_new = reader.read(q_new)
            except MeasurementError as exc:  # a plant fault: keep what was tracked, say why
                status = f"plant fault at grid point {k}: {exc}"
                break
            if f_new is not None:  # a lost reading keeps the last measured state
                q, f = q_new, f_new
        if status != "ok":
            break
        Q.append(q.copy())
        M.append(f.copy())
        iters.append(n_it)
        if bar is not None:
            bar.update(1)
    wall = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    done = len(Q)
    Qa = np.array(Q).reshape(done, robot.nq)
    Ma = np.array(M).reshape(done, 12)
    return _result(
        run, Qa, Ma, iters, _collect(infos), reader.measurements, reader.dropped, status, wall
    )


class _Run(NamedTuple):
    """One tracking run's inputs, checked, with the solver reset at q0 (see :func:`_prepare`)."""

    robot: Robot
    plant: Plant
    solver: Solver
    targets: np.ndarray
    q0: np.ndarray
    s: np.ndarray
    schedule: Schedule | Callable[[int], int]
    joint_limits: str = "ignore"


def _fusable(run: _Run) -> bool:
    """Whether the fused loop runs this: the generic loop's numbers, to rounding.

    It applies to the FPI (not a subclass with its own ``step``) on a noise-free
    :class:`ModelPlant` (not a subclass with its own ``measure``), for a nominal robot
    without continuous joints.
    """
    from fpik_pin.solvers import FPISolver

    plant = run.plant
    return (
        type(run.solver).step is FPISolver.step
        and not run.robot._has_continuous
        and isinstance(plant, ModelPlant)
        and plant._measures_by_fk
    )


def _track_fused(
    runs: Sequence[_Run], *, progress: bool = False, stacklevel: int = 3
) -> list[TrackResult]:
    """:func:`track` for FPI runs on model plants (see :func:`_fusable`), one or many at once.

    The runs share nq, the number of grid points and the schedule. Each iteration is one call
    of :func:`fpik_pin._kernels.fused_step` (compiled; without numba its numpy version) that
    makes the step of every run, reading Pinocchio's results in place; then every plant's
    ``forwardKinematics`` (the measurement) and every nominal model's
    ``computeJointJacobians``, each routine for all runs back to back. Both frame poses are
    composed in the kernel from the parent joint's placement and the frame's offset, so the
    measured pose can differ from :meth:`ModelPlant.measure` (Pinocchio's
    ``updateFramePlacement``) in the last bit. A run's numbers do not depend on the other
    runs of its group: a run alone and in a group are bit-identical.
    """
    B, first = len(runs), runs[0]
    n, K = first.robot.nq, len(first.targets)
    counts = [int(first.schedule(k)) for k in range(K)]
    total = sum(counts)
    at, width = _kernels.fused_layout(n, K, total)
    W = np.zeros((B, width))
    tab = np.zeros((B, _kernels.TAB_WIDTH), dtype=np.int64)
    tab[:, _kernels.T_N] = n
    fields = _kernels.FUSED_FIELDS
    tab[:, _kernels.T_Q : _kernels.T_Q + len(fields)] = [at[name] for name in fields]
    buffers, plants, nominals = [], [], []
    for b, run in enumerate(runs):
        nominal = run.robot.kinematics_buffers()
        real = run.plant._fast_kinematics()
        w = W[b]
        w[0] = 1.0
        q = w[at["q"] : at["q"] + n]
        q[:] = run.q0
        w[at["offset"] : at["offset"] + 12] = nominal.offset
        w[at["plant_offset"] : at["plant_offset"] + 12] = real.offset
        w[at["par"] : at["st"]] = run.solver._par
        w[at["st"] : at["xm"]] = run.solver._st
        w[at["targets"] : at["q_rec"]] = run.targets.reshape(-1)
        w[at["limits"] : at["limits"] + 2 * n] = np.concatenate((run.robot.lower, run.robot.upper))
        tab[b, _kernels.T_CLAMP] = run.joint_limits == "clamp"
        arrays = (nominal.J, nominal.joint_R, nominal.joint_p, real.joint_R, real.joint_p)
        for column, array in enumerate(arrays, start=_kernels.T_J):
            if not (array.flags.f_contiguous and array.dtype == np.float64):
                raise RuntimeError("Pinocchio's arrays are not column-major float64 memory")
            tab[b, column] = array.ctypes.data
        buffers.append((nominal, real))  # keeps the Pinocchio data behind the addresses
        plants.append((real.forward, q))
        nominals.append((nominal.jacobians, q))
    status = ["ok"] * B
    iterations = [total] * B
    done = [K] * B
    if _kernels.fused_step is not None:
        step, record = _kernels.fused_step, _kernels.fused_record
    else:  # no numba: the same loop, the numpy kernel on views of the same arrays
        views = [
            (nom.J, nom.joint_R, nom.joint_p, real.joint_R, real.joint_p) for nom, real in buffers
        ]
        step = functools.partial(_kernels.fused_step_numpy, views=views)
        record = functools.partial(_kernels.fused_record_numpy, views=views)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=K, desc=f"track ({first.solver.name})", unit="pt", leave=False)
    t0 = time.perf_counter()
    live_plants, live_nominals = plants, nominals
    # All plants' calls, then all nominal models': each Pinocchio routine runs back to back.
    for forward, q in live_plants:
        forward(q)
    for jacobians, q in live_nominals:
        jacobians(q)
    i = 0
    for k in range(K):
        for _ in range(counts[k]):
            if step(tab, W, i, k):
                for b in range(B):
                    if status[b] == "ok" and W[b, 0] == 0.0:
                        iterations[b], done[b] = i, k
                        failure = _NON_FINITE if W[b, 1] == _kernels.NON_FINITE else _DIVERGED
                        status[b] = _failure_status(failure, k)
                live = [b for b in range(B) if W[b, 0] != 0.0]
                live_plants = [plants[b] for b in live]
                live_nominals = [nominals[b] for b in live]
                if not live:
                    break
            i += 1
            for forward, q in live_plants:
                forward(q)
            for jacobians, q in live_nominals:
                jacobians(q)
        if not live_plants:
            break
        record(tab, W, k)
        if bar is not None:
            bar.update(1)
    wall = (time.perf_counter() - t0) / B
    if bar is not None:
        bar.close()
    results = []
    grid_index = np.repeat(np.arange(K), counts).astype(float)
    for b, run in enumerate(runs):
        w, it, d = W[b], iterations[b], done[b]
        run.solver._st[:] = w[at["st"] : at["xm"]]
        run.plant.calls += 1 + it
        diag = w[at["diag"] : at["diag"] + len(_kernels.DIAG_KEYS) * total].reshape(total, -1)
        overflow = diag[:it, 3] != 0.0
        if overflow.any():
            run.solver._note_overflows(
                int(overflow.sum()), float(diag[int(np.argmax(overflow)), 2]),
                stacklevel=stacklevel,
            )  # fmt: skip
        diagnostics = {key: diag[:it, c].copy() for c, key in enumerate(_kernels.DIAG_KEYS)}
        diagnostics["grid_index"] = grid_index[:it].copy()
        Q = w[at["q_rec"] : at["q_rec"] + n * K].reshape(K, n)[:d].copy()
        M = w[at["m_rec"] : at["m_rec"] + 12 * K].reshape(K, 12)[:d].copy()
        results.append(_result(run, Q, M, counts[:d], diagnostics, 1 + it, 0, status[b], wall))
    return results


def _result(
    run: _Run,
    Qa: np.ndarray,
    Ma: np.ndarray,
    iters: list[int],
    diagnostics: dict[str, np.ndarray],
    measurements: int,
    dropped: int,
    status: str,
    wall: float,
) -> TrackResult:
    """Assembles a :class:`TrackResult` from the grid points completed."""
    robot, plant, solver, schedule = run.robot, run.plant, run.solver, run.schedule
    done = len(Qa)
    T = run.targets[:done]
    plant_params = plant.params() if hasattr(plant, "params") else {"type": type(plant).__name__}
    result = TrackResult(
        s=run.s[:done],
        targets=T,
        q=Qa,
        measured=Ma,
        position_error=position_error(T, Ma),
        orientation_error=orientation_error(T, Ma) if done else np.zeros(0),
        orientation_error_frobenius=frobenius_orientation_error(T, Ma),
        iterations=np.array(iters, dtype=int),
        diagnostics=diagnostics,
        q0=run.q0.copy(),
        measurements=measurements,
        dropped=dropped,
        status=status,
        solver=solver.name,
        solver_params=solver.params(),
        robot=robot_info(robot),
        plant=plant_params,
        schedule=schedule.to_dict() if isinstance(schedule, Schedule) else {},
        wall_time=wall,
        meta={"versions": package_versions(), "joint_limits": run.joint_limits},
    )
    result.warnings = run_warnings(result, (robot.lower, robot.upper))
    return result


#: Warn when the position error rises this many times above its best value so far ...
ERROR_GROWTH_WARN = 100.0
#: ... counted from at least this level [m]: so the warning needs an error of >= 0.1 m.
ERROR_GROWTH_FLOOR = 1e-3
#: Warn when a joint ends up this far from q0 [rad or m]: two full turns.
JOINT_TRAVEL_WARN = 4 * math.pi
#: A joint range wider than this [rad or m] stands for no limit (the paper arms: ±100 rad).
UNLIMITED_RANGE = 100.0


def run_warnings(
    result: TrackResult, limits: tuple[np.ndarray, np.ndarray] | None = None
) -> list[str]:
    """Signs of trouble in a run that finished: error growth, joint wind-up, joint limits.

    Args:
        result: The run.
        limits: The nominal model's (lower, upper) joint limits, to flag a grid point whose
            q left them (joints with no range, or one wider than :data:`UNLIMITED_RANGE`,
            are not checked).

    Returns:
        Human-readable warnings (empty for a clean run).
    """
    out = []
    pe = np.asarray(result.position_error, dtype=float)
    if pe.size > 1:
        best = np.minimum.accumulate(pe)
        # Growth is measured from max(best, floor): a run that starts on its target (error 0)
        # and lags a little is not diverging.
        bad = pe[1:] > ERROR_GROWTH_WARN * np.maximum(best[:-1], ERROR_GROWTH_FLOOR)
        if np.any(bad):
            k = int(np.argmax(np.where(bad, pe[1:], -np.inf))) + 1
            out.append(
                f"position error grew to {pe[k]:.3g} m at grid point {k} (s = {result.s[k]:g}), "
                f"more than {ERROR_GROWTH_WARN:g}x its best value before ({best[k - 1]:.3g} m, "
                f"counted from at least {ERROR_GROWTH_FLOOR:g} m)"
            )
    if len(result.q):
        travel = np.abs(result.q - result.q0).max(axis=0)
        j = int(np.argmax(travel))
        if travel[j] > JOINT_TRAVEL_WARN:
            name = (result.robot.get("joint_names") or [f"q{j + 1}"] * (j + 1))[j]
            out.append(
                f"joint {name} moved {travel[j]:.3g} (rad or m) away from q0: wound up along the "
                "self-motion or through several turns"
            )
    if limits is not None and len(result.q):
        lower, upper = (np.asarray(a, dtype=float) for a in limits)
        # No range, or one that stands for none (the paper arms' ±100 rad), is no limit.
        real = (lower < upper) & (upper - lower <= UNLIMITED_RANGE)
        beyond = np.where(real, np.maximum(lower - result.q, result.q - upper), 0.0)
        k, j = np.unravel_index(int(np.argmax(beyond)), beyond.shape)
        if beyond[k, j] > 0:
            name = (result.robot.get("joint_names") or [f"q{j + 1}"] * (j + 1))[j]
            out.append(
                f"joint {name} left its limits [{lower[j]:g}, {upper[j]:g}] (q = "
                f"{result.q[k, j]:.4g} at grid point {k}); joint_limits='clamp' keeps the "
                "commands within them"
            )
    return out


def package_versions() -> dict[str, str]:
    """Versions of fpik_pin and the packages its numbers depend on, for result metadata."""
    return dict(_package_versions())


@functools.lru_cache(maxsize=1)
def _package_versions() -> tuple[tuple[str, str], ...]:
    # Looked up once per process: importlib.metadata costs about a millisecond per call.
    from importlib.metadata import PackageNotFoundError, version

    out = []
    for name in ("fpik_pin", "pin", "numpy", "numba"):
        try:
            out.append((name, version(name)))
        except PackageNotFoundError:
            out.append((name, "not installed"))
    return tuple(out)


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
    reader = _Reader(plant)
    measured = []
    for q in result.q:
        f = reader.read(q)
        measured.append(np.full(12, np.nan) if f is None else f)
    M = np.array(measured).reshape(len(result.q), 12)
    result.measured = M
    result.position_error = position_error(result.targets, M)
    result.orientation_error = orientation_error(result.targets, M) if len(M) else np.zeros(0)
    result.orientation_error_frobenius = frobenius_orientation_error(result.targets, M)
    result.measurements = reader.measurements
    result.dropped = reader.dropped
    result.solver = f"open-loop-{solver.name}"
    result.plant = plant.params() if hasattr(plant, "params") else {"type": type(plant).__name__}
    result.warnings = run_warnings(result, (robot.lower, robot.upper))
    return result


@dataclass
class SolveResult:
    """The outcome of :func:`solve` (point IK).

    Attributes:
        q: Final joint position. position_error [m], orientation_error [rad]: at q, measured.
        iterations: Iterations run. measurements: Plant readings. status: ``"converged"``,
            ``"max_iter"``, or why it stopped early.
    """

    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int
    measurements: int
    status: str

    @property
    def converged(self) -> bool:
        """True when both tolerances were met."""
        return self.status == "converged"


def solve(
    robot: Robot,
    plant: Plant,
    target: np.ndarray,
    q0: np.ndarray,
    solver: Solver | None = None,
    *,
    tol_position: float = 1e-6,
    tol_orientation: float = 1e-6,
    max_iter: int = 500,
    joint_limits: JointLimits = "ignore",
) -> SolveResult:
    """Point IK: iterate toward one target pose until both tolerances hold.

    Args:
        robot: The nominal model.
        plant: The real arm (``ModelPlant(robot)`` for plain IK).
        target: Target pose, pose12, shape (12,).
        q0: Start configuration, shape (nq,).
        solver: Default the pseudoinverse (point IK wants fast convergence).
        tol_position: Position tolerance [m], > 0.
        tol_orientation: Orientation tolerance [rad], > 0.
        max_iter: Iteration budget, >= 1.
        joint_limits: ``"ignore"`` or ``"clamp"`` each step into the nominal model's joint
            limits (see :func:`track`).

    Returns:
        The final q, errors, iteration count and status.
    """
    _check_joint_limits(joint_limits, robot)
    clamp = joint_limits == "clamp"
    target = check_pose12(target, "target")
    q = _check_inputs(robot, plant, q0)
    if max_iter < 1:
        raise ParameterError(f"max_iter must be >= 1, got {max_iter}")
    for name, tol in (("tol_position", tol_position), ("tol_orientation", tol_orientation)):
        if not (np.isfinite(tol) and tol > 0):
            raise ParameterError(f"{name} must be > 0, got {tol}")
    solver = solver if solver is not None else PseudoinverseSolver()
    solver.reset(robot, q)
    reader = _Reader(plant)
    f = reader.read(q)
    if f is None:
        raise MeasurementError("the first measurement (at q0) failed; cannot start")

    def reached(pose: np.ndarray) -> bool:
        return bool(
            position_error(target, pose) <= tol_position
            and orientation_error(target, pose) <= tol_orientation
        )

    it = 0
    status = "max_iter"
    while it < max_iter:
        if reached(f):
            status = "converged"
            break
        q_new, failure = _commanded(solver.step(robot, q, f, target).q, robot, clamp)
        it += 1
        if failure:
            status = _failure_status(failure)
            break
        try:
            f_new = reader.read(q_new)
        except MeasurementError as exc:
            status = f"plant fault: {exc}"
            break
        if f_new is not None:
            q, f = q_new, f_new
    else:
        if reached(f):
            status = "converged"
    return SolveResult(
        q=q,
        position_error=float(position_error(target, f)),
        orientation_error=float(orientation_error(target, f)),
        iterations=it,
        measurements=reader.measurements,
        status=status,
    )


__all__ = [
    "DIVERGED_Q",
    "JOINT_LIMITS",
    "MEASURED_ROTATION_TOL",
    "PAPER_SCHEDULE",
    "Schedule",
    "SolveResult",
    "TrackResult",
    "package_versions",
    "robot_info",
    "run_warnings",
    "solve",
    "track",
    "track_open_loop",
]
