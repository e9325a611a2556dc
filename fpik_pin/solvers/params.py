"""Declared solver parameters: one object per parameter carries its default, rule and help.

A solver class declares each parameter once, as a class attribute::

    class MySolver(Solver):
        gain = Real(1.0, "fraction of the step taken", gt=0)

:class:`~fpik_pin.solvers.base.Solver` derives from these declarations the constructor's
validation, :meth:`~fpik_pin.solvers.base.Solver.params`, the class docstring's parameter list,
and ``fpik_pin.cli`` derives the solver's command-line options. An instance holds the validated
values under the same names (``solver.gain`` is a float; ``MySolver.gain`` the declaration).
"""

from __future__ import annotations

import abc
import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

from fpik_pin.exceptions import ParameterError

#: The largest integer parameter: the compiled lane packs parameters as floats (exact to 2**53).
INTEGER_MAX = 2**53


def _plain_number(value: Any) -> Any:
    """A 0-d numeric array as its scalar (so ``np.array(0.1)`` counts as a number)."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        return value.item()
    return value


def _is_number(value: Any) -> bool:
    """A real number that is not a bool (True is not a gain)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


class Param(abc.ABC):
    """One declared parameter of a solver.

    Args:
        default: The value used when the parameter is not given.
        help: One line for the CLI and the docstring (what it is, not its range).
        unit: Unit for the help, e.g. ``"m"`` or ``"rad or m"``; empty when dimensionless.
        metavar: The CLI placeholder (default: one for the kind).
    """

    #: The CLI placeholder when none is given.
    default_metavar = "X"

    def __init__(self, default: Any, help: str, *, unit: str = "", metavar: str | None = None):
        self.default = default
        self.help = help
        self.unit = unit
        self.metavar = metavar or self.default_metavar
        self.name = "?"

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name
        self.validate(self.default)  # a bad default is a bug of the declaration

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name}={self.default!r})"

    @abc.abstractmethod
    def valid(self) -> str:
        """What is valid, for messages: e.g. ``a finite number > 0``."""

    def cli_valid(self) -> str:
        """What is valid on the command line (where there is no None); empty for a switch."""
        return self.valid()

    @abc.abstractmethod
    def validate(self, value: Any) -> Any:
        """The value as the solver stores it.

        Raises:
            ParameterError: ``value`` is invalid (the message names the parameter and
                what is valid).
        """

    def from_text(self, text: str) -> Any:
        """CLI text converted to the parameter's type (not yet validated)."""
        return text

    def parse(self, text: str) -> Any:
        """CLI text converted and validated."""
        return self.validate(self.from_text(text))

    def to_json(self, value: Any) -> Any:
        """The stored value in plain JSON types."""
        return value

    def rule(self) -> tuple:
        """What validation depends on: declarations with equal rules accept the same values."""
        return (type(self),)

    def cli_kwargs(self) -> dict[str, Any]:
        """``add_argument`` keywords besides the type (metavar, choices, action)."""
        return {"metavar": self.metavar}

    def default_text(self) -> str:
        """The default for help texts; empty when it says nothing (None, False)."""
        if self.default is None or self.default is False:
            return ""
        if isinstance(self.default, float):
            return f"{self.default:g}"
        return str(self.default)

    def describe(self) -> str:
        """One line for the docstring: help, unit, valid values, default."""
        unit = f" [{self.unit}]" if self.unit else ""
        default = self.default_text() or repr(self.default)
        return f"{self.help}{unit}; {self.valid()}. Default {default}."

    def _fail(self, value: Any) -> ParameterError:
        shown = " ".join(repr(value).split())[:60]  # one line, also for an array
        return ParameterError(f"{self.name} must be {self.valid()}, got {shown}")


