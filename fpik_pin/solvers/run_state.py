"""A solver's run state saved and put back: how a step whose reading is lost is undone.

A solver names in ``run_state`` the attributes that carry one step's outcome to the next (the
FPI's previous pair, Broyden's learned correction, the secant's filters and probe). :func:`save`
copies them; :func:`restore` puts every one back as saved. Arrays get their saved contents
back in place, and an attribute rebound since gets its saved array again: a compiled kernel's
state array, shared with the kernel, stays the same object. A helper object that holds state
(the secant's error filters) names its own ``run_state`` in turn.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Values saved as they are: immutable.
_PLAIN = (type(None), bool, int, float, str, np.floating, np.integer)


def save(owner: Any, names: tuple[str, ...]) -> tuple:
    """The attributes ``names`` of ``owner``, saved for :func:`restore`.

    Raises:
        TypeError: A value that is none of an array, a tuple, an immutable scalar, or an object
            that names its own ``run_state`` (the solver's declaration is wrong).
    """
    return tuple((name, _save(getattr(owner, name), owner, name)) for name in names)


def restore(owner: Any, saved: tuple) -> None:
    """``owner``'s attributes as :func:`save` found them (arrays refilled in place)."""
    for name, value in saved:
        setattr(owner, name, _restore(value))


def _save(value: Any, owner: Any, name: str) -> tuple:
    if isinstance(value, np.ndarray):
        return ("array", value, value.copy())
    if isinstance(value, _PLAIN):
        return ("plain", value)
    if isinstance(value, tuple):
        return ("tuple", tuple(_save(v, owner, name) for v in value))
    inner = getattr(value, "run_state", None)
    if isinstance(inner, tuple):
        return ("object", value, save(value, inner))
    raise TypeError(
        f"{type(owner).__name__}.{name} is a {type(value).__name__}: run state must be arrays, "
        "tuples, immutable scalars, or objects that name their own run_state"
    )


def _restore(saved: tuple) -> Any:
    kind = saved[0]
    if kind == "array":
        _, array, contents = saved
        np.copyto(array, contents)
        return array
    if kind == "plain":
        return saved[1]
    if kind == "tuple":
        return tuple(_restore(v) for v in saved[1])
    _, obj, inner = saved
    restore(obj, inner)
    return obj


__all__ = ["restore", "save"]
