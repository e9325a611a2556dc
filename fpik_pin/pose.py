"""The pose12 convention and the pose errors used everywhere in fpik_pin.

A pose12 vector is the paper's redundant pose x (Section 2, m = 12)::

    x = [R11, R12, R13, R21, R22, R23, R31, R32, R33, px, py, pz]

the 9 entries of the frame's rotation matrix R (columns: the frame's axes in world
coordinates) in row-major order, then the frame origin's position p [m] in the world frame.
Diagonal weights F of the paper follow this order: F[:9] weigh orientation, F[9:] position.

Rotation algebra (exp, quaternions, SE(3)) is Pinocchio's; this module adapts it to pose12.
The one exception is :func:`orientation_error`, the angle of ``pin.log3`` computed for all
rows of an array at once (a per-row ``log3`` cost more than a whole tracking run's results).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from fpik_pin.checks import real_array
from fpik_pin.exceptions import PoseError

#: Default tolerance on |RᵀR - I| (max entry) for a pose12 to count as a rotation.
ORTHONORMAL_TOL = 1e-6


def pose12(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Packs a rotation matrix (3, 3) and a position (3,) [m] into a pose12 vector."""
    return np.concatenate([np.asarray(rotation, dtype=float).reshape(9), np.asarray(translation)])


def rotation_of(x: np.ndarray) -> np.ndarray:
    """The rotation matrix of a pose12 vector (or of each row of a (K, 12) array)."""
    x = np.asarray(x, dtype=float)
    return x[..., :9].reshape(*x.shape[:-1], 3, 3)


def position_of(x: np.ndarray) -> np.ndarray:
    """The position [m] of a pose12 vector (or of each row of a (K, 12) array)."""
    return np.asarray(x, dtype=float)[..., 9:12]


def to_se3(x: np.ndarray) -> pin.SE3:
    """A pose12 vector as a ``pinocchio.SE3``."""
    return pin.SE3(rotation_of(x).copy(), position_of(x).copy())


def from_se3(placement: pin.SE3) -> np.ndarray:
    """A ``pinocchio.SE3`` as a pose12 vector."""
    return pose12(placement.rotation, placement.translation)


def from_quaternion(
    position: np.ndarray, quat_xyzw: np.ndarray, *, tol: float = 1e-6
) -> np.ndarray:
    """A pose12 from a position [m] and a unit quaternion (x, y, z, w).

    Raises:
        PoseError: The quaternion is not of unit norm within ``tol`` or not finite.
    """
    quat = np.asarray(quat_xyzw, dtype=float)
    position = np.asarray(position, dtype=float)
    if quat.shape != (4,) or position.shape != (3,):
        raise PoseError(
            f"expected a position of shape (3,) and a quaternion of shape (4,), got "
            f"{position.shape} and {quat.shape}"
        )
    if not (np.all(np.isfinite(quat)) and np.all(np.isfinite(position))):
        raise PoseError("position or quaternion has non-finite entries")
    norm = float(np.linalg.norm(quat))
    if abs(norm - 1.0) > tol:
        raise PoseError(
            f"quaternion {quat.tolist()} has norm {norm:.6g}; a unit quaternion is needed"
        )
    rotation = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).normalized().toRotationMatrix()
    return pose12(rotation, position)


