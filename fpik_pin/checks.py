"""Checks of public parameters: type, finiteness and range, with one-line ParameterErrors.

Bools are not numbers here (``True`` is not an iteration count), numpy scalars are, and every
message shows the value given with ``repr`` (so ``'8'`` is not mistaken for ``8``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin.exceptions import ParameterError


def _shown(value: Any) -> str:
    """The repr of ``value`` on one line, at most 60 characters."""
    return " ".join(repr(value).split())[:60]


def is_whole(value: Any) -> bool:
    """An int or numpy integer, not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def is_real(value: Any) -> bool:
    """An int, float or numpy real number, not a bool."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def whole(name: str, value: Any, least: int = 0, most: int | None = None) -> int:
    """``value`` as an int, checked: a whole number in [least, most].

    Raises:
        ParameterError: Not a whole number (a bool, a float, a string), or out of range.
    """
    upper = "" if most is None else f" and <= {most:g}"
    if not is_whole(value) or value < least or (most is not None and value > most):
        raise ParameterError(
            f"{name} must be a whole number >= {least}{upper}, got {_shown(value)}"
        )
    return int(value)


def bounds_text(
    above: float | None = None,
    least: float | None = None,
    most: float | None = None,
    below: float | None = None,
) -> str:
    """The bounds :func:`within` checks, as a message says them (``"> 0 and <= 1"``)."""
    parts = [f"> {above:g}"] if above is not None else []
    parts += [f">= {least:g}"] if least is not None else []
    parts += [f"<= {most:g}"] if most is not None else []
    parts += [f"< {below:g}"] if below is not None else []
    return " and ".join(parts)


def within(
    v: float,
    above: float | None = None,
    least: float | None = None,
    most: float | None = None,
    below: float | None = None,
) -> bool:
    """Whether the number v is > above, >= least, <= most and < below (each when given)."""
    return not (
        (above is not None and not v > above)
        or (least is not None and v < least)
        or (most is not None and v > most)
        or (below is not None and not v < below)
    )


def real(
    name: str,
    value: Any,
    *,
    above: float | None = None,
    least: float | None = None,
    most: float | None = None,
    below: float | None = None,
) -> float:
    """``value`` as a float, checked: a finite real number > above, >= least, <= most, < below.

    Raises:
        ParameterError: Not a real number (a bool, a string, complex), not finite, or out of
            range.
    """
    bounds = dict(above=above, least=least, most=most, below=below)
    text = bounds_text(**bounds)
    wanted = f"a finite number {text}" if text else "a finite number"
    try:
        v = float(value) if is_real(value) else math.nan
    except OverflowError:  # an int beyond a float's range
        v = math.nan
    if not math.isfinite(v) or not within(v, **bounds):
        raise ParameterError(f"{name} must be {wanted}, got {_shown(value)}")
    return v


def positive_pair(name: str, value: Any, meaning: str) -> tuple[float, float]:
    """``value`` as two finite numbers > 0 (a tuple or list of two), e.g. (shift, turn).

    Args:
        name: The parameter's name.
        value: What was given.
        meaning: What the two are, for the message (e.g. ``"(shift, turn): ..."``).

    Raises:
        ParameterError: Not a sequence of two, or either not a number > 0.
    """
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
        raise ParameterError(f"{name} must be {meaning}, both > 0, got {_shown(value)}")
    return (real(f"{name}[0]", value[0], above=0.0), real(f"{name}[1]", value[1], above=0.0))


def flag(name: str, value: Any) -> bool:
    """``value`` checked to be a bool (True or False, numpy's too)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be True or False, got {_shown(value)}")
    return bool(value)


def choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` checked to be one of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(f"{name} {_shown(value)} is not one of: {', '.join(choices)}")
    return value


def path(name: str, value: Any, error: type[Exception] = ParameterError) -> Path:
    """``value`` as a Path: a str or os.PathLike (not bytes, not a number, not empty).

    A leading ``~`` is the user's home directory, as in a shell.

    Raises:
        error: Anything else.
    """
    if not isinstance(value, (str, os.PathLike)) or not str(value):
        raise error(f"{name} must be a file path (str or Path), got {_shown(value)}")
    return Path(value).expanduser()


def robot(name: str, value: Any, error: type[Exception] = ParameterError) -> Any:
    """``value`` checked to be a :class:`fpik_pin.Robot`."""
    from fpik_pin.robot import Robot

    if not isinstance(value, Robot):
        raise error(f"{name} must be a fpik_pin Robot, got {type(value).__name__}")
    return value


def text(name: str, value: Any) -> str:
    """``value`` checked to be a str."""
    if not isinstance(value, str):
        raise ParameterError(f"{name} must be a str, got {_shown(value)}")
    return value


def paths(name: str, value: Any, error: type[Exception] = ParameterError) -> list[str]:
    """``value`` as a list of path strings: a sequence of str/PathLike (a str alone is not).

    Raises:
        error: A str or bytes (whose characters would be taken as paths), a non-sequence, or
            an entry that is not a path.
    """
    if isinstance(value, (str, bytes, os.PathLike)) or not isinstance(value, (list, tuple)):
        raise error(f"{name} must be a list of directories, got {_shown(value)}")
    return [str(path(f"{name}[{i}]", v, error)) for i, v in enumerate(value)]


def generator(name: str, value: Any) -> np.random.Generator:
    """``value`` checked to be a numpy.random.Generator."""
    if not isinstance(value, np.random.Generator):
        raise ParameterError(
            f"{name} must be a numpy.random.Generator (numpy.random.default_rng(seed)), got "
            f"{type(value).__name__}"
        )
    return value


def real_array(name: str, value: Any, error: type[Exception] = ParameterError) -> np.ndarray:
    """``value`` as a float array; complex, bool, object and string arrays are refused.

    Raises:
        error: Anything that is not an array of real numbers (its shape is not checked).
    """
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be an array of real numbers, got {_shown(value)}") from exc
    if arr.dtype.kind not in "fiu":
        raise error(f"{name} must hold real numbers, got dtype {arr.dtype} ({_shown(value)})")
    return arr.astype(float, copy=False)


def shape_text(shape: tuple[int | None, ...]) -> str:
    """A shape as a message says it: ``(3, 6)``, ``(any, 12)`` (None: any length), ``(4,)``."""
    parts = ["any" if n is None else str(n) for n in shape]
    return f"({parts[0]},)" if len(parts) == 1 else f"({', '.join(parts)})"


def finite_array(
    name: str,
    value: Any,
    shape: tuple[int | None, ...],
    error: type[Exception] = ParameterError,
    *,
    what: str = "numbers",
) -> np.ndarray:
    """``value`` as a float array of ``shape`` whose entries are all finite.

    Args:
        name: The parameter's name, for the message.
        value: What was given.
        shape: The shape wanted; an entry None takes any length on that axis.
        error: The exception raised.
        what: What the entries are, with their units, for the message (``"twists [m, rad]"``).

    Returns:
        The array as :func:`real_array` gives it (not a copy when ``value`` is a float array).

    Raises:
        error: Not real numbers (as :func:`real_array`), another shape, or a NaN or infinite
            entry (the message names where).
    """
    arr = real_array(name, value, error)
    wanted = f"{name} must be finite {what} of shape {shape_text(shape)}"
    fits = arr.ndim == len(shape) and all(
        n is None or n == m for n, m in zip(shape, arr.shape, strict=True)
    )
    if not fits:
        raise error(f"{wanted}, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        where = np.argwhere(bad)[:4]
        at = [int(i[0]) if arr.ndim == 1 else tuple(int(x) for x in i) for i in where]
        raise error(f"{wanted}, got non-finite entries at {at}{' ...' if bad.sum() > 4 else ''}")
    return arr


__all__ = [
    "bounds_text",
    "choice",
    "finite_array",
    "flag",
    "generator",
    "is_real",
    "is_whole",
    "path",
    "paths",
    "positive_pair",
    "real",
    "real_array",
    "robot",
    "shape_text",
    "text",
    "whole",
    "within",
]
