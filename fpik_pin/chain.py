"""From URDF text to the serial chain's Pinocchio model.

Pinocchio builds the full model (every joint of the URDF); the chain model keeps the joints
that move the chosen end-effector frame and locks the others (fingers, other arms) at their
neutral value. Only model construction happens here: kinematics (FK, Jacobians) is
:mod:`fpik_pin.robot`'s.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass

import pinocchio as pin

from fpik_pin.exceptions import FrameNotFoundError, UnsupportedJointError, URDFError
from fpik_pin.urdf import check_tree, distinct_joint_names, mimic_joint_names, parse_urdf

_LOG = logging.getLogger(__name__)

#: Pinocchio joint models fpik_pin supports on the chain, by kind.
REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
CONTINUOUS = {
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
}


@dataclass(frozen=True)
class Chain:
    """The models of one URDF for one end-effector frame.

    Attributes:
        model: The chain model (off-chain joints locked).
        full_model: Every joint of the URDF.
        frame: The end-effector frame's name.
        frame_was_default: Whether ``frame`` was chosen as the chain tip (none was given).
        name: The URDF's robot name (may be empty).
    """

    model: pin.Model
    full_model: pin.Model
    frame: str
    frame_was_default: bool
    name: str


def build_chain(xml: str, frame: str | None, source: str) -> Chain:
    """Parses and checks ``xml``, builds its Pinocchio model and reduces it to the chain.

    Args:
        xml: The URDF text.
        frame: The end-effector frame; None: the chain tip (see :func:`default_frame`).
        source: How to name the URDF in messages.

    Raises:
        URDFError: Malformed or inconsistent URDF, or rejected by Pinocchio.
        FrameNotFoundError: ``frame`` is not in the model (the message lists the frames).
        UnsupportedJointError: No movable joint, no frame given where two arms branch off,
            or a floating, planar, spherical or mimic joint on the chain.
    """
    urdf = parse_urdf(xml, source)
    check_tree(urdf, source)
    text = distinct_joint_names(xml, urdf, source)
    with _captured_stderr() as noise:
        try:
            full = pin.buildModelFromXML(text)
        except Exception as exc:  # Pinocchio raises ValueError / RuntimeError
            failure = exc
        else:
            failure = None
    if noise:
        _LOG.debug("%s: urdfdom said: %s", source, " | ".join(noise))
    if failure is not None:
        # urdfdom's first "Error:" line names the joint; Pinocchio's own message does not.
        said = next((line for line in noise if line.startswith("Error:")), "")
        said = " ".join(said.removeprefix("Error:").split())
        detail = f"{said} ({failure})" if said else str(failure)
        raise URDFError(f"URDF {source} cannot be read by Pinocchio: {detail}") from failure
    was_default = frame is None
    if frame is None:
        frame = default_frame(full, mimic_joint_names(urdf), source)
        _LOG.info("%s: end-effector frame not given, using the chain tip %r", source, frame)
    frame_id(full, frame)  # raises FrameNotFoundError with the valid names
    model = chain_model(full, frame, mimic_joint_names(urdf), source)
    return Chain(model, full, frame, was_default, urdf.robot.name)


_STDERR_LOCK = threading.Lock()


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Captures what C++ code writes to file descriptor 2 (urdfdom logs errors there).

    The yielded list is filled with the captured lines when the block ends. Anything other
    threads write to stderr meanwhile is captured too (the block is short).
    """
    lines: list[str] = []
    # One capture at a time: two threads swapping fd 2 could leave it on a deleted file.
    with _STDERR_LOCK:
        try:
            sys.stderr.flush()
            saved = os.dup(2)
        except (OSError, ValueError):  # no usable fd 2 (an embedded interpreter): no capture
            yield lines
            return
        with tempfile.TemporaryFile() as sink:
            os.dup2(sink.fileno(), 2)
            try:
                yield lines
            finally:
                os.dup2(saved, 2)
                os.close(saved)
                sink.seek(0)
                text = sink.read(1 << 16).decode("utf-8", errors="replace")
                lines.extend(line.strip() for line in text.splitlines() if line.strip())


def frame_id(model: pin.Model, name: str) -> int:
    """The id of frame ``name``; a body frame wins when a joint shares its name (as in z1)."""
    matches = [fid for fid, f in enumerate(model.frames) if f.name == name]
    if not matches:
        raise FrameNotFoundError(name, [f.name for f in model.frames])
    rank = {pin.FrameType.OP_FRAME: 0, pin.FrameType.BODY: 1}
    return min(matches, key=lambda fid: (rank.get(model.frames[fid].type, 2), fid))


def _frame_depth(model: pin.Model, fid: int) -> int:
    depth = 0
    while fid != 0 and depth < len(model.frames):
        fid = model.frames[fid].parentFrame
        depth += 1
    return depth


