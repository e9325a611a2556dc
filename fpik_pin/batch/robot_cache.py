"""The robots a worker keeps between chunks: each read once per worker thread, not per chunk.

A sweep sends its nominal robot in every chunk and each twin in every chunk of each solver.
Reading a robot back (:meth:`fpik_pin.robot.Robot.__setstate__`: a copy of its Pinocchio
model, a fresh ``pinocchio.Data`` and its views) costs about 0.1 ms, some 17 of them per
chunk of the benchmark's sweep. A chunk packed by :func:`dumps` names each robot by a digest
of its pickle (:class:`Digests`, made once per robot per :func:`~fpik_pin.batch.track_batch`
call) and still carries the pickle, so any worker can read it; a worker thread that has read
the same bytes before takes the robot it made then (:func:`_robot`).

A robot read this way serves every later chunk of that thread, as one robot serves every
serial run that names it: robots hold no state from run to run (their Pinocchio data is
scratch, every computation starts from q). Distinct robot objects of one chunk stay distinct
in the worker even when their bytes are equal (the k-th of a digest in the chunk is the
thread's k-th robot of that digest), so what a run does with "the same robot" or "an equal
one" (an oracle solver's exact model must be its plant's) is what it does serially. Per
thread, since a ``Robot`` is not safe on two threads at once (a worker may run several).
"""

from __future__ import annotations

import copyreg
import hashlib
import io
import pickle
import threading
from collections import OrderedDict
from typing import Any

from fpik_pin.robot import Robot

#: Distinct robot digests a worker thread keeps (least recently used dropped first): a
#: sweep's nominal model and its twins (the benchmark's: 49).
KEPT = 256

_kept = threading.local()


class Digests:
    """Each robot's pickle and its digest, made once per robot (by ``id``, kept alive)."""

    def __init__(self) -> None:
        self._by_id: dict[int, tuple[Robot, bytes, bytes]] = {}

    def of(self, robot: Robot) -> tuple[bytes, bytes]:
        """(digest, pickle) of ``robot``."""
        hit = self._by_id.get(id(robot))
        if hit is None:
            data = pickle.dumps(robot, protocol=pickle.HIGHEST_PROTOCOL)
            hit = (robot, hashlib.blake2b(data, digest_size=16).digest(), data)
            self._by_id[id(robot)] = hit
        return hit[1], hit[2]


def dumps(obj: object, digests: Digests) -> bytes:
    """``obj`` pickled, each robot in it as a reference a worker thread reads once.

    Raises what ``pickle.dumps`` raises for an object that cannot be pickled.
    """
    seen: dict[bytes, int] = {}  # digest -> distinct robots of this pickle with it

    def reduce(robot: Robot) -> tuple:
        # Called once per distinct robot: the pickle's memo refers back to it after that.
        digest, data = digests.of(robot)
        k = seen[digest] = seen.get(digest, -1) + 1
        return _robot, (digest, k, data)

    out = io.BytesIO()
    pickler = pickle.Pickler(out, protocol=pickle.HIGHEST_PROTOCOL)
    pickler.dispatch_table = {**copyreg.dispatch_table, Robot: reduce}
    pickler.dump(obj)
    return out.getvalue()


def _robot(digest: bytes, k: int, data: bytes) -> Robot:
    """This thread's ``k``-th robot read from ``data`` (its digest ``digest``)."""
    kept: OrderedDict[bytes, list[Robot]] | None = getattr(_kept, "robots", None)
    if kept is None:
        kept = _kept.robots = OrderedDict()
    robots = kept.get(digest)
    if robots is None:
        robots = kept[digest] = []
        while len(kept) > KEPT:
            kept.popitem(last=False)
    else:
        kept.move_to_end(digest)
    while len(robots) <= k:
        robots.append(pickle.loads(data))
    return robots[k]


def forget() -> None:
    """Drops the robots this thread keeps."""
    _kept.robots = None


def kept() -> dict[bytes, list[Any]]:
    """The robots this thread keeps, by digest (a copy of the table)."""
    return dict(getattr(_kept, "robots", None) or {})


__all__ = ["KEPT", "Digests", "dumps", "forget", "kept"]