class Real(Param):
    """A finite real number within bounds (bools and strings are not numbers).

    Args:
        gt, ge, lt, le: Bounds: > gt, >= ge, < lt, <= le (None: no bound).
        words: Strings accepted besides numbers, e.g. ``("auto",)``.
        optional: None is accepted (e.g. "never").
    """

    def __init__(
        self,
        default: Any,
        help: str,
        *,
        unit: str = "",
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
        words: Sequence[str] = (),
        optional: bool = False,
        metavar: str | None = None,
    ):
        self.gt, self.ge, self.lt, self.le = gt, ge, lt, le
        self.words = tuple(words)
        self.optional = optional
        super().__init__(default, help, unit=unit, metavar=metavar)

    def rule(self) -> tuple:
        """See :meth:`Param.rule`."""
        return (type(self), self.gt, self.ge, self.lt, self.le, self.words, self.optional)

    def valid(self, *, none: bool = True) -> str:
        """See :meth:`Param.valid` (``none=False``: without "or None")."""
        bounds = [
            f"{op} {bound:g}"
            for op, bound in ((">", self.gt), (">=", self.ge), ("<", self.lt), ("<=", self.le))
            if bound is not None
        ]
        text = "a finite number" + (" " + " and ".join(bounds) if bounds else "")
        extra = [f'"{w}"' for w in self.words] + (["None"] if self.optional and none else [])
        return text + "".join(f" or {e}" for e in extra)

    def cli_valid(self) -> str:
        """See :meth:`Param.cli_valid`."""
        return self.valid(none=False)

    def _in_bounds(self, v: float) -> bool:
        return (
            math.isfinite(v)
            and (self.gt is None or v > self.gt)
            and (self.ge is None or v >= self.ge)
            and (self.lt is None or v < self.lt)
            and (self.le is None or v <= self.le)
        )

    def validate(self, value: Any) -> Any:
        """See :meth:`Param.validate`; a number comes back as a float."""
        if value is None and self.optional:
            return None
        if isinstance(value, str):
            if value in self.words:
                return value
            raise self._fail(value)
        value = _plain_number(value)
        try:
            v = float(value) if _is_number(value) else math.nan
        except OverflowError:  # an int beyond a float's range
            v = math.nan
        if not self._in_bounds(v):
            raise self._fail(value)
        return v

    def from_text(self, text: str) -> Any:
        """See :meth:`Param.from_text`."""
        word = text.strip().lower()
        if word in self.words:
            return word
        try:
            return float(text)
        except ValueError:
            return text


class Integer(Param):
    """An integer >= ``ge`` (an integral float such as 6.0 is accepted; 6.5, NaN, True are not)."""

    default_metavar = "N"

    def __init__(self, default: int, help: str, *, ge: int, unit: str = ""):
        self.ge = ge
        super().__init__(default, help, unit=unit)

    def rule(self) -> tuple:
        """See :meth:`Param.rule`."""
        return (type(self), self.ge)

    def valid(self) -> str:
        """See :meth:`Param.valid`."""
        return f"an integer >= {self.ge}"

    def validate(self, value: Any) -> int:
        """See :meth:`Param.validate`."""
        value = _plain_number(value)
        if not _is_number(value):
            raise self._fail(value)
        if isinstance(value, numbers.Integral):  # exact, also beyond a float's range
            v = value
        else:
            v = float(value)
            if not (math.isfinite(v) and v.is_integer()):
                raise self._fail(value)
        if v < self.ge:
            raise self._fail(value)
        if v > INTEGER_MAX:
            raise ParameterError(f"{self.name} must be an integer <= 2**53, got {value!r:.30}")
        return int(v)

    def from_text(self, text: str) -> Any:
        """See :meth:`Param.from_text`."""
        try:
            return int(text)
        except ValueError:
            return text


class Flag(Param):
    """True or False (not 0, 1, "no"): on the CLI a switch that sets the non-default value."""

    def __init__(self, default: bool, help: str):
        super().__init__(default, help)

    def valid(self) -> str:
        """See :meth:`Param.valid`."""
        return "True or False"

    def cli_valid(self) -> str:
        """See :meth:`Param.cli_valid`."""
        return ""

    def validate(self, value: Any) -> bool:
        """See :meth:`Param.validate`."""
        if not isinstance(value, (bool, np.bool_)):
            raise self._fail(value)
        return bool(value)

    def from_text(self, text: str) -> Any:
        """See :meth:`Param.from_text`: ``true`` / ``false`` (any case)."""
        return {"true": True, "false": False}.get(text.strip().lower(), text)

    def cli_kwargs(self) -> dict[str, Any]:
        """See :meth:`Param.cli_kwargs`: a switch (``--name`` or ``--no-name``)."""
        return {"action": "store_const", "const": not self.default}


