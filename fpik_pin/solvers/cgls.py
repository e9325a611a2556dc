"""CGLS with a discrepancy stop, a trust radius and a shift: the secant solver's steps.

:func:`cgls` is the readable reference; :mod:`fpik_pin.kernels.cgls` is its compiled twin.
Products with the matrix and its transpose only: no factorization, no inverse.
"""

from __future__ import annotations

import math

import numpy as np

#: CGLS stops once |Aᵀ r|² falls below this fraction of its start.
CGLS_RTOL = 1e-28


def cgls(
    A: np.ndarray,
    b: np.ndarray,
    sweeps: int,
    floor: float = 0.0,
    radius: float = math.inf,
    shift: float = 0.0,
) -> np.ndarray:
    """``sweeps`` CGLS iterations for min |A y - b|² + ``shift`` |y|² from y = 0.

    Without the shift the minimum-norm direction. Stops early once |A y - b|² ≤ ``floor`` (the
    discrepancy principle: a residual within the noise is not chased, so weak directions of A
    are not resolved on noise alone), and where the iterate would leave the ball |y| ≤
    ``radius`` (Steihaug's trust-region rule: it stops on the boundary, so a near-singular
    model cannot command a huge step). The shift λ² is Levenberg-Marquardt's damping (CG on
    (AᵀA + λ² I) y = Aᵀ b); it keeps y in the row space of A as the undamped sweeps do.
    """
    y = np.zeros(A.shape[1])
    r = b.copy()
    s = A.T @ r
    p = s.copy()
    gamma = gamma0 = float(s @ s)
    for _ in range(sweeps):
        if gamma <= CGLS_RTOL * gamma0 or gamma == 0.0 or float(r @ r) <= floor:
            break
        Ap = A @ p
        denom = float(Ap @ Ap)
        if shift > 0.0:
            denom += shift * float(p @ p)
        if denom == 0.0:
            break
        alpha = gamma / denom
        y_next = y + alpha * p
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
    return y


__all__ = ["CGLS_RTOL", "cgls"]
