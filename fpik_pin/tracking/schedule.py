"""How many internal iterations each grid point gets (the paper: 60 at the first 10, then 10)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fpik_pin.exceptions import ParameterError

#: At most this many iterations in one run: every iteration keeps a row of diagnostics.
MAX_ITERATIONS = 10**8


@dataclass(frozen=True)
class Schedule:
    """How many internal iterations each grid point gets.

    The paper (Section 3): 60 at the first 10 grid points, then 10.

    Attributes:
        first: Iterations at each of the first ``first_points`` grid points, >= 1.
        first_points: How many grid points get ``first``, >= 0.
        rest: Iterations at every later grid point, >= 1.
    """

    first: int = 60
    first_points: int = 10
    rest: int = 10

    def __post_init__(self):
        for name, least in (("first", 1), ("first_points", 0), ("rest", 1)):
            value = getattr(self, name)
            if (
                isinstance(value, (bool, np.bool_))
                or not isinstance(value, (int, np.integer))
                or not least <= value <= MAX_ITERATIONS
            ):
                raise ParameterError(
                    f"schedule {name} must be an integer from {least} to {MAX_ITERATIONS:g}, "
                    f"got {value!r}"
                )

    def __call__(self, k: int) -> int:
        """Iterations at grid point k (a whole number >= 0)."""
        if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)) or k < 0:
            raise ParameterError(f"grid point k must be a whole number >= 0, got {k!r:.40}")
        return self.first if k < self.first_points else self.rest

    def to_dict(self) -> dict[str, int]:
        """For result metadata."""
        return {
            "first": int(self.first),
            "first_points": int(self.first_points),
            "rest": int(self.rest),
        }


PAPER_SCHEDULE = Schedule()


def iteration_counts(schedule: Schedule | Callable[[int], int], grid_points: int) -> list[int]:
    """The iterations of every grid point, checked: whole numbers >= 1, bounded in total.

    Raises:
        ParameterError: ``schedule`` is not callable, or returns something else.
    """
    if not callable(schedule):
        raise ParameterError(
            f"schedule must be a Schedule or a callable k -> iterations, got {schedule!r:.60}"
        )
    counts = []
    total = 0
    for k in range(grid_points):
        try:
            n = schedule(k)
        except Exception as exc:  # the caller's function: named, not a traceback
            raise ParameterError(
                f"schedule({k}) raised {type(exc).__name__}: {' '.join(str(exc).split())[:80]}"
            ) from exc
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ParameterError(
                f"schedule({k}) must be a whole number of iterations >= 1, got {n!r:.40}"
            )
        total += int(n)
        if total > MAX_ITERATIONS:
            raise ParameterError(
                f"the schedule asks for more than {MAX_ITERATIONS:g} iterations in one run"
            )
        counts.append(int(n))
    return counts


__all__ = ["MAX_ITERATIONS", "PAPER_SCHEDULE", "Schedule", "iteration_counts"]
