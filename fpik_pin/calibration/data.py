"""Calibration data: validated (q, measured) samples from arrays, tracking results or CSV files.

A tracking run pairs every commanded q with a measured pose. With ``track(...,
record="iterations")`` a :class:`~fpik_pin.tracking.TrackResult` keeps every iteration's pair
(``iteration_q``, ``iteration_measured``); otherwise only the grid points' (``q``,
``measured``). :func:`from_results` takes the richer one when it is there.

``.npz`` files: a tracking result (:meth:`TrackResult.save`, ``fpik track --out``), or pose
pairs of one's own, ``numpy.savez(path, q=q, measured=measured)`` with q (N, nq) and measured
(N, 12) or (N, 3) as below.

CSV files (``poses.csv``): one sample per row, nq joint values [rad or m] then either the 12
pose12 entries (rotation row-major, position [m]) or the 3 position entries [m]; an optional
header line (one whose cells are no numbers); ``#`` starts a comment. Measured rotations may
be rounded (to 4 decimals or more: :data:`ROTATION_ROUNDING_TOL`); they are replaced by the
nearest rotation matrix.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin import checks, npzfile
from fpik_pin.calibration.identification import Samples
from fpik_pin.exceptions import ConfigurationError, ParameterError, PoseError, ResultFileError
from fpik_pin.plant import MAX_NOISE_POSITION, MAX_NOISE_ROTATION
from fpik_pin.pose import ORTHONORMAL_TOL
from fpik_pin.robot import Robot
from fpik_pin.tracking import TrackResult

#: How measured data may be given.
MEASURES = ("pose", "position")
#: The smallest noise std [m or rad] the residuals may be weighted by: below the rounding of a
#: pose in double precision, and 1/σ² of a far smaller σ overflows the least squares.
SIGMA_MIN = 1e-15
#: The largest noise stds, ModelPlant's: position [m], rotation [rad].
SIGMA_POSITION_MAX = MAX_NOISE_POSITION
SIGMA_ROTATION_MAX = MAX_NOISE_ROTATION
#: Measured rotation entries may be this far from a rotation (max |RᵀR - I|): rounding to 4
#: decimals gives up to about 3e-4 (6 decimals already exceed pose12's 1e-6). Such a matrix
#: is replaced by the nearest rotation (polar decomposition); farther is refused.
ROTATION_ROUNDING_TOL = 1e-3


def check_samples(
    robot: Robot,
    q: Any,
    measured: Any,
    *,
    measure: str | None = None,
    sigma_position: float = 1e-4,
    sigma_rotation: float = 1e-4,
) -> Samples:
    """Validates joint coordinates and measurements.

    Args:
        robot: The nominal model (fixes nq).
        q: (N, nq) joint coordinates [rad or m].
        measured: (N, 12) pose12 rows or (N, 3) positions [m].
        measure: ``"pose"`` or ``"position"``; default: ``"pose"`` for 12 columns,
            ``"position"`` for 3. Pose data may be used as positions only.
        sigma_position: Position noise std [m] in [:data:`SIGMA_MIN`, 1000] (weighs the
            residuals).
        sigma_rotation: Rotation noise std [rad] in [:data:`SIGMA_MIN`, π].

    Raises:
        ConfigurationError: q of the wrong shape or non-finite.
        PoseError: measured of the wrong shape, length, non-finite, or not rotations.
        ParameterError: An unknown measure or a bad noise level.
    """
    sp = checks.real("sigma_position", sigma_position, least=SIGMA_MIN, most=SIGMA_POSITION_MAX)
    sr = checks.real("sigma_rotation", sigma_rotation, least=SIGMA_MIN, most=SIGMA_ROTATION_MAX)
    if measure is not None:
        checks.choice("measure", measure, MEASURES)
    Q = checks.real_array("q", q, ConfigurationError)  # text, complex, bools: refused
    X = checks.real_array("measured", measured, PoseError)
    if Q.ndim != 2 or Q.shape[1] != robot.nq:
        raise ConfigurationError(
            f"q has shape {Q.shape}; {robot.name} needs (N, {robot.nq}) joint coordinates"
        )
    if X.ndim != 2 or X.shape[1] not in (3, 12):
        raise PoseError(
            f"measured has shape {X.shape}; expected (N, 12) pose12 rows or (N, 3) positions"
        )
    if len(Q) != len(X):
        raise PoseError(f"q has {len(Q)} rows but measured has {len(X)}; they must pair up")
    if not len(Q):
        raise PoseError("no samples: q and measured have 0 rows")
    if measure is None:
        measure = "pose" if X.shape[1] == 12 else "position"
    if measure == "pose" and X.shape[1] != 12:
        raise PoseError("measure='pose' needs (N, 12) pose12 rows; these are positions only")
    for name, arr in (("q", Q), ("measured", X)):
        bad = ~np.all(np.isfinite(arr), axis=1)
        if np.any(bad):
            rows = np.flatnonzero(bad)
            kind = ConfigurationError if name == "q" else PoseError
            raise kind(
                f"{name} has non-finite entries in {len(rows)} row(s), first row {int(rows[0])}"
            )
    if X.shape[1] == 12:
        R = X[:, :9].reshape(-1, 3, 3)
        if measure == "pose":
            R = _rotations(R)
        p = X[:, 9:]
    else:
        R = np.broadcast_to(np.eye(3), (len(X), 3, 3)).copy()
        p = X
    return Samples(Q.copy(), np.ascontiguousarray(R), p.copy(), measure, sp, sr)


#: Measured positions that spread less than this fraction of the nominal predictions' spread
#: at the same q do not follow the arm (a sensor that did not update).
FROZEN_SPREAD = 0.01
#: Joint values beyond the URDF's limits by more than this [rad or m] are reported: a real arm
#: stays within them, so such data are in other units (degrees) or of another arm.
LIMIT_MARGIN = 1e-3


def _spread(p: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))))


def check_follows_arm(robot: Robot, predicted: np.ndarray, data: Samples) -> None:
    """Refuses measured positions that do not move while the arm does (see FROZEN_SPREAD).

    Raises:
        PoseError: Their spread is below :data:`FROZEN_SPREAD` of the predictions', and the
            predictions spread by more than the noise (an arm that never moved is not refused).
    """
    moved, seen = _spread(predicted), _spread(data.p)
    if moved > data.sigma_position / FROZEN_SPREAD and seen < FROZEN_SPREAD * moved:
        raise PoseError(
            f"the measured positions hardly move (spread {seen:.3g} m) while {robot.name}'s "
            f"predictions at these q spread {moved:.3g} m: readings of a sensor that did not "
            "update, or paired with the wrong q"
        )


def limits_note(robot: Robot, q: np.ndarray) -> str:
    """A note on samples whose joint values lie outside the URDF's limits ("" if none)."""
    outside = (q < robot.lower - LIMIT_MARGIN) | (q > robot.upper + LIMIT_MARGIN)
    rows = np.flatnonzero(outside.any(axis=1))
    if not len(rows):
        return ""
    k, j = int(rows[0]), int(np.flatnonzero(outside[rows[0]])[0])
    unit = "m" if robot.joint_types[j] == "prismatic" else "rad"
    return (
        f"{len(rows)} of {len(q)} samples have joint values outside {robot.name}'s URDF limits "
        f"(first: sample {k}, {robot.joint_names[j]} = {q[k, j]:.6g} {unit}, limits "
        f"[{robot.lower[j]:.6g}, {robot.upper[j]:.6g}]): joint values are [rad] or [m]; are "
        "these degrees, or data of another arm?"
    )