def to_quaternion(x: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of a pose12's rotation."""
    quat = pin.Quaternion(rotation_of(x).copy())
    return np.array([quat.x, quat.y, quat.z, quat.w])


def check_pose12(x: np.ndarray, what: str = "pose", *, tol: float = ORTHONORMAL_TOL) -> np.ndarray:
    """Validates one pose12 vector.

    Args:
        x: The candidate, shape (12,).
        what: How to name it in the error message.
        tol: Allowed max |RᵀR - I| entry; det(R) must be positive.

    Returns:
        ``x`` as a float array.

    Raises:
        PoseError: Wrong shape, non-finite entries, or a rotation part that is not a rotation.
    """
    arr = real_array(what, x, PoseError)
    if arr.shape != (12,):
        raise PoseError(f"{what} has shape {arr.shape}; a pose12 vector has shape (12,)")
    check_pose_array(arr[None, :], what, tol=tol)
    return arr


def check_pose_array(
    poses: np.ndarray, what: str = "targets", *, tol: float = ORTHONORMAL_TOL
) -> np.ndarray:
    """Validates a (K, 12) array of pose12 rows; see :func:`check_pose12`.

    Raises:
        PoseError: Wrong shape, empty, non-finite, or non-orthonormal rotation entries; the
            message names the first bad row.
    """
    arr = real_array(what, poses, PoseError)
    if arr.ndim != 2 or arr.shape[1] != 12:
        raise PoseError(f"{what} has shape {arr.shape}; expected (K, 12) pose12 rows")
    if arr.shape[0] == 0:
        raise PoseError(f"{what} is empty; at least one pose is needed")
    finite = np.all(np.isfinite(arr), axis=1)
    if not np.all(finite):
        row = int(np.flatnonzero(~finite)[0])
        raise PoseError(f"{what} row {row} has non-finite entries")
    R = rotation_of(arr)
    gram = np.einsum("kji,kjl->kil", R, R) - np.eye(3)
    dev = np.abs(gram).reshape(len(arr), 9).max(axis=1)
    det = np.linalg.det(R)
    bad = (dev > tol) | (det <= 0)
    if np.any(bad):
        row = int(np.flatnonzero(bad)[0])
        raise PoseError(
            f"{what} row {row}: rotation entries are not a rotation matrix "
            f"(max |RᵀR - I| = {dev[row]:.3g}, det = {det[row]:.3g}; tolerance {tol:g})"
        )
    return arr


def position_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance [m] between the positions of pose12 vectors (row-wise)."""
    return np.linalg.norm(position_of(a) - position_of(b), axis=-1)


def orientation_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geodesic angle [rad] of R_aᵀ R_b, row-wise; in [0, π].

    The angle of M = R_aᵀ R_b is atan2(|vee(M - Mᵀ)| / 2, (tr M - 1) / 2): both its sine and
    its cosine, so it keeps full precision near 0 and near π (the norm of ``pin.log3``, for
    all rows at once).
    """
    Ra, Rb = rotation_of(a), rotation_of(b)
    rel = np.matmul(np.swapaxes(Ra, -1, -2), Rb)
    skew = np.stack(
        (rel[..., 2, 1] - rel[..., 1, 2], rel[..., 0, 2] - rel[..., 2, 0],
         rel[..., 1, 0] - rel[..., 0, 1]),
        axis=-1,
    )  # fmt: skip
    cos = (np.trace(rel, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arctan2(np.linalg.norm(skew, axis=-1) / 2.0, cos)


def orientation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """:func:`orientation_error` of two pose12 [rad], in scalar arithmetic.

    It runs once per reading (the online loop's ``max_orientation_error``), where numpy's
    per-call cost over one row would dominate (measured in that loop: 20 µs a reading,
    against 5 µs).
    """
    p, q = a[:9].tolist(), b[:9].tolist()
    # rel = R_aᵀ R_b: rel[i][j] = sum_k R_a[k][i] R_b[k][j].
    rel = [[p[i] * q[j] + p[3 + i] * q[3 + j] + p[6 + i] * q[6 + j] for j in range(3)]
           for i in range(3)]  # fmt: skip
    x, y, z = rel[2][1] - rel[1][2], rel[0][2] - rel[2][0], rel[1][0] - rel[0][1]
    cos = (rel[0][0] + rel[1][1] + rel[2][2] - 1.0) / 2.0
    return math.atan2(math.sqrt(x * x + y * y + z * z) / 2.0, cos)


def frobenius_orientation_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The paper's orientation error: the Euclidean norm of the 9 rotation entries' difference."""
    return np.linalg.norm(np.asarray(a)[..., :9] - np.asarray(b)[..., :9], axis=-1)


def small_rotation(rng: np.random.Generator, std: float) -> np.ndarray:
    """A random rotation exp([w]x), w ~ N(0, std² I) [rad]; exactly orthonormal."""
    return pin.exp3(rng.normal(0.0, std, 3))


__all__ = [
    "ORTHONORMAL_TOL",
    "check_pose12",
    "check_pose_array",
    "frobenius_orientation_error",
    "from_quaternion",
    "from_se3",
    "orientation_angle",
    "orientation_error",
    "pose12",
    "position_error",
    "position_of",
    "rotation_of",
    "small_rotation",
    "to_quaternion",
    "to_se3",
]
