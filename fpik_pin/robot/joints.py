"""The chain's joints as q sees them: :class:`JointSpace`, the part of a Robot that knows q.

q has one entry per degree of freedom (``nq == nv``): a URDF ``continuous`` joint is one
unbounded angle [rad] here, although Pinocchio stores it as (cos, sin). This module reads the
chain model's joints once (names, types, limits; a revolute or prismatic joint without a URDF
range gets none), checks joint vectors, draws configurations within the limits, and writes q
in Pinocchio's own layout, which every kinematics call of :mod:`fpik_pin.robot.model` takes.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from fpik_pin import checks
from fpik_pin.chain import CONTINUOUS, REVOLUTE
from fpik_pin.exceptions import ConfigurationError
from fpik_pin.robot.buffers import configuration_map

# Sampling range [rad] for joints without finite limits.
_UNBOUNDED_SAMPLE = math.pi


class JointSpace:
    """The joints of a chain model: their table, q's checks and sampling, Pinocchio's q.

    A base of :class:`~fpik_pin.robot.Robot`, which holds the Pinocchio model in ``_model``
    and its ``name`` and calls :meth:`_setup_joints` once the model is set.
    """

    _model: pin.Model
    name: str

    def _setup_joints(self) -> None:
        model = self._model
        names, kinds, lower, upper, rangeless = [], [], [], [], []
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            short = joint.shortname()
            iq = joint.idx_q
            names.append(model.names[jid])
            if short in CONTINUOUS:
                kinds.append("continuous")
                lower.append(-np.inf)
                upper.append(np.inf)
            else:
                kinds.append("revolute" if short in REVOLUTE else "prismatic")
                lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
                if not lo < hi:  # a <limit> without lower/upper reads as [0, 0]: no range
                    rangeless.append(model.names[jid])
                    lo, hi = -np.inf, np.inf
                lower.append(lo)
                upper.append(hi)
        self.joint_names: list[str] = names
        self.joint_types: list[str] = kinds
        self.lower = np.array(lower)
        self.upper = np.array(upper)
        self.rangeless_joints: list[str] = rangeless
        # Where each joint's coordinate sits in Pinocchio's q: the kernels' map, read here too.
        where = configuration_map(model)
        self._cont_v = np.flatnonzero(where < 0)
        self._cont_q = -1 - where[self._cont_v]
        self._plain_v = np.flatnonzero(where >= 0)
        self._plain_q = where[self._plain_v]
        self._has_continuous = bool(self._cont_v.size)
        self._qpin = pin.neutral(model)

    @property
    def nq(self) -> int:
        """Number of joint coordinates (== degrees of freedom)."""
        return self._model.nv

    @property
    def has_continuous(self) -> bool:
        """Whether a joint is ``continuous``: then Pinocchio's q (cos, sin) differs from q."""
        return self._has_continuous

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
            arr = np.asarray(q)
            if arr.dtype.kind not in "fiu":  # strings, bools, objects are not joint values
                raise TypeError(arr.dtype)
            arr = arr.astype(float, copy=False)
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

    def outside_limits(self, q: np.ndarray) -> str | None:
        """Where q leaves the URDF limits, in words; None when it does not.

        The first joint outside them, with its value, limits and unit (and a hint when a
        revolute value beyond a turn would be within them read as degrees), then how many
        joints are; joints without a range never are.

        Args:
            q: Joint coordinates [rad or m], shape (nq,), checked.
        """
        q = self.check_q(q)
        outside = np.flatnonzero((q < self.lower) | (q > self.upper))
        if not outside.size:
            return None
        j = int(outside[0])
        unit = "m" if self.joint_types[j] == "prismatic" else "rad"
        degrees = (
            f" (degrees? {q[j]:g} deg is {math.radians(q[j]):.4g} rad)"
            if unit == "rad"
            and abs(q[j]) > 2 * math.pi
            and self.lower[j] <= math.radians(q[j]) <= self.upper[j]
            else ""
        )
        return (
            f"{self.joint_names[j]} = {q[j]:g} {unit} is outside its limits "
            f"[{self.lower[j]:g}, {self.upper[j]:g}] {unit}{degrees}"
            + (f" ({outside.size} joints are)" if outside.size > 1 else "")
        )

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
        rng = checks.generator("rng", rng)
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

    def pinocchio_configuration(self, q: np.ndarray) -> np.ndarray:
        """``q`` in Pinocchio's own layout for :attr:`model` (cos/sin for continuous joints)."""
        return np.array(self._to_pin(self.check_q(q)), copy=True)


__all__ = ["JointSpace"]
