"""The robot model: the only module that calls Pinocchio's kinematics.

A :class:`Robot` is a serial chain from the URDF's root to one end-effector frame. Everything
the solvers need from a model goes through it:

* ``pose12(q)``: the paper's redundant pose vector x (see :mod:`fpik_pin.pose` for the order),
* ``jacobian12(q)``: dx/dq, shape (12, nq),
* ``placement(q)``: the frame's pose as a ``pinocchio.SE3``.

Joint coordinates q always have one entry per degree of freedom (``nq == nv``): a URDF
``continuous`` joint is one unbounded angle [rad] here, although Pinocchio stores it as
(cos, sin). Joints that are not on the chain to the chosen frame (fingers, other arms) are
locked at their neutral value.
"""

from __future__ import annotations

import functools
import io
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yourdfpy
from lxml import etree

from fpik_pin.exceptions import (
    ConfigurationError,
    FrameNotFoundError,
    RobotNotFoundError,
    UnsupportedJointError,
    URDFError,
)

_LOG = logging.getLogger(__name__)

# Levi-Civita symbol: vec_rowmajor([w]x R) = einsum("rlk,kj->rjl", EPS, R) @ w.
_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
_CONTINUOUS = {
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
}

# Sampling range [rad] for joints without finite limits.
_UNBOUNDED_SAMPLE = math.pi

# The joint types of the URDF specification.
_URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
# A joint axis shorter than this has no usable direction (Pinocchio would build a wrong model).
_MIN_AXIS_NORM = 1e-6


@dataclass(frozen=True)
class ArmSpec:
    """An example-robot-data arm that fpik_pin loads as a serial chain.

    Attributes:
        name: The name in example-robot-data's ``ROBOTS`` table.
        frame: The default end-effector frame (flange or hand, never a finger).
    """

    name: str
    frame: str


# Default end-effector frames: the flange / hand of each serial arm that example-robot-data ships.
EXAMPLE_ARMS: dict[str, ArmSpec] = {
    spec.name: spec
    for spec in (
        ArmSpec("panda", "panda_hand"),
        ArmSpec("panda_collision", "panda_hand"),
        ArmSpec("ur3", "tool0"),
        ArmSpec("ur3_limited", "tool0"),
        ArmSpec("ur3_gripper", "tool0"),
        ArmSpec("ur5", "tool0"),
        ArmSpec("ur5_limited", "tool0"),
        ArmSpec("ur5_gripper", "tool0"),
        ArmSpec("ur10", "tool0"),
        ArmSpec("ur10_limited", "tool0"),
        ArmSpec("kinova", "j2s6s200_end_effector"),
        ArmSpec("xarm7", "link_eef"),
        ArmSpec("z1", "gripperStator"),
        ArmSpec("talos_arm", "gripper_left_base_link"),
        ArmSpec("bravo7_no_ee", "end_effector_ball"),
        ArmSpec("bravo7_gripper", "grasping_poing"),  # sic: the URDF's grasp-point frame
        ArmSpec("falcon_bravo7_no_ee", "end_effector_ball"),
        ArmSpec("falcon_bravo7_gripper", "grasping_poing"),
        ArmSpec("bluevolta_bravo7_no_ee", "end_effector_ball"),
        ArmSpec("bluevolta_bravo7_gripper", "grasping_poing"),
        ArmSpec("so100", "gripper"),
        ArmSpec("so101", "gripper_frame_link"),
    )
}


def _read_text(path: Path) -> str:
    if not path.exists():
        raise URDFError(f"URDF file {str(path)!r} does not exist")
    if not path.is_file():
        raise URDFError(f"URDF path {str(path)!r} is not a file")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise URDFError(f"URDF file {str(path)!r} cannot be read: {exc}") from exc


def _parse_with_yourdfpy(xml: str, source: str, **load_options: Any) -> yourdfpy.URDF:
    """The yourdfpy model of ``xml`` (no meshes); ``load_options`` go to ``URDF.load``."""
    if not xml.strip():
        raise URDFError(f"URDF {source} is empty")
    # Strict parse first: on broken XML yourdfpy falls back to lxml's recover mode (logging two
    # errors) and hands a partial document on, which then fails later with a misleading message.
    try:
        root = etree.fromstring(xml.encode("utf-8"))
    except etree.XMLSyntaxError as exc:
        raise URDFError(f"URDF {source} is not well-formed XML: {exc}") from exc
    if root.tag != "robot":
        raise URDFError(f"URDF {source} has root element <{root.tag}>; a URDF has <robot>")
    try:
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite origins: see _check_joint
            return yourdfpy.URDF.load(
                io.BytesIO(xml.encode("utf-8")),
                build_scene_graph=False,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
                **load_options,
            )
    except Exception as exc:  # lxml and yourdfpy raise many unrelated types
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise URDFError(f"URDF {source} is malformed: {msg}") from exc


