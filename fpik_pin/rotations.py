"""Rotations in n dimensions: the generalized Rodrigues formula and the abstract rotation.

* :class:`PlaneRotation` / :func:`plane_rotation`: eq. (2.10)-(2.11). For unit vectors
  e_b (the start direction) and e_a ⟂ e_b, ``G = e_a e_bᵀ - e_b e_aᵀ`` generates rotations in
  their plane and ``O = exp(ξG) = I + sin ξ G + (1 - cos ξ) G²``. O maps e_b to
  ``cos ξ e_b + sin ξ e_a``, so it turns the direction of u toward v.
* :func:`abstract_rotation`: the listing ``AdaptiveDeform`` of Section 4.1: three n-vectors
  are augmented by one buffer component to a common norm R_a, the rotation taking B (realized)
  to A (desired) is found, and λ_a times its angle is applied to C (deformed).

Both are applied as rank-2 updates; no n×n matrix is formed unless asked for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import ParameterError

#: Largest dimension of a plane rotation (a vector of this many entries).
MAX_DIMENSION = 10**7
#: Largest explicit rotation matrix (rows; 8e8 bytes).
MAX_MATRIX = 10**4

#: Below this norm a vector has no direction: the rotation is the identity.
DEGENERATE_NORM = 1e-14

AortBRule = Literal["orthogonal", "listing"]
AORTB_RULES: tuple[str, ...] = ("orthogonal", "listing")


def _dot(x: np.ndarray, y: np.ndarray) -> float:
    """X · y summed in index order, as the compiled kernels sum.

    BLAS may sum in another order; near an undefined plane (u, v antiparallel to 1e-13) the
    rotation hangs on the last bits of these sums, and a fixed order lets the kernels be
    checked against this reference there too (tests/test_kernels.py).
    """
    s = 0.0
    for a, b in zip(x.tolist(), y.tolist(), strict=True):
        s += a * b
    return s


@dataclass(frozen=True)
class PlaneRotation:
    """The rotation exp(ξ G), G = e_a e_bᵀ - e_b e_aᵀ, stored by its plane and angle.

    Attributes:
        e_a: Unit vector ⟂ e_b (zero for the identity).
        e_b: Unit start direction (zero for the identity).
        angle: ξ [rad].
    """

    e_a: np.ndarray
    e_b: np.ndarray
    angle: float

    def __post_init__(self):
        if not (checks.is_real(self.angle) and math.isfinite(self.angle)):
            raise ParameterError(f"angle must be a finite number [rad], got {self.angle!r:.40}")
        a, b = np.shape(self.e_a), np.shape(self.e_b)
        if len(a) != 1 or a != b:
            raise ParameterError(f"e_a and e_b must be vectors of one length, got shapes {a}, {b}")

    @classmethod
    def identity(cls, n: int) -> PlaneRotation:
        """The identity rotation of R^n (1 <= n <= MAX_DIMENSION)."""
        n = checks.whole("n", n, 1, MAX_DIMENSION)
        zero = np.zeros(n)
        return cls(zero, zero, 0.0)

    @classmethod
    def between(cls, u: np.ndarray, v: np.ndarray, fraction: float = 1.0) -> PlaneRotation:
        """The rotation in the plane of u and v turning u's direction toward v's.

        Args:
            u: Start vector.
            v: Goal vector (same length as u).
            fraction: Part of the angle between u and v to rotate by (1: all the way).

        Returns:
            The rotation; the identity when u or v is (near) zero or they are (anti)parallel,
            where the plane is undefined.
        """
        u = checks.real_array("u", u)
        v = checks.real_array("v", v)
        if u.ndim != 1 or u.shape != v.shape:
            raise ParameterError(f"u and v must be vectors of one length, got {u.shape}, {v.shape}")
        fraction = checks.real("fraction", fraction)
        nu = math.sqrt(_dot(u, u))
        nv = math.sqrt(_dot(v, v))
        if not (math.isfinite(nu) and math.isfinite(nv)) and not (
            np.isfinite(u).all() and np.isfinite(v).all()
        ):
            raise ParameterError("u and v must have finite entries")
        if nu < DEGENERATE_NORM or nv < DEGENERATE_NORM:
            return cls.identity(u.size)
        e_b = u / nu
        c = _dot(e_b, v)
        v_perp = v - c * e_b
        # A second Gram-Schmidt pass: for nearly (anti)parallel u and v the first leaves v_perp
        # with a component along e_b of order eps |v|, which is not small relative to v_perp
        # and would make O non-orthogonal (by up to 1e-3 when turning by ~π).
        v_perp = v_perp - _dot(e_b, v_perp) * e_b
        n_perp = math.sqrt(_dot(v_perp, v_perp))
        if n_perp <= DEGENERATE_NORM * nv:
            return cls.identity(u.size)
        angle = math.atan2(n_perp, c)
        return cls(v_perp / n_perp, e_b, fraction * angle)

    def apply(self, x: np.ndarray) -> np.ndarray:
        """O x as a rank-2 update: x + sin ξ G x + (1 - cos ξ) G² x."""
        if self.angle == 0.0:
            return np.array(x, dtype=float, copy=True)
        return _rodrigues_apply(self.e_a, self.e_b, self.angle, x)

    def matrix(self) -> np.ndarray:
        """O as an explicit n×n matrix (for tests and diagnostics; n <= MAX_MATRIX)."""
        if self.e_a.size > MAX_MATRIX:
            raise ParameterError(
                f"a {self.e_a.size}x{self.e_a.size} matrix is too large (at most {MAX_MATRIX} "
                "rows); use apply(x)"
            )
        return _rodrigues_matrix(self.e_a, self.e_b, self.angle)


def _rodrigues_apply(e_a: np.ndarray, e_b: np.ndarray, angle: float, x: np.ndarray) -> np.ndarray:
    # G x = e_a (e_b·x) - e_b (e_a·x);  G² x = -(e_a (e_a·x) + e_b (e_b·x)) for e_a ⟂ e_b.
    # The listing's vectors need not be orthonormal, so G² is expanded in general form.
    ax = _dot(e_a, x)
    bx = _dot(e_b, x)
    gx = e_a * bx - e_b * ax
    g2x = e_a * _dot(e_b, gx) - e_b * _dot(e_a, gx)
    return x + math.sin(angle) * gx + (1.0 - math.cos(angle)) * g2x


def _rodrigues_matrix(e_a: np.ndarray, e_b: np.ndarray, angle: float) -> np.ndarray:
    G = np.outer(e_a, e_b) - np.outer(e_b, e_a)
    return np.eye(e_a.size) + math.sin(angle) * G + (1.0 - math.cos(angle)) * (G @ G)


def plane_rotation(u: np.ndarray, v: np.ndarray, fraction: float = 1.0) -> np.ndarray:
    """The matrix of :meth:`PlaneRotation.between` (eq. 2.10-2.11), shape (n, n)."""
    return PlaneRotation.between(u, v, fraction).matrix()


@dataclass(frozen=True)
class AbstractRotationResult:
    """What :func:`abstract_rotation` returns.

    Attributes:
        deformed: The new deformed vector (the first n components of O C), shape (n,).
        angle: λ_a times the angle between B and A [rad] (the listing's second output).
        overflow: True when a vector was longer than R_a, so the listing's ``abs()`` was
            needed and the augmented vectors no longer share the norm R_a.
        augmented: The whole rotated (n+1)-vector O C, buffer component last.
    """

    deformed: np.ndarray
    angle: float
    overflow: bool
    augmented: np.ndarray


def _augment(v: np.ndarray, radius: float) -> tuple[np.ndarray, bool]:
    sq = _dot(v, v)
    # The listing takes abs(): for |v| > R the buffer is sqrt(|v|² - R²), not an equal norm.
    return np.append(v, math.sqrt(abs(radius * radius - sq))), sq > radius * radius


def abstract_rotation(
    realized: np.ndarray,
    deformed: np.ndarray,
    desired: np.ndarray,
    R_a: float,
    lambda_a: float,
    eps_a: float = 1e-12,
    *,
    aortb: AortBRule = "orthogonal",
) -> AbstractRotationResult:
    """The listing ``AdaptiveDeform`` of Section 4.1.

    Args:
        realized: b, what the previous deformation produced (the listing's ``realized_prev``).
        deformed: c, the vector to transform (``deformed_prev``; in the FPI: q).
        desired: a, the goal for b (``desired_now``).
        R_a: The abstract radius [same unit as the vectors], > 0.
        lambda_a: The fraction of the B→A angle applied to C.
        eps_a: Regularizer of the unit vector e_a (``epsa``), ≥ 0.
        aortb: ``"orthogonal"`` (default): A⊥B = A - (Bᵀ A) B / |B|², the part of A
            orthogonal to B. ``"listing"``: the listing's ``A - (Bᵀ B) B / R²``, which is
            A - B whenever |B| = R (see docs/paper.md).

    Returns:
        The new deformed vector (no limiter applied), the angle used, and the overflow flag.
    """
    R_a = checks.real("R_a", R_a, above=0)
    lambda_a = checks.real("lambda_a", lambda_a)
    eps_a = checks.real("eps_a", eps_a, least=0)
    if aortb not in AORTB_RULES:
        raise ParameterError(f'aortb "{aortb}" unknown; valid: {", ".join(AORTB_RULES)}')
    a, b, c = (checks.real_array(n, x) for n, x in
               (("desired", desired), ("realized", realized), ("deformed", deformed)))  # fmt: skip
    if a.ndim != 1 or not a.shape == b.shape == c.shape or not np.isfinite([a, b, c]).all():
        raise ParameterError(
            f"realized, deformed and desired must be finite vectors of one length, got shapes "
            f"{b.shape}, {c.shape}, {a.shape}"
        )
    A, over_a = _augment(a, R_a)
    B, over_b = _augment(b, R_a)
    C, over_c = _augment(c, R_a)
    if aortb == "orthogonal":
        AortB = A - (_dot(B, A) / _dot(B, B)) * B
    else:
        AortB = A - (_dot(B, B) / (R_a * R_a)) * B
    norm_aortb = math.sqrt(_dot(AortB, AortB))
    overflow = over_a or over_b or over_c
    if norm_aortb + eps_a <= DEGENERATE_NORM:  # A ∥ B: nothing to rotate (and no 0/0)
        return AbstractRotationResult(C[:-1].copy(), 0.0, overflow, C)
    e_a = AortB / (eps_a + norm_aortb)
    e_b = B / R_a
    fi = math.asin(min(1.0, norm_aortb / R_a))
    angle = lambda_a * fi
    transformed = _rodrigues_apply(e_a, e_b, angle, C) if angle != 0.0 else C
    return AbstractRotationResult(transformed[:-1].copy(), angle, overflow, transformed)


__all__ = [
    "AORTB_RULES",
    "AbstractRotationResult",
    "PlaneRotation",
    "abstract_rotation",
    "plane_rotation",
]
