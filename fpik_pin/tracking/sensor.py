"""The driver's side of the sensor boundary: reading the plant, and what counts as a reading."""

from __future__ import annotations

import numpy as np

from fpik_pin.exceptions import MeasurementError
from fpik_pin.plant import Plant

#: A measured rotation further than this from orthonormal (max |RᵀR - I|) is a dropped reading.
MEASURED_ROTATION_TOL = 1e-3


class Reader:
    """Reads the plant, counting measurements and turning lost readings into drops.

    Attributes:
        measurements: Readings asked for.
        dropped: Readings lost: a :class:`~fpik_pin.exceptions.MeasurementError`, a
            non-finite pose, or a rotation that is not one.
        last_drop: Why the last reading was dropped ("" before any).
        position_only: A reading of 3 values (a position-only sensor) was seen.
    """

    def __init__(self, plant: Plant):
        self.plant = plant
        self.measurements = 0
        self.dropped = 0
        self.last_drop = ""
        self.position_only = False

    def _drop(self, why: str) -> None:
        self.dropped += 1
        self.last_drop = why

    def read(self, q: np.ndarray) -> np.ndarray | None:
        """The measured pose12 at q (a copy the plant cannot change), or None when lost.

        Raises:
            MeasurementError: The plant failed in a way that is not a lost reading (any
                other exception), or returned something that is not a pose12.
        """
        self.measurements += 1
        try:
            reading = self.plant.measure(q.copy())  # a plant that writes into q changes no state
        except MeasurementError as exc:
            self._drop(f"the plant said: {exc}")
            return None
        except Exception as exc:  # a plant fault, not a lost reading: stop with a clear error
            first_line = (str(exc).splitlines() or [""])[0]
            raise MeasurementError(
                f"{type(self.plant).__name__}.measure raised {type(exc).__name__}: {first_line}"
            ) from exc
        if is_position_only(reading):
            self.position_only = True
        f, why = check_reading(reading)
        if f is None:
            self._drop(why)
        return f


def check_reading(reading: object) -> tuple[np.ndarray | None, str]:
    """A plant's reading as a pose12 copy, or (None, why) when it is as good as lost.

    A position-only reading (3 values [m]) becomes a pose12 with an identity rotation: its
    rotation entries carry no information, and the task must weight them 0 (see
    :func:`is_position_only`).

    Raises:
        MeasurementError: Not numeric, or not of shape (12,) or (3,): a broken plant, not a
            lost reading.
    """
    if reading is None:
        return None, "the plant returned None"
    try:
        # A copy: a plant may hand out one buffer and overwrite it on the next reading.
        f = np.array(reading)
        if f.dtype.kind not in "fiu":  # complex (its imaginary part would be lost), text, ...
            raise TypeError(f.dtype)
        f = f.astype(float, copy=False)
    except (TypeError, ValueError) as exc:
        shown = " ".join(repr(reading).split())[:40]
        raise MeasurementError(
            f"plant returned {type(reading).__name__} {shown}, not a numeric pose"
        ) from exc
    if f.shape == (3,):
        f = stand_in_pose12(f)
    if f.shape != (12,):
        raise MeasurementError(
            f"plant returned shape {f.shape}; a pose12 of shape (12,) or a position (3,) is needed"
        )
    if not np.isfinite(f).all():
        return None, "the reading was not finite"
    if not is_rotation(f[:9].tolist()):
        return None, (
            f"its rotation was not orthonormal with det +1 (within {MEASURED_ROTATION_TOL:g})"
        )
    return f, ""


def is_position_only(reading: object) -> bool:
    """Whether a reading is a position-only one (3 values); a ragged one is not."""
    try:
        return np.shape(reading) == (3,)
    except ValueError:  # ragged nested sequences: check_reading names them
        return False


def stand_in_pose12(position: np.ndarray) -> np.ndarray:
    """A position [m] as a pose12 with an identity rotation, which a task must not weight."""
    return np.concatenate((np.eye(3).ravel(), position))


def weights_rotation(F: np.ndarray) -> bool:
    """Whether task weights F (12 entries, pose12 order) weight a rotation entry."""
    return bool(np.any(np.asarray(F, dtype=float)[:9] != 0))


def check_position_task(F: np.ndarray, solver_name: str) -> None:
    """A position-only reading needs zero task weights on the rotation entries.

    Raises:
        MeasurementError: F weights a rotation entry (the reading has none).
    """
    if weights_rotation(F):
        raise MeasurementError(
            f"the plant gives position-only readings (3 values) but solver {solver_name} "
            "weights the rotation: give it F = 0 on the 9 rotation entries "
            "(F=[0]*9+[1]*3, --F 0,0,0,0,0,0,0,0,0,1,1,1)"
        )


def is_rotation(r: list[float]) -> bool:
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


def first_reading(reader: Reader, q0: np.ndarray) -> np.ndarray:
    """The reading at q0, which a run cannot start without.

    Raises:
        MeasurementError: It was lost (the message says why).
    """
    f = reader.read(q0)
    if f is None:
        raise MeasurementError(
            f"the first measurement (at q0) failed: {reader.last_drop}; cannot start"
        )
    return f


__all__ = [
    "MEASURED_ROTATION_TOL",
    "Reader",
    "check_position_task",
    "check_reading",
    "first_reading",
    "is_position_only",
    "is_rotation",
    "stand_in_pose12",
    "weights_rotation",
]
