"""CGLS: least squares by products with the matrix and its transpose only (no inverse).

One algorithm for every CGLS step in the package: the secant solver's steps and null
directions, and the Krylov FPI's steps. :func:`cgls` is the readable reference;
:mod:`fpik_pin.kernels.cgls` is its compiled twin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: CGLS stops once |Aᵀ r|² falls below this fraction of its start.
CGLS_RTOL = 1e-28
#: ... or once |Āᵀ r̄| <= CGLS_ATOL |Ā|_F |r̄| (LSQR's stop on the normal equations; Ā, r̄ the
#: shifted system's): the least-squares problem is solved to what rounding allows. An
#: inconsistent system (a target the model cannot reach, e.g. a 6-D pose for a 5-joint arm)
#: keeps |r| large, so without this stop every sweep would run on rounding. CGLS gets there
#: after rank(A) sweeps in exact arithmetic; a sweep past it may throw the step anywhere (a
#: 1-joint arm's step toward a target 3.7 km away: 93 rad or past 1e4 rad, by the rounding).
CGLS_ATOL = 1e-12


@dataclass
class Krylov:
    """What an unshifted solve leaves of its Krylov space for :func:`cgls_shifted`.

    The normal residuals s_k and their squares γ_k, per step its length α_k and A p_k, and
    |A|_F² (for the shifted solve's rounding stop).
    """

    norm2: float = 0.0
    s: list[np.ndarray] = field(default_factory=list)
    gamma: list[float] = field(default_factory=list)
    alpha: list[float] = field(default_factory=list)
    Ap: list[np.ndarray] = field(default_factory=list)


def cgls(
    A: np.ndarray,
    b: np.ndarray,
    sweeps: int,
    floor: float = 0.0,
    radius: float = math.inf,
    shift: float = 0.0,
    rest: float = 0.0,
    keep: Krylov | None = None,
) -> tuple[np.ndarray, int]:
    """At most ``sweeps`` CGLS iterations for min |A y - b|² + ``shift`` |y|² from y = 0.

    Without the shift the minimum-norm direction. Stops early once |A y - b|² ≤ ``floor`` (the
    discrepancy principle: a residual within the noise is not chased, so weak directions of A
    are not resolved on noise alone), where the iterate would leave the ball |y| ≤
    ``radius`` (Steihaug's trust-region rule: it stops on the boundary, so a near-singular
    model cannot command a huge step), and at the two rounding stops above. The shift λ² is
    Levenberg-Marquardt's damping (CG on (AᵀA + λ² I) y = Aᵀ b); it keeps y in the row space of
    A as the undamped sweeps do. ``rest`` is a part of the residual's square no y changes, left
    out of A's rows (the rows an orthonormal change of rows drops): the stops see |r|² + rest.
    ``keep`` (unshifted solves) receives the Krylov space built, for :func:`cgls_shifted`.

    Returns:
        (y, the sweeps run).
    """
    y = np.zeros(A.shape[1])
    r = b.copy()
    s = A.T @ r
    p = s.copy()
    gamma = gamma0 = float(s @ s)
    norm2 = float(np.sum(A * A))
    if keep is not None:
        keep.norm2 = norm2
        keep.s.append(s.copy())
        keep.gamma.append(gamma)
    atol2 = _atol2(norm2, A.shape[1], shift)
    done = 0
    while done < sweeps:
        if _stop(gamma, gamma0, float(r @ r) + rest, floor, atol2, shift, y):
            break
        Ap = A @ p
        denom = float(Ap @ Ap)
        if shift > 0.0:
            denom += shift * float(p @ p)
        if denom == 0.0:
            break
        alpha = gamma / denom
        if keep is not None:
            keep.alpha.append(alpha)
            keep.Ap.append(Ap)
        done += 1
        y, boundary = _advance(y, r, p, Ap, alpha, radius)
        if boundary:
            break
        s = A.T @ r
        if shift > 0.0:
            s -= shift * y
        gamma_new = float(s @ s)
        if keep is not None:
            keep.s.append(s.copy())
            keep.gamma.append(gamma_new)
        p = s + (gamma_new / gamma) * p
        gamma = gamma_new
    return y, done


def _atol2(norm2: float, n: int, shift: float) -> float:
    """CGLS_ATOL² |Ā|_F² for Ā = [A; λ I], |A|_F² = norm2 with n columns.

    With |r̄|² it bounds what rounding leaves of the normal residual's square.
    """
    return CGLS_ATOL * CGLS_ATOL * (norm2 + n * shift)


def _stop(
    gamma: float, gamma0: float, rr: float, floor: float, atol2: float, shift: float, y: np.ndarray
) -> bool:
    """Whether CGLS stops at normal residual² gamma and residual² rr (the rest in it)."""
    if gamma <= CGLS_RTOL * gamma0 or gamma == 0.0 or rr <= floor:
        return True
    if shift > 0.0:
        rr += shift * float(y @ y)  # |r̄|² of the shifted system
    return gamma <= atol2 * rr


def _advance(
    y: np.ndarray, r: np.ndarray, p: np.ndarray, Ap: np.ndarray, alpha: float, radius: float
) -> tuple[np.ndarray, bool]:
    """(y + α p, False) with r -= α A p in place, or y on the ball's boundary and True."""
    y_next = y + alpha * p
    if float(y_next @ y_next) > radius * radius:
        return _to_boundary(y, p, radius), True
    r -= alpha * Ap
    return y_next, False


def _to_boundary(y: np.ndarray, p: np.ndarray, radius: float) -> np.ndarray:
    """The point y + τ p, τ ≥ 0, on the sphere |·| = radius: Steihaug's stop."""
    pp, yp, yy = float(p @ p), float(y @ p), float(y @ y)
    tau = (-yp + math.sqrt(max(yp * yp + pp * (radius * radius - yy), 0.0))) / pp
    return y + tau * p


def cgls_shifted(
    A: np.ndarray,
    b: np.ndarray,
    krylov: Krylov,
    sweeps: int,
    floor: float,
    radius: float,
    shift: float,
    rest: float = 0.0,
) -> tuple[np.ndarray, int]:
    """``cgls(A, b, sweeps, floor, radius, shift, rest)`` from an unshifted solve's Krylov space.

    No product with A: the shifted system's CG iterates lie in the same Krylov space, so they
    follow from the unshifted one's by multi-shift CG (Jegerlehner 1996, hep-lat/9612014: its normal
    residuals are ζ_k s_k, its step lengths and directions scalar recurrences of the
    unshifted ones), and A p from the kept A p_k. The same stops, in exact arithmetic the
    same iterates. Where the shifted solve needs a sweep beyond the space kept (the unshifted
    one stopped at its floor or radius first), the direct shifted solve runs instead.
    """
    K = krylov
    y = np.zeros(A.shape[1])
    r = b.copy()
    gamma0 = K.gamma[0]
    atol2 = _atol2(K.norm2, A.shape[1], shift)
    # ζ_{j-1}, ζ_j, α_{j-1}, β_{j-1} (ζ_{-1} = ζ_0 = 1, α_{-1} = 1, β_{-1} = 0).
    z_prev = z = a_prev = 1.0
    b_prev = 0.0
    p = Ap = y
    done = 0
    while done < sweeps:
        j = done
        if j >= len(K.gamma):
            return cgls(A, b, sweeps, floor, radius, shift, rest)
        gamma = z * z * K.gamma[j]
        if _stop(gamma, gamma0, float(r @ r) + rest, floor, atol2, shift, y):
            break
        if j >= len(K.alpha):
            return cgls(A, b, sweeps, floor, radius, shift, rest)
        a = K.alpha[j]
        if j == 0:
            p, Ap = K.s[0].copy(), K.Ap[0].copy()
        else:
            b_prev = K.gamma[j] / K.gamma[j - 1]
            bs = (z / z_prev) ** 2 * b_prev
            p = z * K.s[j] + bs * p
            Ap = z * (K.Ap[j] - b_prev * K.Ap[j - 1]) + bs * Ap  # A s_j = A p_j - β A p_{j-1}
        den = a * b_prev * (z_prev - z) + z_prev * a_prev * (1.0 + shift * a)
        if not (den != 0.0 and math.isfinite(den)):
            break
        z_next = z * z_prev * a_prev / den
        alpha = a * z_next / z
        done += 1
        y, boundary = _advance(y, r, p, Ap, alpha, radius)
        if boundary:
            break
        z_prev, z, a_prev = z, z_next, a
    return y, done


__all__ = ["CGLS_ATOL", "CGLS_RTOL", "Krylov", "cgls", "cgls_shifted"]