def _rotations(R: np.ndarray) -> np.ndarray:
    """Measured rotations, rounded ones replaced by the nearest rotation matrix.

    Raises:
        PoseError: A matrix farther than :data:`ROTATION_ROUNDING_TOL` from a rotation, or a
            reflection.
    """
    dev = np.abs(np.einsum("kji,kjl->kil", R, R) - np.eye(3)).reshape(len(R), 9).max(1)
    bad = (dev > ROTATION_ROUNDING_TOL) | (np.linalg.det(R) <= 0)
    if np.any(bad):
        row = int(np.flatnonzero(bad)[0])
        raise PoseError(
            f"measured row {row}: the rotation entries are not a rotation matrix (max |RᵀR - I| "
            f"= {dev[row]:.3g}, det {np.linalg.det(R[row]):.3g}; rounded rotations pass up to "
            f"{ROTATION_ROUNDING_TOL:g})"
        )
    rounded = dev > ORTHONORMAL_TOL
    R = R.copy()
    if np.any(rounded):
        U, _, Vt = np.linalg.svd(R[rounded])
        R[rounded] = U @ Vt  # det > 0 was checked: U Vᵀ is the nearest rotation
    return R


def _check_result_robot(result: TrackResult, robot: Robot, where: str) -> None:
    info = result.robot or {}
    names = list(info.get("joint_names", []))
    frame = info.get("frame")
    if names and names != list(robot.joint_names):
        raise ResultFileError(
            f"{where} was recorded with joints {', '.join(names)}; {robot.name} has "
            f"{', '.join(robot.joint_names)}: the robot does not match the data"
        )
    if frame is not None and frame != robot.frame:
        raise ResultFileError(
            f'{where} measured frame "{frame}"; {robot.name} uses frame "{robot.frame}": the '
            f'robot does not match the data (load it with the same frame: --frame "{frame}", '
            f'frame="{frame}")'
        )
    if result.q.ndim != 2 or result.q.shape[1] != robot.nq:
        raise ResultFileError(
            f"{where} has q of shape {result.q.shape}; {robot.name} has nq = {robot.nq}"
        )


