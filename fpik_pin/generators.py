"""Which tasks read one noise generator: their spans, and chunk cuts that keep them together.

Serial runs read a generator that several plants hold in task order, each run continuing the
stream where the one before stopped. An executor sends each chunk with its own copy of what its
tasks hold (a pickle for a worker, a deep copy on threads), so tasks that read one generator
reproduce the serial runs only inside one chunk (:func:`fpik_pin.batch.track_batch` cuts its
chunks with :func:`keep_together`), and inside a chunk only in task order
(:func:`fpik_pin.batch.run_chunk` lets a noisy run into a lockstep group only when it reads a
generator of its own).
"""

from __future__ import annotations

import functools
import types
from collections.abc import Sequence
from typing import Any

import numpy as np

from fpik_pin.robot import Robot

#: What holds no noise generator: the walk of :func:`generator_ids` does not look inside.
_NO_STATE = (
    str, bytes, bytearray, int, float, complex, np.ndarray, np.generic, Robot, type,
    types.ModuleType,
)  # fmt: skip


def generator_ids(plant: object, depth: int = 4) -> set[int]:
    """The noise generators a plant reads (their ids), unless it says it is noise-free.

    The generators (``Generator``, ``RandomState``, ``BitGenerator``) and their bit
    generators (two generators on one bit generator read one stream) that the plant holds
    ``depth`` levels down: in its attributes and slots, in lists, tuples, sets and dicts, in
    bound methods, closures and partials, in the objects it holds (a helper, or a plant it
    wraps as :class:`~fpik_pin.sensors.RegisteredPlant` does). A wrapped plant that says it
    is noise-free reads none; a module's generator (``np.random.normal``) is not found.
    """
    ids: set[int] = set()
    _collect_states(plant, depth, ids, set())
    return ids


def _collect_states(value: object, depth: int, ids: set[int], seen: set[int]) -> None:
    """Adds to ``ids`` the generators ``value`` is or holds (see :func:`generator_ids`)."""
    if isinstance(value, _NO_STATE) or value is None or id(value) in seen:
        return
    seen.add(id(value))
    noise_free = callable(getattr(value, "measure", None)) and not getattr(value, "noisy", True)
    if isinstance(value, np.random.Generator):
        ids |= {id(value), id(value.bit_generator)}
    elif isinstance(value, np.random.RandomState):  # its bit generator may be a Generator's
        ids |= {id(value), id(value._bit_generator)}
    elif isinstance(value, np.random.BitGenerator):
        ids.add(id(value))
    elif depth > 0 and not noise_free:
        if isinstance(value, dict):
            held = list(value.values())
        elif isinstance(value, (list, tuple, set, frozenset)):
            held = list(value)
        elif isinstance(value, (types.MethodType, types.BuiltinMethodType)):
            held = [value.__self__]  # rng.normal reads rng
        elif isinstance(value, types.FunctionType):
            held = [_cell(cell) for cell in value.__closure__ or ()]
        elif isinstance(value, functools.partial):
            held = [value.func, *value.args, *value.keywords.values()]
        else:
            held = list(getattr(value, "__dict__", {}).values())
            for cls in type(value).__mro__:
                slots = getattr(cls, "__slots__", ())
                for name in (slots,) if isinstance(slots, str) else slots:
                    if name not in ("__dict__", "__weakref__") and hasattr(value, name):
                        held.append(getattr(value, name))
        for child in held:
            _collect_states(child, depth - 1, ids, seen)


def _cell(cell: types.CellType) -> object:
    """A closure cell's value (None for one not filled yet)."""
    try:
        return cell.cell_contents
    except ValueError:
        return None


def shared_state_spans(tasks: Sequence[Any]) -> list[tuple[int, int]]:
    """The (first, last) task indices of each noise generator that several tasks' plants read.

    Serial runs read such a generator in task order, each run continuing where the one before
    stopped. A chunk travels with its own copy of it (on threads too), so only tasks in one
    chunk can read it as the serial runs do.
    """
    first: dict[int, int] = {}
    last: dict[int, int] = {}
    for i, task in enumerate(tasks):
        for key in generator_ids(task.plant):
            first.setdefault(key, i)
            last[key] = i
    return sorted({(first[k], last[k]) for k in first if last[k] > first[k]})


def joined(spans: Sequence[tuple[int, int]]) -> list[tuple[int, int]]:
    """The spans that overlap or touch (share a task) joined: disjoint (first, last) blocks.

    Args:
        spans: (first, last) task indices, e.g. :func:`shared_state_spans`'s.

    Returns:
        The blocks, in order: a task is in a block exactly when it is in one of ``spans``' runs
        of overlapping spans.
    """
    blocks: list[list[int]] = []
    for a, b in sorted(spans):
        if blocks and a <= blocks[-1][1]:
            blocks[-1][1] = max(blocks[-1][1], b)
        else:
            blocks.append([a, b])
    return [(a, b) for a, b in blocks]


def keep_together(sizes: Sequence[int], spans: Sequence[tuple[int, int]]) -> list[int]:
    """Chunk sizes with no cut inside a span of tasks: each cut moves to the next allowed place.

    Args:
        sizes: Chunk sizes, in order (each >= 1).
        spans: (first, last) task indices that must share a chunk (see
            :func:`shared_state_spans`).

    Returns:
        Sizes that add up to the same total, with no chunk boundary between ``first`` and
        ``last`` of any span (fewer, larger chunks where one was).
    """
    sizes = list(sizes)
    n = sum(sizes)
    blocks = joined(spans)
    out, prev = [], 0
    for cut in np.cumsum(sizes[:-1]).tolist():
        # A cut before task `cut` splits a block when first < cut <= last: move it past.
        cut = next((b + 1 for a, b in blocks if a < cut <= b), cut)
        if prev < cut < n:
            out.append(cut - prev)
            prev = cut
    out.append(n - prev)
    return out


__all__ = ["generator_ids", "joined", "keep_together", "shared_state_spans"]
