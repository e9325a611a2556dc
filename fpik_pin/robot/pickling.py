"""A Pinocchio model's pickled form, made once per model and read once per process.

Pinocchio pickles a ``pin.Model`` through its text archive: about 0.25 ms to write and
0.36 ms to read for the paper arm, which a sweep pays for every robot of every chunk it
sends (the nominal model once per chunk, each twin once per solver). Models are read-only
here (:attr:`fpik_pin.robot.Robot.model`), so the bytes are kept with their model
(:func:`model_bytes`), and a process that reads the same bytes again copies the model it
read the first time (:func:`model_from`; a copy costs about 0.016 ms), so that no two robots
share one model object.
"""

from __future__ import annotations

import functools
import pickle

import pinocchio as pin

#: Distinct models a process keeps read (a sweep's nominal model and its twins).
READ_CACHE = 256


def model_bytes(model: pin.Model, cache: dict[int, tuple[pin.Model, bytes]]) -> bytes:
    """``model`` pickled, from ``cache`` (keyed by the model's ``id``) after the first time.

    Args:
        model: The model.
        cache: The owner's cache; it keeps ``model`` alive with its bytes, so its ``id``
            stays that model's.

    Returns:
        The pickle (what :func:`model_from` reads).
    """
    hit = cache.get(id(model))
    if hit is None:
        hit = cache[id(model)] = (model, pickle.dumps(model, protocol=pickle.HIGHEST_PROTOCOL))
    return hit[1]


@functools.lru_cache(maxsize=READ_CACHE)
def _read(data: bytes) -> pin.Model:
    return pickle.loads(data)


def model_from(data: bytes) -> pin.Model:
    """The model pickled in ``data`` (by :func:`model_bytes`): a fresh copy of it."""
    return pin.Model(_read(data))


__all__ = ["READ_CACHE", "model_bytes", "model_from"]
