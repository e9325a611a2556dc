"""The steps' least squares F½ (x^N - pose) ≈ F½ T(R) J6 W½ y, in 6 rows or in pose12's 12.

:func:`task_system` is the readable reference; :mod:`fpik_pin.kernels.pose_rows` is its
compiled twin. The secant solver's steps solve it by CGLS.
"""

from __future__ import annotations

import math

import numpy as np

from fpik_pin.solvers.so3 import skew, tangent_map


def rotation_weight_uniform(F: np.ndarray) -> bool:
    """Whether F's nine rotation weights are one number (the 6-row form)."""
    return bool(np.all(F[:9] == F[0]))


def task_system(
    F: np.ndarray, W: np.ndarray, pose: np.ndarray, J6: np.ndarray, target: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """(A, e, rest): the least squares min_y |e - A y|² + rest, y = W^-½ Δq [rad].

    ``pose`` and ``target`` are pose12 [m, rotation entries], J6 the 6×n frame Jacobian [m/rad,
    rad/rad] (world axes, [linear; angular]). In pose12's 12 rows A = F½ T(R) J6 W½ and
    e = F½ (target - pose). Where F's nine rotation weights are one number f (the default),
    T(R)'s columns are orthogonal, of square norms F_p (position) and 2 f (rotation), so the
    same least squares takes 6 rows: A = [F_p½ J_lin; (2f)½ J_ang] W½ and
    e = [F_p½ Δp; (2f)½ w], w = ½ Σ_c R_c × R^N_c (the columns R_c of pose's rotation and
    R^N_c of the target's), plus the part of the residual no step changes,
    rest = f |R^N - R - [w]x R|². CGLS sees the same AᵀA and Aᵀe, at half the cost per sweep.
    """
    sw = np.sqrt(W)
    R = pose[:9].reshape(3, 3)
    if not rotation_weight_uniform(F):
        sf = np.sqrt(F)
        return sf[:, None] * (tangent_map(R) @ J6) * sw, sf * (target - pose), 0.0
    f, sp = float(F[0]), np.sqrt(F[9:])
    d = np.concatenate((sp, np.full(3, math.sqrt(2.0 * f))))
    Rt = target[:9].reshape(3, 3)
    w = 0.5 * np.cross(R.T, Rt.T).sum(axis=0)
    e = np.concatenate((sp * (target[9:] - pose[9:]), math.sqrt(2.0 * f) * w))
    rest = f * float(np.sum((Rt - R - skew(w) @ R) ** 2))
    return d[:, None] * J6 * sw, e, rest


__all__ = ["rotation_weight_uniform", "task_system"]