#: A branch with at least this many independent (non-mimic) movable joints is an arm, not a
#: finger: where two arms branch off, no frame is the chain tip.
ARM_JOINTS = 2


def default_frame(
    model: pin.Model, mimic: set[str] | frozenset[str] = frozenset(), source: str = "<string>"
) -> str:
    """The tip of the serial chain: the deepest frame of the last joint before any branch.

    Branches of fingers (fewer than :data:`ARM_JOINTS` independent joints each, mimic
    joints not counted) are left to be locked; where two or more branches are arms (two arms
    on a torso, a hand with jointed fingers), no frame is the tip, and one must be given. At
    the base, one arm beside short branches (a camera's pan joint) is followed.
    ``source`` names the URDF in messages.

    Raises:
        UnsupportedJointError: No movable joint, or two arms branch off (the message names
            the frame at the end of each).
    """
    if model.njoints <= 1:
        raise UnsupportedJointError("the URDF has no movable joint; nothing to solve for")
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for jid in range(1, model.njoints):
        children[model.parents[jid]].append(jid)

    def subtree(root: int) -> list[int]:
        out, todo = [], [root]
        while todo:
            j = todo.pop()
            out.append(j)
            todo.extend(children[j])
        return out

    def arms_of(jid: int) -> list[int]:
        return [c for c in children[jid]
                if sum(model.names[j] not in mimic for j in subtree(c)) >= ARM_JOINTS]  # fmt: skip

    jid = 0
    while True:
        while len(children[jid]) == 1:
            jid = children[jid][0]
        arms = arms_of(jid)
        # At the base, one arm beside accessories (a camera's pan joint, a free object):
        # the arm. Further out, a branch point is the hand (its fingers are locked).
        if jid == 0 and len(arms) == 1:
            jid = arms[0]
            continue
        break
    if len(arms) >= 2:
        tips = [_deepest(model, set(subtree(c))) for c in arms]
        after = f'after joint "{model.names[jid]}"' if jid else "at its root"
        raise UnsupportedJointError(
            f"URDF {source} branches {after} into {len(arms)} arms, so no frame is the chain tip; "
            f"give the end-effector frame (frame=, --frame), e.g. one of {', '.join(tips)}"
        )
    return _deepest(model, {jid})


def _deepest(model: pin.Model, joints: set[int]) -> str:
    """The deepest body (or operational) frame that one of ``joints`` carries."""
    candidates = [
        fid
        for fid, f in enumerate(model.frames)
        if f.parentJoint in joints and f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    ]
    if not candidates:
        candidates = [fid for fid, f in enumerate(model.frames) if f.parentJoint in joints]
    best = max(candidates, key=lambda fid: (_frame_depth(model, fid), fid))
    return model.frames[best].name


def chain_model(full: pin.Model, frame: str, mimic: set[str], source: str) -> pin.Model:
    """Locks every joint that does not move ``frame`` and checks the remaining joint types."""
    fid = frame_id(full, frame)
    support = set(full.supports[full.frames[fid].parentJoint])
    support.discard(0)
    if not support:
        raise UnsupportedJointError(
            f'frame "{frame}" of {source} is not moved by any joint; choose a frame on the arm'
        )
    for jid in sorted(support):
        name = full.names[jid]
        short = full.joints[jid].shortname()
        if name in mimic:
            raise UnsupportedJointError(
                f'joint "{name}" of {source} is a mimic joint on the chain to "{frame}"; '
                "mimic joints are not supported on the chain (off the chain they are locked)"
            )
        if short not in REVOLUTE | PRISMATIC | CONTINUOUS:
            kind = short.removeprefix("JointModel")
            # A mobile or floating base: the arm on a fixed base is what can be solved for.
            base = (
                '; to solve for the arm on a fixed base, make it type="fixed"'
                if full.parents[jid] == 0
                else ""
            )
            raise UnsupportedJointError(
                f'joint "{name}" of {source} is of type {kind}; supported: revolute, '
                f"continuous, prismatic (no floating, planar or spherical joints){base}"
            )
    locked = [jid for jid in range(1, full.njoints) if jid not in support]
    if not locked:
        return full
    try:
        return pin.buildReducedModel(full, locked, pin.neutral(full))
    except ValueError as exc:  # e.g. a joint and a link with the same name
        raise URDFError(
            f"Pinocchio cannot lock the joints off the chain of {source}: {exc}"
        ) from exc


__all__ = [
    "ARM_JOINTS",
    "CONTINUOUS",
    "PRISMATIC",
    "REVOLUTE",
    "Chain",
    "build_chain",
    "chain_model",
    "default_frame",
    "frame_id",
]
