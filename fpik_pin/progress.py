"""Progress bars: the one place that decides whether a tqdm bar is drawn.

A bar is drawn only when it is wanted (not ``--quiet``) and its stream is a terminal: a log
file, a pipe or a CI console gets no bar (a bar there is a wall of carriage returns).
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from typing import IO, Any


def on_terminal(stream: IO | None = None) -> bool:
    """True when ``stream`` (default: stderr, read at call time) is an interactive terminal."""
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty is not None and isatty())
    except (ValueError, OSError):  # a closed or detached stream
        return False


def progress_bar(
    iterable: Iterable | None = None, *, enabled: bool = True, file: IO | None = None, **kwargs: Any
):
    """A tqdm bar over ``iterable`` (or ``total=``), drawn on a terminal only.

    Args:
        iterable: What to iterate, or None (then ``update`` it by hand).
        enabled: False for no bar at all (``--quiet``).
        file: The stream to draw on (default: stderr, read at call time).
        **kwargs: tqdm's options (``total``, ``desc``, ``unit``, ``leave``, ...).

    Returns:
        A tqdm object; when not drawn, a silent one that still iterates and accepts ``update``
        and ``close``.
    """
    from tqdm import tqdm

    file = sys.stderr if file is None else file
    return tqdm(iterable, file=file, disable=not (enabled and on_terminal(file)), **kwargs)


__all__ = ["on_terminal", "progress_bar"]
