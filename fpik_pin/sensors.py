"""Real sensors: plug-in plants, the sensor's frame, the marker offset, position-only readings.

A motion-capture system or a camera measures a *marker* in its *own* frame, not the tool in the
robot's base frame. :class:`Registration` holds the two rigid transforms that relate them:

* ``base``: the pose of the robot's base in the sensor's frame, T_sb (from a frame
  registration; see docs/calibration.md);
* ``marker``: the pose of the marker in the tool (end-effector) frame, T_tm.

A marker pose T_sm seen by the sensor is the tool pose T_bt = T_sb⁻¹ · T_sm · T_tm⁻¹ in the base
frame (:meth:`Registration.to_robot`), and a target given as a marker pose in the sensor's
frame maps by the very same transform, so measurements and targets always agree.
:class:`RegisteredPlant` applies it to every reading of any plant.

A *position-only* sensor (one marker, no orientation) returns 3 values [m]. The driver turns such
a reading into a pose12 with an identity rotation (:func:`fpik_pin.tracking.sensor.check_reading`)
and needs a position-only task: zero task weights F on the 9 rotation entries
(:data:`POSITION_ONLY_F`). Its marker must then be the end-effector frame itself (a marker offset
needs the tool's orientation, which such a sensor does not see): give the nominal model a frame
at the marker (a fixed joint in the URDF) and name it with ``frame``.

:func:`load_plant` makes a plug-in plant from ``"module:Class"`` (or ``"path/file.py:Class"``)
and keyword arguments, as ``fpik track --plant`` does.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin.exceptions import ConfigurationError, ParameterError
from fpik_pin.pose import check_pose12, from_quaternion, pose12

#: Task weights of a position-only task: the rotation entries dropped, x, y, z kept.
POSITION_ONLY_F: tuple[float, ...] = (0.0,) * 9 + (1.0,) * 3


def as_transform(spec: Any, what: str) -> np.ndarray:
    """A rigid transform as a 4×4 matrix from any of the usual forms.

    Args:
        spec: None (identity); 3 values (a translation [m]); 7 values (x, y, z [m], then a unit
            quaternion qx, qy, qz, qw); 12 values (pose12); or a 4×4 homogeneous matrix.
        what: The argument's name, for error messages.

    Raises:
        ParameterError: Anything else, or a rotation that is not one.
    """
    T = np.eye(4)
    if spec is None:
        return T
    try:
        a = np.asarray(spec, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be numbers, got {spec!r:.60}") from None
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{what} must be finite, got {a.tolist()}")
    try:
        if a.shape == (4, 4):
            x = check_pose12(pose12(a[:3, :3], a[:3, 3]), what, tol=1e-6)
            if not np.allclose(a[3], [0, 0, 0, 1]):
                raise ParameterError(f"{what}: the last row of a 4x4 transform must be 0, 0, 0, 1")
        elif a.shape == (3,):
            x = pose12(np.eye(3), a)
        elif a.shape == (7,):
            x = from_quaternion(a[:3], a[3:], tol=1e-3)
        elif a.shape == (12,):
            x = check_pose12(a, what, tol=1e-6)
        else:
            raise ParameterError(
                f"{what} has shape {a.shape}; valid: 3 values (x,y,z [m]), 7 (x,y,z,qx,qy,qz,qw), "
                "12 (pose12) or a 4x4 matrix"
            )
    except ParameterError:
        raise
    except Exception as exc:  # a PoseError or pinocchio's complaint about the rotation
        raise ParameterError(f"{what} is not a rigid transform: {exc}") from None
    T[:3, :3] = x[:9].reshape(3, 3)
    T[:3, 3] = x[9:]
    return T


def _matrix(x: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = x[:9].reshape(3, 3)
    T[:3, 3] = x[9:]
    return T


class Registration:
    """Where the sensor and the marker are: the base in the sensor frame, the marker on the tool.

    Args:
        base: T_sb, the robot base's pose in the sensor's frame (see :func:`as_transform` for
            the forms accepted); default identity.
        marker: T_tm, the marker's pose in the end-effector frame; default identity.
    """

    def __init__(self, base: Any = None, marker: Any = None):
        self.base = as_transform(base, "base")
        self.marker = as_transform(marker, "marker")
        self._base_inv = np.linalg.inv(self.base)
        self._marker_inv = np.linalg.inv(self.marker)

    @property
    def identity(self) -> bool:
        """Whether both transforms are the identity (nothing to do)."""
        return bool(np.array_equal(self.base, np.eye(4)) and np.array_equal(self.marker, np.eye(4)))

    @property
    def has_marker_offset(self) -> bool:
        """Whether the marker is not the tool frame."""
        return not np.array_equal(self.marker, np.eye(4))

    def to_robot(self, poses: np.ndarray) -> np.ndarray:
        """Marker poses in the sensor frame → tool poses in the base frame: T_sb⁻¹ T_sm T_tm⁻¹.

        Args:
            poses: pose12, shape (12,) or (K, 12).
        """
        return self._map(poses, self._base_inv, self._marker_inv)

    def to_sensor(self, poses: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`to_robot`: tool poses in the base → marker poses in the sensor."""
        return self._map(poses, self.base, self.marker)

    def position_to_robot(self, p: np.ndarray) -> np.ndarray:
        """A marker position [m] in the sensor frame → in the base frame (no marker offset)."""
        p = np.asarray(p, dtype=float)
        return self._base_inv[:3, :3] @ p + self._base_inv[:3, 3]

    @staticmethod
    def _map(poses: np.ndarray, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        X = np.asarray(poses, dtype=float)
        rows = X.reshape(-1, 12)
        out = np.empty_like(rows)
        for k, x in enumerate(rows):
            T = left @ _matrix(x) @ right
            out[k] = pose12(T[:3, :3], T[:3, 3])
        return out.reshape(X.shape)

    def to_dict(self) -> dict[str, list[list[float]]]:
        """Both transforms as nested lists (result metadata)."""
        return {"base": self.base.tolist(), "marker": self.marker.tolist()}


_POSITION_ONLY_MARKER = (
    "a position-only reading (3 values) cannot take a marker offset: the tool's orientation is "
    "not measured; make the marker the end-effector frame instead (a frame at the marker in the "
    "nominal URDF, named with frame / --frame) and drop the marker offset"
)


class RegisteredPlant:
    """A plant seen through a :class:`Registration`: readings as tool poses in the base frame.

    The wrapped plant returns marker poses (or positions) in the sensor's frame.

    Readings of 3 values (position-only) are mapped as positions; they need the identity marker
    (see the module doc). A ``true_pose(q)`` of the wrapped plant is mapped the same way.

    Args:
        plant: Any object with ``nq`` and ``measure(q)``.
        registration: The frames; default identity.

    Raises:
        ConfigurationError: The plant has no ``nq`` or ``measure``, or it declares
            ``position_only = True`` while the registration has a marker offset.
    """

    def __init__(self, plant: Any, registration: Registration | None = None):
        self.nq = check_plant(plant)
        self.plant = plant
        self.registration = registration if registration is not None else Registration()
        self.position_only = bool(getattr(plant, "position_only", False))
        if self.position_only and self.registration.has_marker_offset:
            raise ConfigurationError(_POSITION_ONLY_MARKER)
        if callable(getattr(plant, "true_pose", None)):
            self.true_pose = self._true_pose

    def _convert(self, reading: Any) -> Any:
        if reading is None:
            return None
        try:
            r = np.asarray(reading, dtype=float)
        except (TypeError, ValueError):
            return reading  # the driver names the broken reading
        if r.shape == (3,):
            self.position_only = True
            if self.registration.has_marker_offset:
                # A setup error, not a lost reading (a MeasurementError would be counted lost).
                raise ConfigurationError(_POSITION_ONLY_MARKER)
            return self.registration.position_to_robot(r)
        if r.shape == (12,) and np.all(np.isfinite(r)):
            return self.registration.to_robot(r)
        return reading

    def measure(self, q: np.ndarray) -> Any:
        """The wrapped plant's reading at q, in the base frame, of the tool."""
        return self._convert(self.plant.measure(q))

    def _true_pose(self, q: np.ndarray) -> np.ndarray:
        return self._convert(self.plant.true_pose(q))

    def params(self) -> dict[str, Any]:
        """The wrapped plant's description and the frames, for result metadata."""
        inner = self.plant.params() if hasattr(self.plant, "params") else {}
        return {
            "type": type(self.plant).__name__,
            **inner,
            "registration": self.registration.to_dict(),
        }


def check_plant(plant: Any) -> int:
    """``plant``'s ``nq``, checked: an integer >= 1, and a ``measure`` method.

    Raises:
        ConfigurationError: Either is missing or wrong, or reading ``nq`` raised (named).
    """
    try:
        nq = getattr(plant, "nq", None)
    except Exception as exc:  # a property of the plug-in that fails (not connected, ...)
        first_line = (str(exc).splitlines() or [""])[0][:80]
        raise ConfigurationError(
            f"plant {type(plant).__name__}.nq raised {type(exc).__name__}: {first_line} "
            "(nq must be the arm's number of joints, an integer >= 1)"
        ) from None
    if isinstance(nq, bool) or not isinstance(nq, (int, np.integer)) or nq < 1:
        raise ConfigurationError(
            f"plant {type(plant).__name__} needs an attribute nq (an integer >= 1), got {nq!r}"
        )
    if not callable(getattr(plant, "measure", None)):
        raise ConfigurationError(f"plant {type(plant).__name__} needs a method measure(q)")
    return int(nq)


def load_plant(spec: str, kwargs: dict[str, Any] | None = None) -> Any:
    """A plug-in plant: ``Class(**kwargs)`` for ``"module:Class"`` or ``"path/file.py:Class"``.

    Args:
        spec: An importable module (e.g. ``mylab.sensors``) or a ``.py`` file, a colon, and
            the name of a class (or factory) in it.
        kwargs: Keyword arguments of the constructor (JSON-like).

    Raises:
        ConfigurationError: A spec that is not ``module:Class``, a module or name that does
            not exist, a constructor that fails, or an object without ``nq`` and ``measure``.
    """
    module_name, sep, attr = str(spec).rpartition(":")
    if not sep or not module_name or not attr.isidentifier():
        raise ConfigurationError(
            f"plant {spec!r} is not of the form module:Class or path/file.py:Class"
        )
    if kwargs is not None and not isinstance(kwargs, dict):
        raise ConfigurationError(f"plant arguments must be a JSON object, got {kwargs!r:.60}")
    try:
        if module_name.endswith(".py"):
            path = Path(module_name)
            if not path.is_file():
                raise ConfigurationError(f"plant module file {module_name} does not exist")
            unique = f"fpik_plugin_{abs(hash(str(path.resolve())))}"
            loader = importlib.util.spec_from_file_location(unique, path)
            module = importlib.util.module_from_spec(loader)
            sys.modules[unique] = module
            loader.loader.exec_module(module)
        else:
            module = importlib.import_module(module_name)
    except ConfigurationError:
        raise
    except Exception as exc:
        raise ConfigurationError(
            f"plant module {module_name} cannot be imported: {type(exc).__name__}: {exc}"
        ) from None
    factory = getattr(module, attr, None)
    if not callable(factory):
        names = [
            n for n in dir(module) if not n.startswith("_") and isinstance(getattr(module, n), type)
        ]
        raise ConfigurationError(
            f"plant module {module_name} has no class {attr}; its classes: {', '.join(names)}"
        )
    try:
        plant = factory(**(kwargs or {}))
    except Exception as exc:
        raise ConfigurationError(
            f"plant {spec}({kwargs or ''}) failed: {type(exc).__name__}: {exc}"
        ) from None
    check_plant(plant)
    return plant


__all__ = [
    "POSITION_ONLY_F",
    "RegisteredPlant",
    "Registration",
    "as_transform",
    "check_plant",
    "load_plant",
]
