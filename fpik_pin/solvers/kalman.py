"""The secant solver's error model: a Kalman filter of three rows and their gradient.

The readable reference of :mod:`fpik_pin.kernels.kalman` (its compiled twin): the rows of the
model error e(q) = f(q) ⊖ f̆(q) (3 position or 3 rotation rows) and their gradient G ≈ ∂e/∂q,
predicted along each joint step and updated with each measured error, by rank-1 products and
one scalar division (the Sherman-Morrison form of RLS; Joseph form for the covariance).
:class:`fpik_pin.solvers.secant.SecantSolver` holds one per block.
"""

from __future__ import annotations

import math

import numpy as np


class ErrorFilter:
    """Kalman filter of three rows of the model error e(q) = f(q) ⊖ f̆(q) and its gradient G.

    State per row: [e(q_k), G row] (1 + n); the rows share one covariance (same regressor,
    same noise). Prediction along a joint step Δq: e ← e + G Δq (G random-walks with the
    distance travelled); update with the measured error z = e + noise.
    """

    #: What a step changes (:mod:`fpik_pin.solvers.run_state`).
    run_state = ("theta", "P", "started")

    def __init__(self, n: int, prior: float, noise: float, drift: float):
        """prior: std of G's entries; noise: of a reading; drift: G's change per rad."""
        self.theta = np.zeros((3, n + 1))  # [:, 0] = e, [:, 1:] = G
        self.P = np.zeros((n + 1, n + 1))
        self.P[1:, 1:] = np.eye(n) * prior**2
        self.prior, self.noise, self.drift = prior, noise, drift
        self.started = False

    @property
    def error(self) -> np.ndarray:
        """The estimated error e(q_k) (3,)."""
        return self.theta[:, 0]

    @property
    def G(self) -> np.ndarray:
        """The estimated gradient G (3×n)."""
        return self.theta[:, 1:]

    def predict(self, dq: np.ndarray) -> None:
        """Moves the state along a joint step dq."""
        dist = math.sqrt(float(dq @ dq))
        if dist == 0.0:
            return
        self.theta[:, 0] += self.theta[:, 1:] @ dq
        # F = [[1, dqᵀ], [0, I]]: P ← F P Fᵀ, by rank-1 corrections.
        P = self.P
        Pd = P[:, 1:] @ dq
        P[0, :] += Pd
        P[:, 0] += Pd
        P[0, 0] += float(dq @ Pd[1:])
        # Process noise: the linear model's error over the step, G's drift with distance.
        curvature = 0.5 * self.drift * dist * dist
        P[0, 0] += curvature**2
        grow = (self.drift * dist) ** 2
        diag = np.diagonal(P)[1:]
        P[1:, 1:] += np.diag(np.minimum(grow, np.maximum(self.prior**2 - diag, 0.0)))

    def update(self, z: np.ndarray) -> float:
        """One measured error; returns the gain on the error estimate in [0, 1]."""
        R = self.noise**2
        if not self.started:
            self.theta[:, 0] = z
            self.P[0, :] = 0.0
            self.P[:, 0] = 0.0
            self.P[0, 0] = R
            self.started = True
            return 1.0
        s = self.P[0, 0] + R
        if not (s > 0.0 and math.isfinite(s)):
            return 0.0
        k = self.P[:, 0] / s
        self.theta += np.outer(z - self.theta[:, 0], k)
        # Joseph form (H = e_0) keeps P symmetric positive semi-definite in floating point:
        # (I - k e_0ᵀ) P (I - k e_0ᵀ)ᵀ + R k kᵀ, each product written out (rank-1, O(n²)).
        AP = self.P - np.outer(k, self.P[0])
        P = AP - np.outer(AP[:, 0], k) + R * np.outer(k, k)
        self.P = 0.5 * (P + P.T)
        return float(k[0])

    def variance(self, v: np.ndarray) -> float:
        """Variance of G v [(units of G · |v|)²]."""
        return float(v @ self.P[1:, 1:] @ v)

    def uncertainty(self, v: np.ndarray) -> float:
        """Std of G v [units of G · |v|]."""
        return math.sqrt(max(self.variance(v), 0.0))


__all__ = ["ErrorFilter"]
