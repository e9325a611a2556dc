"""Trajectories of the tool: read from CSV / NPZ files or generated on the nominal model.

A trajectory is a grid of s values (strictly increasing, unit of your choice; the paper's
resolution is 1e-3) and one target pose per grid point, as pose12 rows (see
:mod:`fpik_pin.pose`: 9 rotation entries row-major, then the position [m]).

Files
-----
CSV: a header row naming the columns (any order, case-insensitive), then one row per grid point.
Columns: ``s``, ``x``, ``y``, ``z`` (position [m]) and the orientation as either a unit
quaternion ``qx, qy, qz, qw`` or the rotation matrix ``r11, r12, r13, r21, ..., r33``
(row-major). Blank lines and lines starting with ``#`` are skipped; no other column is allowed.
Quaternions must have unit norm within :data:`QUAT_TOL` and matrices must be orthonormal within
:data:`ROTATION_TOL` (written with 6 decimals is fine); both are then made exact.

NPZ: arrays ``s`` of shape (K,) and ``poses`` of shape (K, 12) (pose12 rows).

Generated (on the nominal model, starting at the start configuration q0)
-----------------------------------------------------------------------
The spec grammar (t = s / duration runs from 0 to 1)::

    joint:TERM[,TERM...]         a joint motion; the targets are the nominal poses along it
        TERM = INDEX:AMPLITUDE SHAPE[CYCLES]
        INDEX      joint number, 1-based
        AMPLITUDE  [rad, or m for a prismatic joint], may be negative
        SHAPE      sin   q_i = q0_i + A sin(2π c t)
                   cos   q_i = q0_i + A (1 - cos(2π c t)) / 2   (starts and ends at rest)
                   ramp  q_i = q0_i + A t
        CYCLES     c, a positive number (default 1; ignored by ramp)
        e.g.  joint:1:0.5sin   joint:1:0.5sin,4:-0.3ramp   joint:2:0.2cos3
    line:DX,DY,DZ                the tool moves straight by (DX, DY, DZ) [m] (world frame)
                                 from its start position at constant speed, orientation held
    circle:RADIUS[:PLANE[:TURNS]]
                                 the tool runs TURNS times (default 1) around a circle of
                                 RADIUS [m] in the world PLANE xy, yz or xz (default xy) that
                                 passes through its start position, orientation held

The grid is s = 0, resolution, 2 resolution, ..., duration.
"""

from __future__ import annotations

import csv
import math
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fpik_pin import atomic
from fpik_pin.exceptions import PoseError, TrajectoryError
from fpik_pin.pose import from_quaternion, pose12, to_quaternion
from fpik_pin.robot import Robot

#: Allowed | |quaternion| - 1 | in a file.
QUAT_TOL = 1e-3
#: Allowed max |RᵀR - I| entry of a rotation matrix in a file.
ROTATION_TOL = 1e-4
#: Largest grid a generated trajectory may have (a typo guard).
MAX_POINTS = 10_000_000

QUAT_COLUMNS = ("qx", "qy", "qz", "qw")
MATRIX_COLUMNS = tuple(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))
POSITION_COLUMNS = ("x", "y", "z")

#: The spec grammar, one line each, for error messages and ``--help``.
GRAMMAR = (
    "joint:INDEX:AMPLITUDE{sin|cos|ramp}[CYCLES][,...] (e.g. joint:1:0.5sin), "
    "line:DX,DY,DZ [m], circle:RADIUS[:xy|yz|xz[:TURNS]] [m]"
)
GENERATED_KINDS = ("joint", "line", "circle")


@dataclass
class Trajectory:
    """A grid of target poses.

    Attributes:
        s: Grid values, strictly increasing, shape (K,).
        poses: Target poses, pose12 rows, shape (K, 12).
        source: The file or spec it came from.
        q: For a joint motion, the nominal joint path [rad or m], shape (K, nq); else None.
    """

    s: np.ndarray
    poses: np.ndarray
    source: str
    q: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.s)


def is_generated(spec: str) -> bool:
    """True when ``spec`` names a generated trajectory (``joint:``, ``line:``, ``circle:``)."""
    return spec.split(":", 1)[0].strip().lower() in GENERATED_KINDS and ":" in spec