def _check_tree(urdf: yourdfpy.URDF, source: str) -> None:
    """Rejects what Pinocchio would mis-read silently: loops and duplicate names."""
    robot = urdf.robot
    link_names = [link.name for link in robot.links]
    joint_names = [joint.name for joint in robot.joints]
    for kind, names in (("link", link_names), ("joint", joint_names)):
        seen: set[str] = set()
        for name in names:
            if name in seen:
                raise URDFError(f'URDF {source} has two {kind}s named "{name}"')
            seen.add(name)
    children: dict[str, str] = {}
    for joint in robot.joints:
        if joint.child in children:
            raise URDFError(
                f'URDF {source} has a kinematic loop: link "{joint.child}" is the child of both '
                f'"{children[joint.child]}" and "{joint.name}"; only trees are supported'
            )
        children[joint.child] = joint.name
    for joint in robot.joints:
        for end in (joint.parent, joint.child):
            if end not in link_names:
                raise URDFError(
                    f'URDF {source}: joint "{joint.name}" names link "{end}", which does not exist'
                )
    for joint in robot.joints:
        _check_joint(joint, source)
    roots = [name for name in link_names if name not in children]
    if len(roots) != 1:
        raise URDFError(
            f"URDF {source} must have exactly one root link, found {len(roots)}: "
            f"{', '.join(roots) or 'none (every link has a parent: a loop)'}"
        )


def _check_joint(joint: yourdfpy.Joint, source: str) -> None:
    """Rejects joint data Pinocchio would reject with a vague message or accept as nonsense."""
    where = f'URDF {source}: joint "{joint.name}"'
    if joint.type not in _URDF_JOINT_TYPES:
        raise URDFError(
            f'{where} has type "{joint.type}"; URDF joint types: {", ".join(_URDF_JOINT_TYPES)}'
        )
    if joint.origin is not None and not np.all(np.isfinite(joint.origin)):
        raise URDFError(f"{where} has a non-finite origin")
    if joint.type not in ("revolute", "continuous", "prismatic"):
        return
    axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
    if not (np.all(np.isfinite(axis)) and np.linalg.norm(axis) >= _MIN_AXIS_NORM):
        raise URDFError(f"{where} has axis {axis.tolist()}, which has no direction")
    limit = joint.limit
    if joint.type != "continuous" and limit is not None:
        lower, upper = limit.lower, limit.upper
        if lower is not None and upper is not None and not lower <= upper:
            raise URDFError(
                f"{where} has limits lower = {lower}, upper = {upper}; need lower <= upper"
            )


class KinematicsBuffers:
    """One Pinocchio data of a robot, for compiled loops that read results in place.

    The fused loops of :mod:`fpik_pin.tracking` hand these arrays to the FPI kernel by
    address; the bound calls keep every Pinocchio call in this module. Their ``q`` is
    Pinocchio's own configuration (the fused loops run only on robots without continuous
    joints, where it equals fpik_pin's q). The arrays are the data's own memory (Eigen,
    column-major): they stay valid as long as this object lives.

    Attributes:
        J: Joint Jacobians in the world frame at its origin, (6, nv), filled by ``jacobians``.
        joint_R: Rotation (3, 3) of the frame's parent joint in the world, filled by both
            ``forward`` and ``jacobians``.
        joint_p: Position [m] (3,) of the frame's parent joint, filled likewise.
        offset: The frame's fixed placement in its parent joint, pose12 (12,): the frame's
            pose is the parent joint's placement composed with it.
    """

    def __init__(self, model: pin.Model, data: pin.Data, frame_id: int):
        self._model, self._data, self._fid = model, data, frame_id
        self.J = data.J
        joint = data.oMi[model.frames[frame_id].parentJoint]
        self.joint_R = joint.rotation
        self.joint_p = joint.translation
        self.offset = _frame_offset(model, frame_id)
        # Bound Pinocchio calls: partial objects cost no Python frame in the hot loops.
        #: forward(q): forward kinematics into the data.
        self.forward = functools.partial(pin.forwardKinematics, model, data)
        #: jacobians(q): forward kinematics and the joint Jacobians (J).
        self.jacobians = functools.partial(pin.computeJointJacobians, model, data)


