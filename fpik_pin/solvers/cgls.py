"""CGLS: least squares by products with the matrix and its transpose only (no inverse).

One algorithm for every CGLS step in the package: the secant solver's steps and null
directions, and the Krylov FPI's steps. :func:`cgls` is the readable reference;
:mod:`fpik_pin.kernels.cgls` is its compiled twin.
"""

from __future__ import annotations

import math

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


def cgls(
    A: np.ndarray,
    b: np.ndarray,
    sweeps: int,
    floor: float = 0.0,
    radius: float = math.inf,
    shift: float = 0.0,
    rest: float = 0.0,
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

    Returns:
        (y, the sweeps run).
    """
    y = np.zeros(A.shape[1])
    r = b.copy()
    s = A.T @ r
    p = s.copy()
    gamma = gamma0 = float(s @ s)
    # |Ā|_F² CGLS_ATOL² for Ā = [A; λ I]: with |r̄|² it bounds what rounding leaves of gamma.
    atol2 = CGLS_ATOL * CGLS_ATOL * (float(np.sum(A * A)) + A.shape[1] * shift)
    done = 0
    while done < sweeps:
        rr = float(r @ r) + rest
        if gamma <= CGLS_RTOL * gamma0 or gamma == 0.0 or rr <= floor:
            break
        if shift > 0.0:
            rr += shift * float(y @ y)  # |r̄|² of the shifted system
        if gamma <= atol2 * rr:
            break
        Ap = A @ p
        denom = float(Ap @ Ap)
        if shift > 0.0:
            denom += shift * float(p @ p)
        if denom == 0.0:
            break
        alpha = gamma / denom
        y_next = y + alpha * p
        done += 1
        if float(y_next @ y_next) > radius * radius:
            # The τ ≥ 0 with |y + τ p| = radius (a scalar quadratic).
            pp, yp, yy = float(p @ p), float(y @ p), float(y @ y)
            tau = (-yp + math.sqrt(max(yp * yp + pp * (radius * radius - yy), 0.0))) / pp
            y += tau * p
            break
        y = y_next
        r -= alpha * Ap
        s = A.T @ r
        if shift > 0.0:
            s -= shift * y
        gamma_new = float(s @ s)
        p = s + (gamma_new / gamma) * p
        gamma = gamma_new
    return y, done


__all__ = ["CGLS_ATOL", "CGLS_RTOL", "cgls"]