# ---------------------------------------------------------------------------------- checks
def _project_rotation(R: np.ndarray) -> np.ndarray:
    """The nearest rotation matrix (polar decomposition)."""
    U, _, Vt = np.linalg.svd(R)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def _check_rotation(R: np.ndarray, where: str) -> np.ndarray:
    dev = float(np.abs(R.T @ R - np.eye(3)).max())
    det = float(np.linalg.det(R))
    if dev > ROTATION_TOL or det <= 0:
        raise PoseError(
            f"{where}: the rotation entries are not a rotation matrix "
            f"(max |RᵀR - I| = {dev:.3g}, det = {det:.3g}; tolerance {ROTATION_TOL:g})"
        )
    return _project_rotation(R)


def _check_quaternion(quat: np.ndarray, where: str) -> np.ndarray:
    norm = float(np.linalg.norm(quat))
    if abs(norm - 1.0) > QUAT_TOL:
        raise PoseError(
            f"{where}: quaternion (qx, qy, qz, qw) = ({', '.join(f'{v:g}' for v in quat)}) has "
            f"norm {norm:.6g}; a unit quaternion is needed (tolerance {QUAT_TOL:g})"
        )
    return quat / norm


def _check_s(s: np.ndarray, where: str) -> np.ndarray:
    if s.size >= 2:
        d = np.diff(s)
        if np.any(d <= 0):
            k = int(np.flatnonzero(d <= 0)[0]) + 1
            raise TrajectoryError(
                f"{where(k)}: s = {s[k]:g} is not greater than the previous s = {s[k - 1]:g}; "
                "s must increase strictly"
            )
    return s


# ---------------------------------------------------------------------------------- files
def _existing_file(path: str | Path) -> tuple[Path, str]:
    """(path, its name for messages); TrajectoryError when it is missing or not a file."""
    path = Path(path)
    name = str(path)
    if not path.is_file():
        raise TrajectoryError(
            f"trajectory file {name!r} does not exist"
            if not path.exists()
            else f"trajectory path {name!r} is not a file"
        )
    return path, name