def result_pairs(result: TrackResult, *, iterations: bool | None = None) -> tuple[np.ndarray, ...]:
    """(q, measured) of a tracking result: every iteration's pairs when recorded.

    Args:
        result: A tracking result.
        iterations: True: require the per-iteration record; False: the grid points' pairs;
            None: the per-iteration record when it is there, else the grid points.

    Raises:
        ResultFileError: ``iterations=True`` and the result has no per-iteration record.
    """
    iq = getattr(result, "iteration_q", None)
    im = getattr(result, "iteration_measured", None)
    have = iq is not None and im is not None and len(iq) > 0
    if iterations and not have:
        raise ResultFileError(
            "the result has no per-iteration record; run track(..., record='iterations')"
        )
    if have and iterations is not False:
        return np.asarray(iq, dtype=float), np.asarray(im, dtype=float)
    return np.asarray(result.q, dtype=float), np.asarray(result.measured, dtype=float)


def _number(cell: str) -> float | None:
    """A CSV cell's number, or None (Python's float also takes "1_0" as 10: not here)."""
    if "_" in cell:
        return None
    try:
        return float(cell)
    except ValueError:
        return None


def read_poses_csv(path: str | Path, nq: int) -> tuple[np.ndarray, np.ndarray]:
    """(q (N, nq), measured (N, 12) or (N, 3)) from a CSV file (see the module docstring).

    Raises:
        ResultFileError: Missing, unreadable, or rows of the wrong width.
    """
    path = Path(path)
    if not path.is_file():
        raise ResultFileError(f"pose file {str(path)!r} does not exist")
    try:  # utf-8-sig: a byte-order mark is not part of the first cell
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ResultFileError(f"pose file {str(path)!r} cannot be read: {exc}") from exc
    rows = []
    seen = False
    for number, line in enumerate(lines, start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        first, seen = not seen, True
        cells = [c.strip() for c in text.split(",")]
        values = [_number(c) for c in cells]
        if first and all(v is None for v in values):
            continue  # a header line: no cell is a number
        if None in values:
            k = values.index(None)
            raise ResultFileError(
                f"{str(path)!r} line {number}, column {k + 1}: {cells[k][:30]!r} is not a number "
                "(rows are comma-separated numbers)"
            )
        rows.append(values)
    widths = {len(r) for r in rows}
    if not rows:
        raise ResultFileError(f"pose file {str(path)!r} has no data rows")
    if len(widths) != 1 or widths.pop() not in (nq + 12, nq + 3):
        raise ResultFileError(
            f"{str(path)!r}: rows need {nq} joint values then 12 pose12 or 3 position entries "
            f"({nq + 12} or {nq + 3} columns); found widths {sorted({len(r) for r in rows})}"
        )
    arr = np.array(rows)
    return arr[:, :nq], arr[:, nq:]


#: The files :func:`load_pairs` reads, by name: poses (CSV) and tracking results or pose pairs
#: (``.npz``).
DATA_SUFFIXES = (".csv", ".npz")
#: The arrays of a ``.npz`` of pose pairs.
PAIR_ARRAYS = ("q", "measured")


def read_pairs_npz(path: str | Path, nq: int) -> tuple[np.ndarray, np.ndarray]:
    """(q (N, nq), measured (N, 12) or (N, 3)) from a ``.npz`` of arrays ``q`` and ``measured``.

    Raises:
        ResultFileError: Unreadable, without those arrays, or of the wrong shapes.
    """
    path = Path(path)
    where = f"pose file {str(path)!r}"
    data = npzfile.read_arrays(path, ResultFileError, where)
    missing = [n for n in PAIR_ARRAYS if n not in data]
    if missing:
        raise ResultFileError(f"{where} has no array {', '.join(missing)}")
    q, x = data["q"], data["measured"]
    if q.ndim != 2 or q.shape[1] != nq:
        raise ResultFileError(f"{where}: q has shape {q.shape}; expected (N, {nq})")
    if x.ndim != 2 or x.shape[1] not in (12, 3) or len(x) != len(q):
        raise ResultFileError(
            f"{where}: measured has shape {x.shape}; expected ({len(q)}, 12) pose12 rows or "
            f"({len(q)}, 3) positions"
        )
    return q.astype(float), x.astype(float)


def load_pairs(
    robot: Robot, sources: Iterable[str | Path | TrackResult], *, iterations: bool | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(q, measured) stacked from tracking results, pose-pair ``.npz`` and CSV files.

    Tracking results may be objects or ``.npz`` files (see the module for the formats); when
    some sources have poses and others positions, all are used as positions.

    Raises:
        ResultFileError: A file that cannot be read, a result recorded on another robot or
            frame, or sources that mix poses and positions.
    """
    if iterations is not None:
        checks.flag("iterations", iterations)
    qs, xs = [], []
    for src in sources:
        if isinstance(src, TrackResult):
            where, result = "the tracking result", src
        else:
            path = checks.path("a calibration data source", src, ResultFileError)
            if path.suffix.lower() not in DATA_SUFFIXES:
                raise ResultFileError(
                    f"calibration data {str(path)!r}: its name ends in neither .csv (poses) nor "
                    ".npz (a tracking result or pose pairs), so it cannot be read; valid: .csv, "
                    ".npz"
                )
            if path.suffix.lower() == ".csv":
                q, x = read_poses_csv(path, robot.nq)
                qs.append(q)
                xs.append(x)
                continue
            names = npzfile.member_names(path)
            if names is not None and "meta_json" not in names:
                if not set(PAIR_ARRAYS) <= names:
                    raise ResultFileError(
                        f"{str(path)!r} holds arrays {', '.join(sorted(names))[:80]}: neither a "
                        "tracking result (TrackResult.save, fpik track --out) nor pose pairs "
                        "(numpy.savez(path, q=q, measured=measured))"
                    )
                q, x = read_pairs_npz(path, robot.nq)
                qs.append(q)
                xs.append(x)
                continue
            where, result = repr(str(path)), TrackResult.load(path)
        _check_result_robot(result, robot, where)
        q, x = result_pairs(result, iterations=iterations)
        qs.append(q)
        xs.append(x)
    if not qs:
        raise ResultFileError("no calibration data given: pass result or pose files")
    widths = {x.shape[1] for x in xs}
    if len(widths) > 1:
        xs = [x[:, 9:] if x.shape[1] == 12 else x for x in xs]  # positions are common to both
    return np.vstack(qs), np.vstack(xs)


def split_holdout(
    n: int, holdout: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(fitted, held-out) sample indices: ``holdout`` of n samples, at least one if > 0.

    Raises:
        ParameterError: holdout outside [0, 1), or one that leaves no sample to fit.
    """
    h = checks.real("holdout", holdout, least=0.0, below=1.0)
    count = round(h * n)
    if h > 0 and count == 0:
        count = 1
    if count >= n:
        raise ParameterError(f"holdout {h:g} of {n} samples leaves none to fit")
    order = rng.permutation(n)
    return np.sort(order[count:]), np.sort(order[:count])


__all__ = [
    "DATA_SUFFIXES",
    "MEASURES",
    "ROTATION_ROUNDING_TOL",
    "SIGMA_MIN",
    "SIGMA_POSITION_MAX",
    "SIGMA_ROTATION_MAX",
    "check_follows_arm",
    "check_samples",
    "limits_note",
    "load_pairs",
    "read_pairs_npz",
    "read_poses_csv",
    "result_pairs",
    "split_holdout",
]