def _frame_offset(model: pin.Model, frame_id: int) -> np.ndarray:
    """The frame's placement in its parent joint as pose12 (rotation row-major, then [m])."""
    placement = model.frames[frame_id].placement
    return np.concatenate((placement.rotation.reshape(9), placement.translation))


class Robot:
    """A serial kinematic chain with one end-effector frame, backed by Pinocchio.

    Build one with :meth:`from_urdf`, :meth:`from_urdf_string` or
    :meth:`from_example_robot_data`; the paper's arms come from :func:`fpik_pin.paper_arm`.

    Attributes:
        name: A short name (URDF robot name or example-robot-data name).
        source: Where the model came from (file path, ``example-robot-data:<name>``, ...).
        frame: The end-effector frame's URDF name.
        urdf_xml: The URDF text the model was built from (used by visualization).
        package_dirs: Directories searched for ``package://`` mesh URIs.
    """

    def __init__(
        self,
        model: pin.Model,
        frame: str,
        *,
        name: str,
        source: str,
        urdf_xml: str,
        package_dirs: Sequence[str] = (),
        full_model: pin.Model | None = None,
        frame_was_default: bool = False,
    ):
        self._model = model
        self._data = model.createData()
        self.name = name
        self.source = source
        self.urdf_xml = urdf_xml
        self.package_dirs = [str(p) for p in package_dirs]
        self.full_model = full_model if full_model is not None else model
        self.frame_was_default = frame_was_default
        self._fid = _frame_id(model, frame)
        self.frame = frame
        self._setup_joints()
        self._bind_views()

    def _bind_views(self) -> None:
        """Live views of the frame's placement, and the FPI's buffers, in ``self._data``.

        Pinocchio updates these arrays in place (they are the data's own memory), so the hot
        path reads its results without a copy. Views do not survive pickling: see
        :meth:`__getstate__`.
        """
        frame_placement = self._data.oMf[self._fid]
        self._R_view = frame_placement.rotation
        self._p_view = frame_placement.translation
        self._own_buffers = KinematicsBuffers(self._model, self._data, self._fid)

    def with_locked_joints(self, values: dict[str, float]) -> Robot:
        """This arm with some joints locked at fixed values: fewer degrees of freedom.

        Args:
            values: Joint name -> locked position [rad or m]; continuous joints cannot be locked.

        Returns:
            A new robot (same frame) whose q leaves those joints out.

        Raises:
            ConfigurationError: An unknown joint name (the message lists the valid ones), a
                non-finite value, a continuous joint, or every joint locked.
        """
        unknown = [name for name in values if name not in self.joint_names]
        if unknown:
            raise ConfigurationError(
                f"cannot lock unknown joint(s) {', '.join(unknown)}; joints: "
                f"{', '.join(self.joint_names)}"
            )
        if len(values) >= self.nq:
            raise ConfigurationError("locking every joint leaves nothing to solve for")
        q_ref = self.neutral()
        for name, value in values.items():
            i = self.joint_names.index(name)
            if self.joint_types[i] == "continuous" or not np.isfinite(value):
                raise ConfigurationError(f'joint "{name}" cannot be locked at {value}')
            q_ref[i] = value
        ids = [self._model.getJointId(name) for name in values]
        reduced = pin.buildReducedModel(self._model, ids, self._to_pin(q_ref).copy())
        locked = ", ".join(f"{name}={value:g}" for name, value in values.items())
        return Robot(
            reduced,
            self.frame,
            name=f"{self.name}[{locked}]",
            source=f"{self.source}[locked {locked}]",
            urdf_xml=self.urdf_xml,
            package_dirs=self.package_dirs,
            full_model=self.full_model,
        )

    def kinematics_buffers(self) -> KinematicsBuffers:
        """A fresh Pinocchio data with live result views, for one run of a compiled loop."""
        return KinematicsBuffers(self._model, self._model.createData(), self._fid)

    def __getstate__(self) -> dict:
        """Pickles without the Pinocchio data and its views (rebuilt on unpickling)."""
        state = self.__dict__.copy()
        for key in ("_data", "_R_view", "_p_view", "_own_buffers"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict) -> None:
        """Restores a pickled robot with fresh Pinocchio data."""
        self.__dict__.update(state)
        self._data = self._model.createData()
        self._bind_views()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        frame: str | None = None,
        package_dirs: Sequence[str | Path] | None = None,
    ) -> Robot:
        """Loads a serial arm from a URDF file.

        Args:
            path: The URDF file.
            frame: The end-effector frame's name; by default the tip of the serial chain
                (the deepest frame before any branching), reported in the log and in
                :attr:`frame`.
            package_dirs: Directories for ``package://`` mesh URIs (visualization only:
                kinematics never needs the meshes).

        Returns:
            The robot.

        Raises:
            URDFError: The file is missing, unreadable or malformed.
            FrameNotFoundError: ``frame`` is not in the model.
            UnsupportedJointError: The chain has a floating, planar, spherical or mimic joint.
        """
        path = Path(path)
        xml = _read_text(path)
        dirs = [str(d) for d in (package_dirs or [])] or [str(path.resolve().parent)]
        return cls.from_urdf_string(xml, frame=frame, source=str(path), package_dirs=dirs)

    @classmethod
    def from_urdf_string(
        cls,
        xml: str,
        frame: str | None = None,
        *,
        source: str = "<string>",
        package_dirs: Sequence[str | Path] = (),
    ) -> Robot:
        """Loads a serial arm from URDF text; see :meth:`from_urdf` for the arguments."""
        urdf = _parse_with_yourdfpy(xml, source)
        _check_tree(urdf, source)
        try:
            full = pin.buildModelFromXML(_distinct_joint_names(xml, urdf, source))
        except Exception as exc:  # Pinocchio raises ValueError / RuntimeError
            raise URDFError(f"URDF {source} cannot be read by Pinocchio: {exc}") from exc
        mimic = {j.name for j in urdf.robot.joints if j.mimic is not None}
        if frame is None:
            frame = _default_frame(full)
            _LOG.info("%s: end-effector frame not given, using the chain tip %r", source, frame)
            was_default = True
        else:
            was_default = False
        _frame_id(full, frame)  # raises FrameNotFoundError with the valid names
        model = _chain_model(full, frame, mimic, source)
        return cls(
            model,
            frame,
            name=urdf.robot.name or Path(source).stem,
            source=source,
            urdf_xml=xml,
            package_dirs=[str(p) for p in package_dirs],
            full_model=full,
            frame_was_default=was_default,
        )

    @classmethod
    def from_example_robot_data(cls, name: str, frame: str | None = None) -> Robot:
        """Loads a serial arm that example-robot-data ships, by its name there.

        Args:
            name: For example ``"panda"``, ``"ur5"``, ``"ur10"``, ``"kinova"``; see
                :data:`EXAMPLE_ARMS` (or ``fpik robots``).
            frame: The end-effector frame; by default the arm's flange or hand.

        Returns:
            The robot, with ``source == "example-robot-data:<name>"``.

        Raises:
            RobotNotFoundError: ``name`` is not one of :data:`EXAMPLE_ARMS`.
        """
        if name not in EXAMPLE_ARMS:
            raise RobotNotFoundError(name, sorted(EXAMPLE_ARMS))
        path, package_dir = example_robot_data_urdf(name)
        robot = cls.from_urdf(
            path, frame=frame or EXAMPLE_ARMS[name].frame, package_dirs=[package_dir]
        )
        robot.name = name
        robot.source = f"example-robot-data:{name}"
        return robot

    def _setup_joints(self) -> None:
        model = self._model
        names, kinds, lower, upper = [], [], [], []
        cont_v, cont_q, plain_v, plain_q = [], [], [], []
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            short = joint.shortname()
            iq, iv = joint.idx_q, joint.idx_v
            names.append(model.names[jid])
            if short in _CONTINUOUS:
                kinds.append("continuous")
                cont_v.append(iv)
                cont_q.append(iq)
                lower.append(-np.inf)
                upper.append(np.inf)
            else:
                kinds.append("revolute" if short in _REVOLUTE else "prismatic")
                plain_v.append(iv)
                plain_q.append(iq)
                lower.append(float(model.lowerPositionLimit[iq]))
                upper.append(float(model.upperPositionLimit[iq]))
        self.joint_names: list[str] = names
        self.joint_types: list[str] = kinds
        self.lower = np.array(lower)
        self.upper = np.array(upper)
        self._has_continuous = bool(cont_v)
        self._cont_v = np.array(cont_v, dtype=int)
        self._cont_q = np.array(cont_q, dtype=int)
        self._plain_v = np.array(plain_v, dtype=int)
        self._plain_q = np.array(plain_q, dtype=int)
        self._qpin = pin.neutral(model)
        # dx/dq rotation rows: 9x3 map from the angular Jacobian, rebuilt per call from R.
        self._J12 = np.zeros((12, model.nv))

    # ------------------------------------------------------------------ properties
    @property
    def nq(self) -> int:
        """Number of joint coordinates (== degrees of freedom)."""
        return self._model.nv

    @property
    def has_continuous(self) -> bool:
        """Whether a joint of the chain is continuous (Pinocchio stores it as cos, sin)."""
        return self._has_continuous

    @property
    def frame_names(self) -> list[str]:
        """Every frame name of the chain model, in Pinocchio's order."""
        return [f.name for f in self._model.frames]

    @property
    def model(self) -> pin.Model:
        """The (reduced, chain-only) Pinocchio model. Treat as read-only."""
        return self._model

    def __repr__(self) -> str:
        how = "default" if self.frame_was_default else "given"
        return (
            f"Robot(name={self.name!r}, nq={self.nq}, frame={self.frame!r} ({how}), "
            f"source={self.source!r})"
        )

    # ------------------------------------------------------------------ configurations
    def check_q(self, q: np.ndarray) -> np.ndarray:
        """Validates a joint vector.

        Args:
            q: Joint coordinates [rad or m], shape (nq,).

        Returns:
            ``q`` as a float array.

        Raises:
            ConfigurationError: Wrong size or a non-finite entry.
        """
        if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (self.nq,):
            if np.isfinite(q).all():  # the common case, checked cheaply (hot loops call this)
                return q
        if np.iscomplexobj(q):
            raise ConfigurationError("q has complex entries; joint coordinates are real numbers")
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(
                f"q must be {self.nq} numbers for {self.name}, got {q!r:.60}"
            ) from exc
        if arr.shape != (self.nq,):
            raise ConfigurationError(
                f"q has shape {arr.shape}; {self.name} expects shape ({self.nq},)"
            )
        if not np.all(np.isfinite(arr)):
            bad = np.flatnonzero(~np.isfinite(arr)).tolist()
            raise ConfigurationError(f"q has non-finite entries at indices {bad}")
        return arr

    def neutral(self) -> np.ndarray:
        """The zero configuration (every joint at 0) [rad or m], shape (nq,)."""
        return np.zeros(self.nq)

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A configuration drawn uniformly within the joint limits.

        Joints without finite limits (or with limits wider than ±π) are drawn in [-π, π].

        Args:
            rng: The random generator (the only source of randomness).

        Returns:
            Joint coordinates, shape (nq,).
        """
        lo = np.where(np.isfinite(self.lower), self.lower, -_UNBOUNDED_SAMPLE)
        hi = np.where(np.isfinite(self.upper), self.upper, _UNBOUNDED_SAMPLE)
        wide = (hi - lo) > 2 * _UNBOUNDED_SAMPLE
        lo = np.where(wide, -_UNBOUNDED_SAMPLE, lo)
        hi = np.where(wide, _UNBOUNDED_SAMPLE, hi)
        return rng.uniform(lo, hi)

    def middle_configuration(self) -> np.ndarray:
        """The middle of the joint ranges (0 for unbounded or very wide joints)."""
        finite = np.isfinite(self.lower) & np.isfinite(self.upper)
        lo = np.where(finite, self.lower, 0.0)
        hi = np.where(finite, self.upper, 0.0)
        ok = finite & ((hi - lo) <= 2 * _UNBOUNDED_SAMPLE)
        return np.where(ok, 0.5 * (lo + hi), 0.0)

    def _to_pin(self, q: np.ndarray) -> np.ndarray:
        if not self._has_continuous:
            return q
        qp = self._qpin
        qp[self._plain_q] = q[self._plain_v]
        angles = q[self._cont_v]
        qp[self._cont_q] = np.cos(angles)
        qp[self._cont_q + 1] = np.sin(angles)
        return qp

    # ------------------------------------------------------------------ kinematics
    def placement(self, q: np.ndarray) -> pin.SE3:
        """The end-effector frame's placement in the world (base) frame.

        Args:
            q: Joint coordinates, shape (nq,).

        Returns:
            ``oMf``: rotation (frame axes in world coordinates) and translation [m].
        """
        qp = self._to_pin(self.check_q(q))
        pin.forwardKinematics(self._model, self._data, qp)
        return pin.updateFramePlacement(self._model, self._data, self._fid).copy()

    def pose12(self, q: np.ndarray) -> np.ndarray:
        """The paper's pose vector x = f(q) of the end-effector frame.

        Args:
            q: Joint coordinates, shape (nq,).

        Returns:
            Shape (12,): the rotation matrix's 9 entries row-major, then the position [m],
            all in the world (base) frame.
        """
        qp = self._to_pin(self.check_q(q))
        pin.forwardKinematics(self._model, self._data, qp)
        pin.updateFramePlacement(self._model, self._data, self._fid)
        return np.concatenate((self._R_view.reshape(9), self._p_view))

    def jacobian6(self, q: np.ndarray) -> np.ndarray:
        """The frame Jacobian in LOCAL_WORLD_ALIGNED, shape (6, nq).

        Rows 0-2: linear velocity of the frame origin [m/rad or m/m]; rows 3-5: angular
        velocity [rad/rad or rad/m], both in world coordinates.
        """
        qp = self._to_pin(self.check_q(q))
        return pin.computeFrameJacobian(
            self._model, self._data, qp, self._fid, pin.LOCAL_WORLD_ALIGNED
        ).copy()

    def pose12_and_jacobian12(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``pose12(q)`` and ``jacobian12(q)`` from one kinematics pass.

        Returns:
            (x, J): x of shape (12,), J = dx/dq of shape (12, nq).
        """
        qp = self._to_pin(self.check_q(q))
        J6 = pin.computeFrameJacobian(
            self._model, self._data, qp, self._fid, pin.LOCAL_WORLD_ALIGNED
        )
        # computeFrameJacobian also updates the frame's placement (read through the views).
        R = self._R_view
        J = np.empty((12, self.nq))
        # Column i of the rotation rows is vec_rowmajor([w_i]x R) (d R / d q_i = [w_i]x R).
        J[:9] = np.einsum("rlk,kj->rjl", _EPS, R).reshape(9, 3) @ J6[3:]
        J[9:] = J6[:3]
        x = np.concatenate((R.reshape(9), self._p_view))
        return x, J

    def world_jacobians(
        self, q: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The hot path of the FPI: joint Jacobians and the parent joint's placement, no copy.

        One kinematics pass (``computeJointJacobians``). The frame's own placement is left to
        the FPI kernel, which composes it from the parent joint's and the fixed offset (one
        Pinocchio call fewer per iteration). The returned arrays are live views of the
        Pinocchio data: valid until the next kinematics call on this robot.

        Args:
            q: Joint coordinates, shape (nq,) (not validated: callers check it).

        Returns:
            (J, R_j, p_j, offset): the joint Jacobians in the world frame at its origin, shape
            (6, nq) (Pinocchio's ``data.J``; every joint of the chain supports the frame), the
            parent joint's rotation (3, 3) and position (3,) [m] in the world, and the frame's
            fixed placement in that joint as pose12 (12,).
        """
        views = self._own_buffers
        views.jacobians(self._to_pin(q))
        return views.J, views.joint_R, views.joint_p, views.offset

    def jacobian12(self, q: np.ndarray) -> np.ndarray:
        """dx/dq of :meth:`pose12`, shape (12, nq), in the same row order."""
        return self.pose12_and_jacobian12(q)[1]

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """World positions [m] of every joint origin, then of the end-effector frame.

        Used to draw simple stick-figure geometry; shape (nq + 1, 3).
        """
        qp = self._to_pin(self.check_q(q))
        pin.framesForwardKinematics(self._model, self._data, qp)
        pts = [self._data.oMi[j].translation.copy() for j in range(1, self._model.njoints)]
        pts.append(self._data.oMf[self._fid].translation.copy())
        return np.array(pts)

    def joint_axes(self, q: np.ndarray) -> np.ndarray:
        """World unit vectors of every joint's motion axis, shape (nq, 3)."""
        J6 = self.jacobian6(q)
        axes = np.where(
            np.array([t == "prismatic" for t in self.joint_types])[None, :], J6[:3], J6[3:]
        ).T
        norms = np.linalg.norm(axes, axis=1, keepdims=True)
        return axes / np.where(norms > 0, norms, 1.0)

    def joint_placements(self, q: np.ndarray) -> list[pin.SE3]:
        """World placements of every joint frame (for visualization)."""
        qp = self._to_pin(self.check_q(q))
        pin.forwardKinematics(self._model, self._data, qp)
        return [self._data.oMi[j].copy() for j in range(1, self._model.njoints)]

    def pinocchio_configuration(self, q: np.ndarray) -> np.ndarray:
        """``q`` in Pinocchio's own layout for :attr:`model` (cos/sin for continuous joints)."""
        return np.array(self._to_pin(self.check_q(q)), copy=True)


def _distinct_joint_names(xml: str, urdf: yourdfpy.URDF, source: str) -> str:
    """``xml`` with every joint that shares its name with a link renamed ``<name>_joint``.

    URDF allows a joint and a link of the same name (so100 has both a "gripper" joint and link);
    Pinocchio then has two frames of that name and cannot build a reduced model. Link (body)
    frames keep their names; the renamed joints are logged.
    """
    links = {link.name for link in urdf.robot.links}
    joints = {joint.name for joint in urdf.robot.joints}
    clashes = sorted(links & joints)
    if not clashes:
        return xml
    root = etree.fromstring(xml.encode("utf-8"))
    renamed = {}
    for name in clashes:
        new = f"{name}_joint"
        while new in links or new in joints:
            new += "_"
        renamed[name] = new
    for element in root.iter("joint"):
        if element.get("name") in renamed and element.getparent() is root:
            element.set("name", renamed[element.get("name")])
    for element in root.iter("mimic"):
        if element.get("joint") in renamed:
            element.set("joint", renamed[element.get("joint")])
    _LOG.info("%s: joints renamed where a link has the same name: %s", source, renamed)
    return etree.tostring(root, encoding="unicode")


def _frame_id(model: pin.Model, name: str) -> int:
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


def _default_frame(model: pin.Model) -> str:
    """The tip of the serial chain: the deepest frame of the last joint before any branch."""
    if model.njoints <= 1:
        raise UnsupportedJointError("the URDF has no movable joint; nothing to solve for")
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for jid in range(1, model.njoints):
        children[model.parents[jid]].append(jid)
    jid = 0
    while len(children[jid]) == 1:
        jid = children[jid][0]
    candidates = [
        fid
        for fid, f in enumerate(model.frames)
        if f.parentJoint == jid and f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    ]
    if not candidates:
        candidates = [fid for fid, f in enumerate(model.frames) if f.parentJoint == jid]
    best = max(candidates, key=lambda fid: (_frame_depth(model, fid), fid))
    return model.frames[best].name


def _chain_model(full: pin.Model, frame: str, mimic: set[str], source: str) -> pin.Model:
    """Locks every joint that does not move ``frame`` and checks the remaining joint types."""
    fid = _frame_id(full, frame)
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
        if short not in _REVOLUTE | _PRISMATIC | _CONTINUOUS:
            kind = short.removeprefix("JointModel")
            raise UnsupportedJointError(
                f'joint "{name}" of {source} is of type {kind}; supported: revolute, '
                "continuous, prismatic (no floating, planar or spherical joints)"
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


def example_robot_data_urdf(name: str) -> tuple[str, str]:
    """The URDF path of an example-robot-data robot and the directory for its meshes.

    Args:
        name: A name of example-robot-data's ``ROBOTS`` table.

    Returns:
        (urdf_path, package_dir).

    Raises:
        RobotNotFoundError: Unknown name or example-robot-data is not installed.
    """
    try:
        import example_robot_data as erd
        from example_robot_data.robots_loader import ROBOTS
    except ImportError as exc:  # pragma: no cover - it is a dependency
        raise RobotNotFoundError(name, []) from exc
    if name not in ROBOTS:
        raise RobotNotFoundError(name, sorted(EXAMPLE_ARMS))
    loader = ROBOTS[name]
    rel = str(Path(loader.path) / loader.urdf_subpath / loader.urdf_filename)
    model_path = erd.getModelPath(rel)
    return str(Path(model_path) / rel), str(Path(model_path).parent.parent)


__all__ = ["EXAMPLE_ARMS", "ArmSpec", "KinematicsBuffers", "Robot", "example_robot_data_urdf"]