class Choice(Param):
    """One of a fixed set of names."""

    def __init__(self, default: str, help: str, choices: Sequence[str]):
        self.choices = tuple(choices)
        super().__init__(default, help)

    def rule(self) -> tuple:
        """See :meth:`Param.rule`."""
        return (type(self), self.choices)

    def valid(self) -> str:
        """See :meth:`Param.valid`."""
        return "one of: " + ", ".join(self.choices)

    def validate(self, value: Any) -> str:
        """See :meth:`Param.validate`."""
        if not isinstance(value, str) or value not in self.choices:
            raise self._fail(value)
        return value

    def cli_kwargs(self) -> dict[str, Any]:
        """See :meth:`Param.cli_kwargs`."""
        return {"choices": self.choices}


class Weights(Param):
    """Diagonal weights with entries in (0, 1]: one number for all, or one per entry.

    Args:
        size: Number of entries (12 for task weights), or None when it is the robot's nq and
            known only at :meth:`~fpik_pin.solvers.base.Solver.reset` (see :meth:`sized`).
        help: As for :class:`Param`. The default is None: every entry 1.
        allow_zero: Entries may be 0 (in [0, 1], not all 0): a zero task weight drops that
            entry from the task (F = 0 on the rotation entries: a position-only task).
    """

    #: Entries must lie in (LOW, HIGH] ([LOW, HIGH], not all LOW, with ``allow_zero``).
    LOW, HIGH = 0.0, 1.0

    def __init__(
        self,
        size: int | None,
        help: str,
        *,
        metavar: str | None = None,
        allow_zero: bool = False,
    ):
        self.size = size
        self.allow_zero = allow_zero
        super().__init__(None, help, metavar=metavar)

    def __set_name__(self, owner: type, name: str) -> None:
        super().__set_name__(owner, name)
        if self.metavar == Param.default_metavar:
            self.metavar = name

    def rule(self) -> tuple:
        """See :meth:`Param.rule`."""
        return (type(self), self.size, self.allow_zero)

    def valid(self) -> str:
        """See :meth:`Param.valid`."""
        count = "nq" if self.size is None else str(self.size)
        return f"one number or {count} numbers, entries in {self._span()}"

    def _span(self) -> str:
        if self.allow_zero:
            return f"[{self.LOW:g}, {self.HIGH:g}] (not all {self.LOW:g})"
        return f"({self.LOW:g}, {self.HIGH:g}]"

    def default_text(self) -> str:
        """See :meth:`Param.default_text`."""
        return "all 1"

    def validate(self, value: Any) -> np.ndarray | None:
        """See :meth:`Param.validate`: a (size,) array, or the given entries when sized later."""
        if value is None:
            return None if self.size is None else np.ones(self.size)
        given = value
        value = _plain_number(value)
        if isinstance(value, (list, tuple)):
            ok = all(_is_number(_plain_number(v)) for v in value)
        elif isinstance(value, np.ndarray):
            ok = value.ndim == 1 and value.dtype.kind in "iuf"
        else:
            ok = _is_number(value)
            value = [value]
        if not ok or len(value) == 0:
            raise self._fail(given)
        arr = np.array(value, dtype=float)
        low = np.any(arr < self.LOW) if self.allow_zero else np.any(arr <= self.LOW)
        if not np.all(np.isfinite(arr)) or low or np.any(arr > self.HIGH):
            raise ParameterError(
                f"{self.name} entries must lie in {self._span()}, got {arr.tolist()}"
            )
        if self.allow_zero and not np.any(arr > self.LOW):
            raise ParameterError(
                f"{self.name} must have at least one entry > 0, got {arr.tolist()}"
            )
        return arr if self.size is None else self.sized(arr, self.size)

    def sized(self, spec: np.ndarray | None, size: int) -> np.ndarray:
        """Validated weights ``spec`` for ``size`` entries: a scalar fills them, None is all 1.

        Raises:
            ParameterError: ``spec`` has another number of entries than 1 or ``size``.
        """
        if spec is None:
            return np.ones(size)
        if spec.size == 1:
            return np.full(size, float(spec[0]))
        if spec.size != size:
            raise ParameterError(f"{self.name} has {spec.size} entries; expected 1 or {size}")
        return spec.copy()

    def to_json(self, value: Any) -> Any:
        """See :meth:`Param.to_json`."""
        return None if value is None else np.asarray(value).tolist()

    def from_text(self, text: str) -> Any:
        """See :meth:`Param.from_text`: one number or a comma list."""
        try:
            return [float(p) for p in text.replace(" ", "").split(",")]
        except ValueError:
            return text


__all__ = ["Choice", "Flag", "Integer", "Param", "Real", "Weights"]
