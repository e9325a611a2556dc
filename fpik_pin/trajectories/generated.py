"""Trajectories generated on the nominal model, starting at the start configuration q0.

The spec grammar (t = s / duration runs from 0 to 1)::

    joint:TERM[,TERM...]         a joint motion; the targets are the nominal poses along it
        TERM = INDEX:AMPLITUDE SHAPE[CYCLES]
        INDEX      joint number, 1-based
        AMPLITUDE  [rad, or m for a prismatic joint], may be negative
        SHAPE      sin   q_i = q0_i + A sin(2π c t)
                   cos   q_i = q0_i + A (1 - cos(2π c t)) / 2   (starts and ends at rest)
                   ramp  q_i = q0_i + A t
        CYCLES     c, a positive number (default 1; ignored by ramp)
        e.g.  joint:1:0.5sin   joint:1:0.5sin,4:-0.3ramp   joint:2:0.2cos3
    line:DX,DY,DZ                the tool moves straight by (DX, DY, DZ) [m] (world frame)
                                 from its start position at constant speed, orientation held
    circle:RADIUS[:PLANE[:TURNS]]
                                 the tool runs TURNS times (default 1) around a circle of
                                 RADIUS [m] in the world PLANE xy, yz or xz (default xy) that
                                 passes through its start position, orientation held

The grid is s = 0, resolution, 2 resolution, ..., duration.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass

import numpy as np

from fpik_pin.checks import is_real
from fpik_pin.exceptions import TrajectoryError
from fpik_pin.robot import Robot
from fpik_pin.trajectories.files import Trajectory

#: Largest grid a generated trajectory may have (a typo guard).
MAX_POINTS = 10_000_000
#: The spec grammar, one line each, for error messages and ``--help``.
GRAMMAR = (
    "joint:INDEX:AMPLITUDE{sin|cos|ramp}[CYCLES][,...] (e.g. joint:1:0.5sin), "
    "line:DX,DY,DZ [m], circle:RADIUS[:xy|yz|xz[:TURNS]] [m]"
)
GENERATED_KINDS = ("joint", "line", "circle")


def is_generated(spec: str) -> bool:
    """True when ``spec`` names a generated trajectory (``joint:``, ``line:``, ``circle:``)."""
    return spec.split(":", 1)[0].strip().lower() in GENERATED_KINDS and ":" in spec


# ---------------------------------------------------------------------------------- checks
@dataclass(frozen=True)
class JointTerm:
    """One term of a joint motion spec: ``q_index += amplitude · shape(cycles · t)``.

    Attributes:
        index: 0-based joint index. amplitude: [rad or m]. shape: sin, cos or ramp.
        cycles: Periods over the duration (sin, cos).
    """

    index: int
    amplitude: float
    shape: str
    cycles: float = 1.0

    def value(self, t: np.ndarray) -> np.ndarray:
        """The joint offset at normalized times t in [0, 1] [rad or m]."""
        if self.shape == "sin":
            return self.amplitude * np.sin(2 * np.pi * self.cycles * t)
        if self.shape == "cos":
            return self.amplitude * 0.5 * (1.0 - np.cos(2 * np.pi * self.cycles * t))
        return self.amplitude * t


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_TERM = re.compile(rf"^\s*(\d+)\s*:\s*({_NUMBER})\s*(sin|cos|ramp)\s*({_NUMBER})?\s*$", re.I)


def parse_joint_spec(body: str, nq: int) -> list[JointTerm]:
    """Parses the part after ``joint:``, e.g. ``"1:0.5sin,4:-0.3ramp"``.

    Args:
        body: The terms, comma-separated.
        nq: The robot's number of joints (indices run 1..nq).

    Raises:
        TrajectoryError: A malformed term or a joint index out of range.
    """
    terms = []
    for raw in body.split(","):
        m = _TERM.match(raw)
        if not m:
            raise TrajectoryError(
                f"joint motion term {raw.strip()!r} is malformed; expected "
                "INDEX:AMPLITUDE{sin|cos|ramp}[CYCLES], e.g. 1:0.5sin"
            )
        index, amp, shape, cycles = int(m.group(1)), float(m.group(2)), m.group(3).lower(), m[4]
        if not 1 <= index <= nq:
            raise TrajectoryError(
                f"joint motion term {raw.strip()!r}: joint {index} out of range 1..{nq}"
            )
        c = 1.0 if cycles is None else float(cycles)
        if not (math.isfinite(c) and c > 0) or not math.isfinite(amp):
            raise TrajectoryError(
                f"joint motion term {raw.strip()!r}: amplitude must be finite, cycles > 0"
            )
        terms.append(JointTerm(index - 1, amp, shape, c))
    return terms


def grid(duration: float, resolution: float) -> np.ndarray:
    """The grid s = 0, resolution, ..., duration (the last point snapped to ``duration``).

    Raises:
        TrajectoryError: Non-positive or non-finite values, or too many points.
    """
    for label, v in (("duration", duration), ("resolution", resolution)):
        if not (is_real(v) and math.isfinite(v) and v > 0):
            raise TrajectoryError(f"{label} must be a finite number > 0, got {v!r:.40}")
    ratio = duration / resolution
    if not ratio <= MAX_POINTS:  # also inf (1e300 / 1e-300): bounded before rounding
        raise TrajectoryError(
            f"duration / resolution gives {ratio + 1:.4g} grid points; at most {MAX_POINTS} allowed"
        )
    n = round(ratio)
    if n < 1:
        raise TrajectoryError(f"resolution {resolution:g} is longer than the duration {duration:g}")
    if n + 1 > MAX_POINTS:
        raise TrajectoryError(
            f"duration / resolution gives {n + 1} grid points; at most {MAX_POINTS} allowed"
        )
    return np.linspace(0.0, duration, n + 1)


def joint_motion(robot: Robot, q0: np.ndarray, terms: list[JointTerm], s: np.ndarray):
    """The nominal poses along q(s) = q0 + Σ terms (t = s / s[-1]).

    Returns:
        A :class:`Trajectory` with ``q`` set.
    """
    t = s / s[-1] if s[-1] > 0 else np.zeros_like(s)
    q = np.tile(robot.check_q(q0), (len(s), 1))
    for term in terms:
        q[:, term.index] += term.value(t)
    poses = np.array([robot.pose12(qk) for qk in q])
    return Trajectory(s=s, poses=poses, source="", q=q)


_PLANES = {"xy": (0, 1), "yz": (1, 2), "xz": (0, 2)}


def _floats(body: str, count: tuple[int, ...], what: str) -> list[float]:
    try:
        values = [float(v) for v in body.split(",")]
    except ValueError:
        raise TrajectoryError(f"{what}: {body!r} is not a comma list of numbers") from None
    if len(values) not in count or not all(math.isfinite(v) for v in values):
        raise TrajectoryError(
            f"{what}: expected {' or '.join(map(str, count))} finite numbers, got {body!r}"
        )
    return values


def generate(
    spec: str, robot: Robot, q0: np.ndarray, duration: float = 1.0, resolution: float = 1e-3
) -> Trajectory:
    """A generated trajectory from a spec (grammar in the module docstring).

    Args:
        spec: E.g. ``"joint:1:0.5sin"``, ``"line:0,0.1,0"``, ``"circle:0.05:yz"``.
        robot: The nominal model.
        q0: The start configuration [rad or m]; the trajectory starts at its nominal pose.
        duration: Length of the s range.
        resolution: Grid spacing of s (the paper's: 1e-3).

    Raises:
        TrajectoryError: A malformed spec or grid.
    """
    if not isinstance(spec, str):
        raise TrajectoryError(f"a trajectory spec must be a str, got {type(spec).__name__}")
    kind, _, body = spec.partition(":")
    kind = kind.strip().lower()
    s = grid(duration, resolution)
    q0 = robot.check_q(q0)
    if kind == "joint":
        traj = joint_motion(robot, q0, parse_joint_spec(body, robot.nq), s)
        traj.source = spec
        return traj
    start = robot.pose12(q0)
    t = s / s[-1]
    p0 = start[9:]
    if kind == "line":
        delta = np.array(_floats(body, (3,), "line spec (line:DX,DY,DZ [m])"))
        positions = p0 + t[:, None] * delta
    elif kind == "circle":
        parts = [p.strip() for p in body.split(":")]
        if not parts[0] or len(parts) > 3:
            raise TrajectoryError(
                f"circle spec {spec!r} is malformed; expected circle:RADIUS[:xy|yz|xz[:TURNS]]"
            )
        radius = _floats(parts[0], (1,), "circle radius [m]")[0]
        if radius <= 0:
            raise TrajectoryError(f"circle radius must be > 0 m, got {radius:g}")
        plane = parts[1].lower() if len(parts) > 1 and parts[1] else "xy"
        if plane not in _PLANES:
            raise TrajectoryError(f"circle plane {plane!r} unknown; planes: xy, yz, xz")
        turns = _floats(parts[2], (1,), "circle turns")[0] if len(parts) > 2 else 1.0
        if turns <= 0:
            raise TrajectoryError(f"circle turns must be > 0, got {turns:g}")
        a, b = _PLANES[plane]
        phase = 2 * np.pi * turns * t
        center = p0.copy()
        center[a] -= radius
        positions = np.tile(center, (len(s), 1))
        positions[:, a] += radius * np.cos(phase)
        positions[:, b] += radius * np.sin(phase)
    else:
        raise TrajectoryError(f"trajectory spec {spec!r} unknown; {GRAMMAR}")
    poses = np.tile(start, (len(s), 1))
    poses[:, 9:] = positions
    return Trajectory(s=s, poses=poses, source=spec)


#: Offsets [rad or m] from the middle of the joint ranges that :func:`home_configuration` tries.
HOME_OFFSETS = (0.3, 0.6, 0.9, 1.2)
#: Most sign patterns :func:`home_configuration` tries per offset (all of them up to 8 joints).
HOME_PATTERNS = 256
#: :func:`home_configuration` keeps every joint this fraction of its range from its limits
#: (the middle half): a path from there has room before a limit clamps it.
HOME_MARGIN = 0.25


def _clip_inside(robot: Robot, q: np.ndarray) -> np.ndarray:
    lo, hi = robot.lower, robot.upper
    span = hi - lo
    margin = np.where(np.isfinite(span), HOME_MARGIN * np.where(np.isfinite(span), span, 0.0), 0)
    lo_m = np.where(np.isfinite(lo), lo + margin, -np.inf)
    hi_m = np.where(np.isfinite(hi), hi - margin, np.inf)
    return np.clip(q, lo_m, hi_m)


def dexterity(robot: Robot, q: np.ndarray, length: float = 1.0) -> float:
    """The smallest singular value of the frame Jacobian, position rows divided by ``length``.

    Zero at a singularity; ``length`` [m] (the arm's size) makes the rows comparable.
    """
    J = robot.jacobian6(q).copy()
    J[:3] /= length
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def _sign_patterns(nq: int) -> np.ndarray:
    """Every sign pattern of ``nq`` joints, or :data:`HOME_PATTERNS` of them (seeded) beyond."""
    if 2**nq <= HOME_PATTERNS:
        return np.array(list(itertools.product((1.0, -1.0), repeat=nq)))
    alternating = np.array([1.0 if i % 2 == 0 else -1.0 for i in range(nq)])
    drawn = np.random.default_rng(0).choice((1.0, -1.0), size=(HOME_PATTERNS - 2, nq))
    return np.vstack([alternating, -alternating, drawn])


def tool_above_base(robot: Robot, q: np.ndarray) -> bool:
    """True when the tool is above the arm's base: its height [m] exceeds the first joint's."""
    points = robot.joint_positions(q)
    return bool(points[-1, 2] > points[0, 2])


def home_configuration(robot: Robot) -> np.ndarray:
    """A deterministic start configuration: inside the limits, tool up, far from singularities.

    Candidates: the middle of each joint range plus an offset of :data:`HOME_OFFSETS` in every
    sign pattern of the joints, kept in the middle half of each range (:data:`HOME_MARGIN`:
    a generated path from there has room before a limit clamps it). Of those with the
    tool above the base (:func:`tool_above_base`: a table-mounted arm does not start with its
    tool under the table), the one with the largest :func:`dexterity` wins, so a straight arm
    (UR at q = 0) or aligned wrist axes are avoided. When no candidate has the tool above the
    base, the most dexterous of all wins. The same rule on every arm.
    """
    if not isinstance(robot, Robot):
        raise TrajectoryError(f"robot must be a fpik_pin Robot, got {type(robot).__name__}")
    with np.errstate(invalid="ignore"):  # inf + (-inf) of unbounded joints: 0 there
        mid = robot.middle_configuration()
    points = robot.joint_positions(robot.neutral())
    length = max(float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()), 1e-9)
    candidates = [
        _clip_inside(robot, mid + offset * signs)
        for offset in HOME_OFFSETS
        for signs in _sign_patterns(robot.nq)
    ]
    upright = [q for q in candidates if tool_above_base(robot, q)]
    return max(upright or candidates, key=lambda q: dexterity(robot, q, length))
