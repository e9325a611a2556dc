"""The robot model: :class:`Robot`, a serial chain backed by Pinocchio.

A :class:`Robot` is a serial chain from the URDF's root to one end-effector frame. Everything
the solvers need from a model goes through it:

* ``pose12(q)``: the paper's redundant pose vector x (see :mod:`fpik_pin.pose` for the order),
* ``jacobian12(q)``: dx/dq, shape (12, nq),
* ``placement(q)``: the frame's pose as a ``pinocchio.SE3``.

Joint coordinates q always have one entry per degree of freedom (``nq == nv``): a URDF
``continuous`` joint is one unbounded angle [rad] here, although Pinocchio stores it as
(cos, sin). Joints that are not on the chain to the chosen frame (fingers, other arms) are
locked at their neutral value.

The joints themselves (their names, types and limits, q's checks and sampling, q in
Pinocchio's layout) are :class:`~fpik_pin.robot.joints.JointSpace`'s, a base of
:class:`Robot`. Reading and checking URDF text is :mod:`fpik_pin.urdf`'s job, building the
chain's model :mod:`fpik_pin.chain`'s, and "which robot is that name" :mod:`fpik_pin.catalog`'s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from fpik_pin import checks
from fpik_pin.chain import build_chain, frame_id
from fpik_pin.exceptions import ConfigurationError, URDFError
from fpik_pin.robot.buffers import KinematicsBuffers
from fpik_pin.robot.joints import JointSpace
from fpik_pin.robot.pickling import model_bytes, model_from
from fpik_pin.urdf import read_urdf_text

# Levi-Civita symbol: vec_rowmajor([w]x R) = einsum("rlk,kj->rjl", EPS, R) @ w.
_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0


class Robot(JointSpace):
    """A serial kinematic chain with one end-effector frame, backed by Pinocchio.

    Build one with :meth:`from_urdf`, :meth:`from_urdf_string` or
    :meth:`from_example_robot_data`; the paper's arms come from :func:`fpik_pin.paper_arm`,
    and :func:`fpik_pin.load_robot` resolves any of them from a name, a path or a result's
    ``source``.

    Attributes:
        name: A short name (URDF robot name or example-robot-data name).
        source: Where the model came from (file path, ``example-robot-data:<name>``, ...).
        frame: The end-effector frame's URDF name.
        urdf_xml: The URDF text the model was built from (used by visualization).
        package_dirs: Directories searched for ``package://`` mesh URIs.
        locked_joints: Chain joints of the URDF locked by :meth:`with_locked_joints`, name ->
            value [rad or m] (empty for the URDF's own chain): ``urdf_xml`` still moves them.
        full_model: The chain's Pinocchio model before any joint was locked (:attr:`model`
            itself when none was). Read-only, as :attr:`model`: a robot pickles both once.
        joint_names: The chain's joints, base to tip (q's order).
        joint_types: ``"revolute"``, ``"continuous"`` or ``"prismatic"`` per joint.
        lower: Per joint, its lower limit [rad or m]; -inf without one.
        upper: Per joint, its upper limit [rad or m]; inf without one.
        rangeless_joints: Revolute and prismatic joints whose URDF range is empty (lower ==
            upper; a ``<limit>`` without lower and upper reads as [0, 0]). Their limits are
            taken as (-inf, inf), as a continuous joint's: clamping into [0, 0] would freeze
            them, and starts, homes and excitations drawn in it would all be 0.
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
        locked_joints: dict[str, float] | None = None,
    ):
        self._model = model
        self._data = model.createData()
        self.name = name
        self.source = source
        self.urdf_xml = urdf_xml
        self.package_dirs = [str(p) for p in package_dirs]
        self.full_model = full_model if full_model is not None else model
        self.frame_was_default = frame_was_default
        self.locked_joints = dict(locked_joints or {})
        self._fid = frame_id(model, frame)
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
        if not isinstance(values, Mapping):
            raise ConfigurationError(
                f"values must be a dict of joint name -> position, got {type(values).__name__}"
            )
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
            if (
                self.joint_types[i] == "continuous"
                or not checks.is_real(value)
                or not np.isfinite(value)
            ):
                raise ConfigurationError(f'joint "{name}" cannot be locked at {value!r}')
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
            locked_joints={**self.locked_joints, **{k: float(v) for k, v in values.items()}},
        )

    def kinematics_buffers(self) -> KinematicsBuffers:
        """A fresh Pinocchio data with live result views, for one run of a compiled loop."""
        return KinematicsBuffers(self._model, self._model.createData(), self._fid)

    def __getstate__(self) -> dict:
        """Pickles without the Pinocchio data and its views (rebuilt on unpickling).

        The models go as their pickles, made once per robot (:mod:`fpik_pin.robot.pickling`).
        """
        state = self.__dict__.copy()
        for key in ("_data", "_R_view", "_p_view", "_own_buffers", "_pickles"):
            state.pop(key, None)
        pickles = self.__dict__.setdefault("_pickles", {})
        state["_model"] = model_bytes(self._model, pickles)
        full = self.full_model
        state["full_model"] = None if full is self._model else model_bytes(full, pickles)
        return state

    def __setstate__(self, state: dict) -> None:
        """Restores a pickled robot with its own models and fresh Pinocchio data."""
        self.__dict__.update(state)
        self._model = model_from(state["_model"])
        full = state["full_model"]
        self.full_model = self._model if full is None else model_from(full)
        # The bytes just read are these models' pickles: pickling this robot again is free.
        self._pickles = {id(self._model): (self._model, state["_model"])}
        if full is not None:
            self._pickles[id(self.full_model)] = (self.full_model, full)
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
        path = checks.path("URDF file", path, URDFError)
        xml = read_urdf_text(path)
        dirs = package_dirs if package_dirs is not None else []
        dirs = checks.paths("package_dirs", dirs, URDFError) or [str(path.resolve().parent)]
        # An absolute source: a result names a model it can be rebuilt from in any folder.
        return cls.from_urdf_string(xml, frame=frame, source=str(path.resolve()), package_dirs=dirs)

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
        package_dirs = checks.paths("package_dirs", package_dirs, URDFError)
        chain = build_chain(xml, frame, source)
        return cls(
            chain.model,
            chain.frame,
            name=chain.name or Path(source).stem,
            source=source,
            urdf_xml=xml,
            package_dirs=[str(p) for p in package_dirs],
            full_model=chain.full_model,
            frame_was_default=chain.frame_was_default,
        )

    @classmethod
    def from_example_robot_data(cls, name: str, frame: str | None = None) -> Robot:
        """Loads a serial arm that example-robot-data ships, by its name there.

        The same as :func:`fpik_pin.load_robot` with that name.

        Args:
            name: For example ``"panda"``, ``"ur5"``, ``"ur10"``, ``"kinova"``; see
                :data:`fpik_pin.catalog.EXAMPLE_ARMS` (or ``fpik robots``).
            frame: The end-effector frame; by default the arm's flange or hand.

        Returns:
            The robot, with ``source == "example-robot-data:<name>"``.

        Raises:
            RobotNotFoundError: ``name`` is not one of the catalog's example-robot-data arms.
        """
        from fpik_pin.catalog import example_arm  # the catalog builds on this module

        return example_arm(name, frame)

    # ------------------------------------------------------------------ properties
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
        J6 = pin.computeFrameJacobian(
            self._model, self._data, qp, self._fid, pin.LOCAL_WORLD_ALIGNED
        )
        return np.array(J6, dtype=float).reshape(6, self.nq)  # one joint: a 1-D array from pin

    def pose12_and_jacobian12(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``pose12(q)`` and ``jacobian12(q)`` from one kinematics pass.

        Returns:
            (x, J): x of shape (12,), J = dx/dq of shape (12, nq).
        """
        qp = self._to_pin(self.check_q(q))
        J6 = pin.computeFrameJacobian(
            self._model, self._data, qp, self._fid, pin.LOCAL_WORLD_ALIGNED
        ).reshape(6, self.nq)  # one joint: pin gives a 1-D array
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

    def geometry_placements(
        self, geometry: pin.GeometryModel, geometry_data: pin.GeometryData, q: np.ndarray
    ) -> list[np.ndarray]:
        """World transforms of every object of a geometry model at ``q`` (for visualization).

        Args:
            geometry: A geometry model built for :attr:`model` (e.g. the URDF's visuals).
            geometry_data: Its data, updated in place.
            q: Joint coordinates, shape (nq,).

        Returns:
            One homogeneous matrix (4, 4) per geometry object, in its order.
        """
        qp = self._to_pin(self.check_q(q))
        pin.forwardKinematics(self._model, self._data, qp)
        pin.updateGeometryPlacements(self._model, self._data, geometry, geometry_data)
        return [geometry_data.oMg[i].homogeneous for i in range(len(geometry.geometryObjects))]


__all__ = ["Robot"]
