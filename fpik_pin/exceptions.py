"""The package's exception hierarchy.

Every error fpik_pin raises on purpose derives from :class:`FpikError`, so a caller can catch
all of them at once and the CLI can turn them into one line on stderr and exit code 2.
"""

from __future__ import annotations

from collections.abc import Iterable


def _name_list(names: Iterable[str], limit: int = 40) -> str:
    """Joins names for an error message, eliding the middle of very long lists."""
    names = list(names)
    if len(names) > limit:
        head, tail = names[: limit // 2], names[-limit // 4 :]
        return ", ".join([*head, f"... ({len(names) - len(head) - len(tail)} more)", *tail])
    return ", ".join(names)


class FpikError(Exception):
    """Base class of every error raised by fpik_pin."""


class URDFError(FpikError):
    """A URDF file is missing, unreadable or malformed."""


class FrameNotFoundError(FpikError):
    """A frame name that the model does not have.

    Attributes:
        name: The requested frame name.
        valid: The frame names the model has.
    """

    def __init__(self, name: str, valid: Iterable[str]):
        self.name = name
        self.valid = list(valid)
        super().__init__(f'Frame "{name}" not found; frames: {_name_list(self.valid)}')

    def __reduce__(self):  # rebuilt from its fields (a process pool sends exceptions back)
        return (type(self), (self.name, self.valid))


class UnsupportedJointError(FpikError):
    """A joint type (or feature, such as mimic) that the solvers cannot handle."""


class RobotNotFoundError(FpikError):
    """A robot name or source that is unknown or not a supported serial arm.

    Attributes:
        name: The requested name.
        valid: The names that would be accepted.
    """

    def __init__(self, name: str, valid: Iterable[str], hint: str = ""):
        self.name = name
        self.valid = list(valid)
        self.hint = hint
        message = f'Robot "{name}" not available; arms: {_name_list(self.valid)}'
        super().__init__(f"{message}; {hint}" if hint else message)

    def __reduce__(self):  # rebuilt from its fields (a process pool sends exceptions back)
        return (type(self), (self.name, self.valid, self.hint))


class ConfigurationError(FpikError):
    """A joint configuration of the wrong size or with non-finite entries."""


class PoseError(FpikError):
    """A target or measured pose that is not a valid pose12 vector."""


class ParameterError(FpikError):
    """A solver, plant or schedule parameter outside its valid range."""


class TrajectoryError(FpikError):
    """A trajectory (array or file) that is empty, malformed or inconsistent."""


class MeasurementError(FpikError):
    """A plant could not deliver a measurement (a lost or invalid sensor reading)."""


class ResultFileError(FpikError):
    """A saved result file that is missing, truncated or does not match the robot."""


class OutputError(FpikError, OSError):
    """An output file cannot be written: a directory in the way, no permission, disk full.

    Also an :class:`OSError`, which is what callers caught before it existed.
    """


class BatchError(FpikError):
    """Tasks of a batch failed; the others' results are kept.

    Attributes:
        results: One entry per task: its result, or None where it failed.
        failures: The failed tasks (index, error type, message), in task order.
    """

    def __init__(self, message: str, results: list, failures: list):
        super().__init__(message)
        self.results = results
        self.failures = failures

    def __reduce__(self):
        return (type(self), (str(self), self.results, self.failures))


class StepRejectedError(FpikError):
    """The solver proposed a q that the commit rule refuses (non-finite, or diverged).

    Attributes:
        code: :data:`fpik_pin.kernels.common.NON_FINITE` or ``DIVERGED``.
    """

    def __init__(self, message: str, code: int):
        super().__init__(message)
        self.code = code

    def __reduce__(self):  # the code travels too (a process pool sends exceptions back)
        return (type(self), (str(self), self.code))


class TrackingError(FpikError):
    """A run's tracking error passed the bound it was given (a watchdog on the loop).

    Raised by :meth:`fpik_pin.Tracker.observe` with ``max_position_error`` or
    ``max_orientation_error`` set: a diverging solver, a model far off, a sensor that moved;
    and with ``max_model_residual`` set: a reading far from the model's prediction at its q.

    Attributes:
        kind: ``"position"`` [m], ``"orientation"`` [rad] or ``"model"`` [m].
        error: The error of the reading that passed the bound.
        bound: The bound.
    """

    def __init__(self, message: str, kind: str, error: float, bound: float):
        super().__init__(message)
        self.kind, self.error, self.bound = kind, error, bound

    def __reduce__(self):  # its fields travel too (a process pool sends exceptions back)
        return (type(self), (str(self), self.kind, self.error, self.bound))


__all__ = [
    "BatchError",
    "ConfigurationError",
    "FpikError",
    "FrameNotFoundError",
    "MeasurementError",
    "OutputError",
    "ParameterError",
    "PoseError",
    "ResultFileError",
    "RobotNotFoundError",
    "StepRejectedError",
    "TrackingError",
    "TrajectoryError",
    "URDFError",
    "UnsupportedJointError",
]
