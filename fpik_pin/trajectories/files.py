"""Trajectory files: CSV and NPZ, read with checks and written atomically.

A trajectory is a grid of s values (strictly increasing, unit of your choice; the paper's
resolution is 1e-3) and one target pose per grid point, as pose12 rows (see
:mod:`fpik_pin.pose`: 9 rotation entries row-major, then the position [m]).

CSV: a header row naming the columns (any order, case-insensitive), then one row per grid point.
Columns: ``s``, ``x``, ``y``, ``z`` (position [m]) and the orientation as either a unit
quaternion ``qx, qy, qz, qw`` or the rotation matrix ``r11, r12, r13, r21, ..., r33``
(row-major); ``t`` and ``time`` are names of ``s``. Without a header (a first row of numbers)
the columns are in this documented order: ``s, x, y, z, qx, qy, qz, qw`` (8 fields) or
``s, x, y, z, r11, ..., r33`` (13 fields). Blank lines and lines starting with ``#`` are
skipped; no other column is allowed.
Quaternions must have unit norm within :data:`QUAT_TOL` and matrices must be orthonormal within
:data:`ROTATION_TOL` (written with 6 decimals is fine); both are then made exact.

NPZ: arrays ``s`` of shape (K,) and ``poses`` of shape (K, 12) (pose12 rows).

TUM (``.tum`` or ``.txt``, what motion-capture and SLAM tools export): one pose per line,
``timestamp tx ty tz qx qy qz qw`` separated by spaces (or tabs), ``#`` comments; the
timestamp is s.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fpik_pin import atomic, checks, npzfile
from fpik_pin.exceptions import PoseError, TrajectoryError
from fpik_pin.pose import check_pose_array, from_quaternion, pose12, to_quaternion

#: Allowed | |quaternion| - 1 | in a file.
QUAT_TOL = 1e-3
#: Allowed max |RᵀR - I| entry of a rotation matrix in a file.
ROTATION_TOL = 1e-4

QUAT_COLUMNS = ("qx", "qy", "qz", "qw")
MATRIX_COLUMNS = tuple(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))
POSITION_COLUMNS = ("x", "y", "z")
#: Other names of a column.
COLUMN_ALIASES = {"t": "s", "time": "s"}
#: The column order of a CSV without a header, by its number of fields.
HEADERLESS = {
    8: ("s", *POSITION_COLUMNS, *QUAT_COLUMNS),
    13: ("s", *POSITION_COLUMNS, *MATRIX_COLUMNS),
}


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
    path = checks.path("trajectory file", path, TrajectoryError)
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
    reader = csv.reader(text.splitlines())
    try:
        rows = [
            (lineno, row)
            for lineno, row in enumerate(reader, start=1)
            if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
        ]
    except csv.Error as exc:  # e.g. a cell longer than csv.field_size_limit()
        raise TrajectoryError(f"{name} line {reader.line_num}: not readable CSV: {exc}") from exc
    if not rows:
        raise TrajectoryError(f"trajectory file {name!r} is empty (a header row is needed)")
    header_line, header = rows[0]
    data = rows[1:]
    if _is_numeric_row(header):  # no header: the documented column order
        if len(header) not in HEADERLESS:
            raise TrajectoryError(
                f"{name} line {header_line}: a CSV without a header needs 8 fields "
                "(s,x,y,z,qx,qy,qz,qw) or 13 (s,x,y,z,r11,...,r33); this row has "
                f"{len(header)}"
            )
        columns, data = list(HEADERLESS[len(header)]), rows
    else:
        columns = [COLUMN_ALIASES.get(c.strip().lower(), c.strip().lower()) for c in header]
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
            f"{name}: unknown column(s) {', '.join(unknown)}; allowed: s (or t, time), x, y, z "
            "and qx, qy, qz, qw or r11..r33"
        )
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


def _is_numeric_row(row: list[str]) -> bool:
    try:
        [float(c) for c in row]
    except ValueError:
        return False
    return True


def read_tum(path: str | Path) -> Trajectory:
    """Reads a TUM trajectory: ``timestamp tx ty tz qx qy qz qw`` per line, ``#`` comments.

    Raises:
        TrajectoryError: Missing or unreadable file, a line without 8 numbers, non-finite
            values, timestamps not strictly increasing, no pose.
        PoseError: A non-unit quaternion.
    """
    path, name = _existing_file(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryError(f"trajectory file {name!r} cannot be read: {exc}") from exc
    lines, values = [], []
    for lineno, line in enumerate(text.splitlines(), start=1):
        fields = line.split("#", 1)[0].split()
        if not fields:
            continue
        if len(fields) != 8:
            raise TrajectoryError(
                f"{name} line {lineno}: {len(fields)} fields; a TUM line is "
                "timestamp tx ty tz qx qy qz qw (8, space-separated)"
            )
        try:
            row = [float(f) for f in fields]
        except ValueError:
            bad = next(f for f in fields if not _is_numeric_row([f]))
            raise TrajectoryError(f"{name} line {lineno}: {bad!r} is not a number") from None
        if not all(math.isfinite(v) for v in row):
            raise TrajectoryError(f"{name} line {lineno}: a value is not finite")
        lines.append(lineno)
        values.append(row)
    if not values:
        raise TrajectoryError(f"trajectory file {name!r} has no pose lines")
    v = np.array(values)
    s = _check_s(v[:, 0], lambda k: f"{name} line {lines[k]}")
    poses = np.array([
        from_quaternion(v[k, 1:4], _check_quaternion(v[k, 4:8], f"{name} line {lines[k]}"))
        for k in range(len(v))
    ])  # fmt: skip
    return Trajectory(s=s, poses=poses, source=name)


def read_npz(path: str | Path) -> Trajectory:
    """Reads an NPZ trajectory with arrays ``s`` (K,) and ``poses`` (K, 12).

    Raises:
        TrajectoryError: Missing or unreadable file, missing arrays, wrong shapes,
            non-finite values, s not strictly increasing.
        PoseError: A row whose rotation entries are not a rotation.
    """
    path, name = _existing_file(path)
    # Bounded and dtype-checked (a complex array would lose its imaginary part here).
    data = npzfile.read_arrays(path, TrajectoryError, f"trajectory file {name!r}")
    missing = [k for k in ("s", "poses") if k not in data]
    if missing:
        raise TrajectoryError(
            f"{name}: missing array(s) {', '.join(missing)}; it has "
            f"{', '.join(data) or 'none'} (needed: s (K,), poses (K, 12))"
        )
    s = np.asarray(data["s"], dtype=float)
    poses = np.asarray(data["poses"], dtype=float)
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


def write_csv(path: str | Path, s: np.ndarray, poses: np.ndarray, *, quaternion: bool = True):
    """Writes a trajectory CSV that :func:`read_csv` reads back, atomically.

    Args:
        path: The file.
        s: Grid values, shape (K,).
        poses: pose12 rows, shape (K, 12).
        quaternion: Orientation as qx,qy,qz,qw (default) or as r11..r33.
    """
    poses = check_pose_array(poses, "poses")
    s = checks.real_array("s", s)
    if s.shape != (len(poses),):
        raise TrajectoryError(f"s has shape {s.shape}; expected ({len(poses)},) like poses")
    _check_s(s, lambda k: f"s[{k}]")
    cols = ["s", *POSITION_COLUMNS, *(QUAT_COLUMNS if quaternion else MATRIX_COLUMNS)]
    lines = [",".join(cols)]
    for sk, x in zip(np.asarray(s, float), np.asarray(poses, float), strict=True):
        rot = to_quaternion(x) if quaternion else x[:9]
        lines.append(",".join(repr(float(v)) for v in (sk, *x[9:12], *rot)))
    atomic.write_text(path, "\n".join(lines) + "\n")