def read_csv(path: str | Path) -> Trajectory:
    """Reads a CSV trajectory (see the module docstring for the format).

    Args:
        path: The file.

    Returns:
        The trajectory.

    Raises:
        TrajectoryError: Missing or unreadable file, no header, missing, unknown or duplicate
            columns, a row of the wrong length, a non-numeric or non-finite value, s not
            strictly increasing, no data row. The message names the line and column.
        PoseError: A non-unit quaternion or a rotation matrix that is not a rotation.
    """
    path, name = _existing_file(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryError(f"trajectory file {name!r} cannot be read: {exc}") from exc
    rows = [
        (lineno, row)
        for lineno, row in enumerate(csv.reader(text.splitlines()), start=1)
        if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
    ]
    if not rows:
        raise TrajectoryError(f"trajectory file {name!r} is empty (a header row is needed)")
    header_line, header = rows[0]
    columns = [c.strip().lower() for c in header]
    seen: set[str] = set()
    for c in columns:
        if c in seen:
            raise TrajectoryError(f"{name} line {header_line}: column {c!r} appears twice")
        seen.add(c)
    has_quat = any(c in seen for c in QUAT_COLUMNS)
    has_matrix = any(c in seen for c in MATRIX_COLUMNS)
    if has_quat and has_matrix:
        raise TrajectoryError(
            f"{name}: give the orientation either as qx,qy,qz,qw or as r11..r33, not both"
        )
    rotation_columns = MATRIX_COLUMNS if has_matrix else QUAT_COLUMNS
    needed = ("s", *POSITION_COLUMNS, *rotation_columns)
    missing = [c for c in needed if c not in seen]
    if missing:
        hint = "" if has_quat or has_matrix else " (orientation: qx,qy,qz,qw or r11,...,r33)"
        raise TrajectoryError(
            f"{name}: missing column(s) {', '.join(missing)}{hint}; the header has "
            f"{', '.join(columns) or 'no columns'}"
        )
    unknown = [c for c in columns if c not in needed]
    if unknown:
        raise TrajectoryError(
            f"{name}: unknown column(s) {', '.join(unknown)}; allowed: s, x, y, z and "
            "qx, qy, qz, qw or r11..r33"
        )
    data = rows[1:]
    if not data:
        raise TrajectoryError(f"{name}: the header has no data rows below it")
    index = {c: i for i, c in enumerate(columns)}
    values = np.empty((len(data), len(needed)))
    for r, (lineno, row) in enumerate(data):
        if len(row) != len(columns):
            raise TrajectoryError(
                f"{name} line {lineno}: {len(row)} fields, the header has {len(columns)}"
            )
        for j, c in enumerate(needed):
            cell = row[index[c]].strip()
            try:
                v = float(cell)
            except ValueError:
                raise TrajectoryError(
                    f"{name} line {lineno}, column {c}: {cell!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise TrajectoryError(f"{name} line {lineno}, column {c}: {cell} is not finite")
            values[r, j] = v
    lines = [lineno for lineno, _ in data]
    s = _check_s(values[:, 0], lambda k: f"{name} line {lines[k]}")
    positions = values[:, 1:4]
    poses = np.empty((len(data), 12))
    for r in range(len(data)):
        where = f"{name} line {lines[r]}"
        if has_matrix:
            R = _check_rotation(values[r, 4:13].reshape(3, 3), where)
        else:
            quat = _check_quaternion(values[r, 4:8], where)
            R = from_quaternion(positions[r], quat)[:9].reshape(3, 3)
        poses[r] = pose12(R, positions[r])
    return Trajectory(s=s, poses=poses, source=name)


def read_npz(path: str | Path) -> Trajectory:
    """Reads an NPZ trajectory with arrays ``s`` (K,) and ``poses`` (K, 12).

    Raises:
        TrajectoryError: Missing or unreadable file, missing arrays, wrong shapes,
            non-finite values, s not strictly increasing.
        PoseError: A row whose rotation entries are not a rotation.
    """
    path, name = _existing_file(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            files = list(data.files)
            missing = [k for k in ("s", "poses") if k not in files]
            if missing:
                raise TrajectoryError(
                    f"{name}: missing array(s) {', '.join(missing)}; it has "
                    f"{', '.join(files) or 'none'} (needed: s (K,), poses (K, 12))"
                )
            s = np.array(data["s"], dtype=float)
            poses = np.array(data["poses"], dtype=float)
    except TrajectoryError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError, TypeError) as exc:
        raise TrajectoryError(f"trajectory file {name!r} is not a readable .npz: {exc}") from exc
    if poses.ndim != 2 or poses.shape[1] != 12 or poses.shape[0] == 0:
        raise TrajectoryError(f"{name}: poses has shape {poses.shape}; expected (K, 12), K >= 1")
    if s.shape != (poses.shape[0],):
        raise TrajectoryError(
            f"{name}: s has shape {s.shape}; expected ({poses.shape[0]},) like poses"
        )
    bad_s = ~np.isfinite(s)
    if np.any(bad_s):
        raise TrajectoryError(f"{name}: s[{int(np.flatnonzero(bad_s)[0])}] is not finite")
    bad = ~np.all(np.isfinite(poses), axis=1)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        col = int(np.flatnonzero(~np.isfinite(poses[k]))[0])
        raise TrajectoryError(f"{name}: poses row {k}, column {col} is not finite")
    _check_s(s, lambda k: f"{name}: row {k}")
    out = poses.copy()
    for k in range(len(out)):
        out[k, :9] = _check_rotation(out[k, :9].reshape(3, 3), f"{name}: poses row {k}").reshape(9)
    return Trajectory(s=s, poses=out, source=name)


def read_trajectory(path: str | Path) -> Trajectory:
    """Reads a ``.csv`` or ``.npz`` trajectory by its suffix.

    Raises:
        TrajectoryError: Another suffix, or see :func:`read_csv` / :func:`read_npz`.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        return read_csv(path)
    if suffix == ".npz":
        return read_npz(path)
    raise TrajectoryError(
        f"trajectory {str(path)!r}: unknown kind; use a .csv or .npz file or a generated spec: "
        f"{GRAMMAR}"
    )


def write_csv(path: str | Path, s: np.ndarray, poses: np.ndarray, *, quaternion: bool = True):
    """Writes a trajectory CSV that :func:`read_csv` reads back, atomically.

    Args:
        path: The file.
        s: Grid values, shape (K,).
        poses: pose12 rows, shape (K, 12).
        quaternion: Orientation as qx,qy,qz,qw (default) or as r11..r33.
    """
    path = Path(path)
    cols = ["s", *POSITION_COLUMNS, *(QUAT_COLUMNS if quaternion else MATRIX_COLUMNS)]
    lines = [",".join(cols)]
    for sk, x in zip(np.asarray(s, float), np.asarray(poses, float), strict=True):
        rot = to_quaternion(x) if quaternion else x[:9]
        lines.append(",".join(repr(float(v)) for v in (sk, *x[9:12], *rot)))
    atomic.write_text(path, "\n".join(lines) + "\n")


# ---------------------------------------------------------------------------------- generated
@dataclass(frozen=True)
class JointTerm:
    """One term of a joint motion spec: ``q_index += amplitude · shape(cycles · t)``.

    Attributes:
        index: 0-based joint index. amplitude: [rad or m]. shape: sin, cos or ramp.
        cycles: Periods over the duration (sin, cos).
    """

    index: int
    amplitude: float
    shape: str
    cycles: float = 1.0

    def value(self, t: np.ndarray) -> np.ndarray:
        """The joint offset at normalized times t in [0, 1] [rad or m]."""
        if self.shape == "sin":
            return self.amplitude * np.sin(2 * np.pi * self.cycles * t)
        if self.shape == "cos":
            return self.amplitude * 0.5 * (1.0 - np.cos(2 * np.pi * self.cycles * t))
        return self.amplitude * t


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_TERM = re.compile(rf"^\s*(\d+)\s*:\s*({_NUMBER})\s*(sin|cos|ramp)\s*({_NUMBER})?\s*$", re.I)


def parse_joint_spec(body: str, nq: int) -> list[JointTerm]:
    """Parses the part after ``joint:``, e.g. ``"1:0.5sin,4:-0.3ramp"``.

    Args:
        body: The terms, comma-separated.
        nq: The robot's number of joints (indices run 1..nq).

    Raises:
        TrajectoryError: A malformed term or a joint index out of range.
    """
    terms = []
    for raw in body.split(","):
        m = _TERM.match(raw)
        if not m:
            raise TrajectoryError(
                f"joint motion term {raw.strip()!r} is malformed; expected "
                "INDEX:AMPLITUDE{sin|cos|ramp}[CYCLES], e.g. 1:0.5sin"
            )
        index, amp, shape, cycles = int(m.group(1)), float(m.group(2)), m.group(3).lower(), m[4]
        if not 1 <= index <= nq:
            raise TrajectoryError(
                f"joint motion term {raw.strip()!r}: joint {index} out of range 1..{nq}"
            )
        c = 1.0 if cycles is None else float(cycles)
        if not (math.isfinite(c) and c > 0) or not math.isfinite(amp):
            raise TrajectoryError(
                f"joint motion term {raw.strip()!r}: amplitude must be finite, cycles > 0"
            )
        terms.append(JointTerm(index - 1, amp, shape, c))
    return terms


def grid(duration: float, resolution: float) -> np.ndarray:
    """The grid s = 0, resolution, ..., duration (the last point snapped to ``duration``).

    Raises:
        TrajectoryError: Non-positive or non-finite values, or too many points.
    """
    for label, v in (("duration", duration), ("resolution", resolution)):
        if not (math.isfinite(v) and v > 0):
            raise TrajectoryError(f"{label} must be a finite number > 0, got {v}")
    n = round(duration / resolution)
    if n < 1:
        raise TrajectoryError(f"resolution {resolution:g} is longer than the duration {duration:g}")
    if n + 1 > MAX_POINTS:
        raise TrajectoryError(
            f"duration / resolution gives {n + 1} grid points; at most {MAX_POINTS} allowed"
        )
    return np.linspace(0.0, duration, n + 1)


def joint_motion(robot: Robot, q0: np.ndarray, terms: list[JointTerm], s: np.ndarray):
    """The nominal poses along q(s) = q0 + Σ terms (t = s / s[-1]).

    Returns:
        A :class:`Trajectory` with ``q`` set.
    """
    t = s / s[-1] if s[-1] > 0 else np.zeros_like(s)
    q = np.tile(robot.check_q(q0), (len(s), 1))
    for term in terms:
        q[:, term.index] += term.value(t)
    poses = np.array([robot.pose12(qk) for qk in q])
    return Trajectory(s=s, poses=poses, source="", q=q)


_PLANES = {"xy": (0, 1), "yz": (1, 2), "xz": (0, 2)}


def _floats(body: str, count: tuple[int, ...], what: str) -> list[float]:
    try:
        values = [float(v) for v in body.split(",")]
    except ValueError:
        raise TrajectoryError(f"{what}: {body!r} is not a comma list of numbers") from None
    if len(values) not in count or not all(math.isfinite(v) for v in values):
        raise TrajectoryError(
            f"{what}: expected {' or '.join(map(str, count))} finite numbers, got {body!r}"
        )
    return values


def generate(
    spec: str, robot: Robot, q0: np.ndarray, duration: float = 1.0, resolution: float = 1e-3
) -> Trajectory:
    """A generated trajectory from a spec (grammar in the module docstring).

    Args:
        spec: E.g. ``"joint:1:0.5sin"``, ``"line:0,0.1,0"``, ``"circle:0.05:yz"``.
        robot: The nominal model.
        q0: The start configuration [rad or m]; the trajectory starts at its nominal pose.
        duration: Length of the s range.
        resolution: Grid spacing of s (the paper's: 1e-3).

    Raises:
        TrajectoryError: A malformed spec or grid.
    """
    kind, _, body = spec.partition(":")
    kind = kind.strip().lower()
    s = grid(duration, resolution)
    q0 = robot.check_q(q0)
    if kind == "joint":
        traj = joint_motion(robot, q0, parse_joint_spec(body, robot.nq), s)
        traj.source = spec
        return traj
    start = robot.pose12(q0)
    t = s / s[-1]
    p0 = start[9:]
    if kind == "line":
        delta = np.array(_floats(body, (3,), "line spec (line:DX,DY,DZ [m])"))
        positions = p0 + t[:, None] * delta
    elif kind == "circle":
        parts = [p.strip() for p in body.split(":")]
        if not parts[0] or len(parts) > 3:
            raise TrajectoryError(
                f"circle spec {spec!r} is malformed; expected circle:RADIUS[:xy|yz|xz[:TURNS]]"
            )
        radius = _floats(parts[0], (1,), "circle radius [m]")[0]
        if radius <= 0:
            raise TrajectoryError(f"circle radius must be > 0 m, got {radius:g}")
        plane = parts[1].lower() if len(parts) > 1 and parts[1] else "xy"
        if plane not in _PLANES:
            raise TrajectoryError(f"circle plane {plane!r} unknown; planes: xy, yz, xz")
        turns = _floats(parts[2], (1,), "circle turns")[0] if len(parts) > 2 else 1.0
        if turns <= 0:
            raise TrajectoryError(f"circle turns must be > 0, got {turns:g}")
        a, b = _PLANES[plane]
        phase = 2 * np.pi * turns * t
        center = p0.copy()
        center[a] -= radius
        positions = np.tile(center, (len(s), 1))
        positions[:, a] += radius * np.cos(phase)
        positions[:, b] += radius * np.sin(phase)
    else:
        raise TrajectoryError(f"trajectory spec {spec!r} unknown; {GRAMMAR}")
    poses = np.tile(start, (len(s), 1))
    poses[:, 9:] = positions
    return Trajectory(s=s, poses=poses, source=spec)


#: Offsets [rad or m] from the middle of the joint ranges that :func:`home_configuration` tries.
HOME_OFFSETS = (0.3, 0.6, 0.9, 1.2)


def _clip_inside(robot: Robot, q: np.ndarray) -> np.ndarray:
    lo, hi = robot.lower, robot.upper
    span = hi - lo
    margin = np.where(np.isfinite(span), 0.1 * np.where(np.isfinite(span), span, 0.0), 0.0)
    lo_m = np.where(np.isfinite(lo), lo + margin, -np.inf)
    hi_m = np.where(np.isfinite(hi), hi - margin, np.inf)
    return np.clip(q, lo_m, hi_m)


def dexterity(robot: Robot, q: np.ndarray, length: float = 1.0) -> float:
    """The smallest singular value of the frame Jacobian, position rows divided by ``length``.

    Zero at a singularity; ``length`` [m] (the arm's size) makes the rows comparable.
    """
    J = robot.jacobian6(q).copy()
    J[:3] /= length
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def home_configuration(robot: Robot) -> np.ndarray:
    """A deterministic start configuration well away from singularities.

    Candidates: the middle of each joint range plus an offset of :data:`HOME_OFFSETS` with
    alternating sign (+, -, +, ... and -, +, -, ...), kept inside the limits by 10 % of the
    range. The one with the largest :func:`dexterity` wins, so a straight arm (UR at q = 0) or
    aligned wrist axes are avoided.
    """
    with np.errstate(invalid="ignore"):  # inf + (-inf) of unbounded joints: 0 there
        mid = robot.middle_configuration()
    signs = np.array([1.0 if i % 2 == 0 else -1.0 for i in range(robot.nq)])
    points = robot.joint_positions(robot.neutral())
    length = max(float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()), 1e-9)
    candidates = [
        _clip_inside(robot, mid + sign * offset * signs)
        for offset in HOME_OFFSETS
        for sign in (1.0, -1.0)
    ]
    return max(candidates, key=lambda q: dexterity(robot, q, length))


def load(
    spec: str,
    robot: Robot,
    q0: np.ndarray,
    duration: float = 1.0,
    resolution: float = 1e-3,
) -> Trajectory:
    """A generated trajectory (``joint:``, ``line:``, ``circle:``) or a ``.csv``/``.npz`` file.

    Raises:
        TrajectoryError, PoseError: See :func:`generate` and :func:`read_trajectory`.
    """
    if is_generated(spec):
        return generate(spec, robot, q0, duration, resolution)
    return check_reach(read_trajectory(spec), robot)


#: A file pose farther than this many times the arm's reach from its first joint is taken for a
#: unit error (millimetres or centimetres given for metres) and rejected.
REACH_FACTOR = 10.0


def reach(robot: Robot) -> float:
    """An upper bound [m] of the end-effector frame's distance from the first joint's origin.

    The sum of the distances between successive joint origins and the frame at q = 0, plus the
    largest travel of each prismatic joint (inf when one is unbounded).
    """
    points = robot.joint_positions(robot.neutral())
    length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    for kind, lo, hi in zip(robot.joint_types, robot.lower, robot.upper, strict=True):
        if kind == "prismatic":
            length += max(abs(lo), abs(hi))
    return length


def check_reach(traj: Trajectory, robot: Robot, factor: float = REACH_FACTOR) -> Trajectory:
    """Rejects a trajectory whose positions are far out of the arm's reach (wrong units).

    Raises:
        TrajectoryError: A pose farther than ``factor`` × :func:`reach` from the first joint.
    """
    bound = reach(robot)
    if not math.isfinite(bound):
        return traj
    origin = robot.joint_positions(robot.neutral())[0]
    distance = np.linalg.norm(traj.poses[:, 9:12] - origin, axis=1)
    k = int(np.argmax(distance))
    if distance[k] > factor * bound:
        raise TrajectoryError(
            f"{traj.source}: pose {k} is {distance[k]:.4g} m from the first joint of "
            f"{robot.name}, which reaches {bound:.3g} m; positions must be in metres "
            "(millimetres or centimetres given?)"
        )
    return traj


__all__ = [
    "GRAMMAR",
    "HOME_OFFSETS",
    "MATRIX_COLUMNS",
    "MAX_POINTS",
    "QUAT_COLUMNS",
    "QUAT_TOL",
    "REACH_FACTOR",
    "ROTATION_TOL",
    "JointTerm",
    "Trajectory",
    "check_reach",
    "dexterity",
    "generate",
    "grid",
    "home_configuration",
    "is_generated",
    "joint_motion",
    "load",
    "parse_joint_spec",
    "reach",
    "read_csv",
    "read_npz",
    "read_trajectory",
    "write_csv",
]
