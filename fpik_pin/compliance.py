"""A plant with an error no kinematic model can express: joint compliance under gravity.

Each joint is a torsion (or linear) spring of stiffness k_i between the commanded position and
the link. Gravity loads it with the generalized gravity torque g(q) of the real arm (Pinocchio's,
from the URDF's inertias), so the joint settles where the spring holds it::

    q_real = q - K⁻¹ g(q_real)

solved by fixed-point iteration (it contracts while |K⁻¹ ∂g/∂q| < 1, i.e. for any realistic
stiffness). The deflection depends on q, unlike a joint offset or a placement error: a
calibrated kinematic model can fit it only on average; the adaptive solvers, which see only
``measure(q)``, correct it on top.
"""

from __future__ import annotations

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import ConfigurationError, MeasurementError, ParameterError
from fpik_pin.plant import with_noise
from fpik_pin.robot import Robot, generalized_gravity

#: Fixed-point iterations stop when the deflection changes by less than this [rad or m].
DEFLECTION_TOL = 1e-13
#: At most this many fixed-point iterations per measurement.
MAX_ITERATIONS = 50


class GravityCompliancePlant:
    """Measures the real arm's pose with its joints deflected by gravity.

    Args:
        robot: The real arm's model (with link masses: its URDF's ``<inertial>`` data).
        stiffness: Joint stiffness [N m/rad or N/m], one number or one per joint, > 0.
        noise_std_position: Position noise std [m], >= 0 (as :class:`~fpik_pin.ModelPlant`).
        noise_std_rotation: Rotation noise std [rad], >= 0.
        rng: Random generator for the noise (default: seed 0 when there is noise).

    Raises:
        ParameterError: Non-positive or non-finite stiffness, bad noise levels, or an arm
            without masses (no gravity load: nothing to deflect).
    """

    def __init__(
        self,
        robot: Robot,
        stiffness: float | np.ndarray,
        noise_std_position: float = 0.0,
        noise_std_rotation: float = 0.0,
        rng: np.random.Generator | None = None,
    ):
        checks.robot("robot", robot)
        k = checks.real_array("stiffness", stiffness)
        k = np.full(robot.nq, float(k)) if k.ndim == 0 else k
        if k.shape != (robot.nq,) or not (np.all(np.isfinite(k)) and np.all(k > 0)):
            raise ParameterError(
                f"stiffness must be finite and > 0 [N m/rad], one or {robot.nq} values; got "
                f"{np.asarray(stiffness).tolist()}"
            )
        for name, value in (
            ("noise_std_position", noise_std_position),
            ("noise_std_rotation", noise_std_rotation),
        ):
            checks.real(name, value, least=0)
        probe = generalized_gravity(robot, robot.middle_configuration())
        if not np.any(np.abs(probe) > 0):
            raise ParameterError(
                f"{robot.name} has no gravity load (no link masses in its URDF); joint "
                "compliance under gravity needs <inertial> data"
            )
        if (noise_std_position > 0 or noise_std_rotation > 0) and rng is None:
            rng = np.random.default_rng(0)
        self.robot = robot
        self.nq = robot.nq
        self.stiffness = k
        self.noise_std_position = float(noise_std_position)
        self.noise_std_rotation = float(noise_std_rotation)
        self._rng = rng
        self.calls = 0

    def deflection(self, q: np.ndarray) -> np.ndarray:
        """q_real - q [rad or m] at commanded q, shape (nq,)."""
        q = self.robot.check_q(q)
        d = np.zeros(self.nq)
        for _ in range(MAX_ITERATIONS):
            new = -generalized_gravity(self.robot, q + d) / self.stiffness
            done = np.max(np.abs(new - d)) <= DEFLECTION_TOL
            d = new
            if done:
                break
        return d

    def measure(self, q: np.ndarray) -> np.ndarray:
        """The pose12 of the deflected arm at commanded q, plus noise; see ``Plant.measure``."""
        try:
            x = self.robot.pose12(np.asarray(q, dtype=float) + self.deflection(q))
        except ConfigurationError as exc:
            raise MeasurementError(f"plant cannot measure at this q: {exc}") from exc
        self.calls += 1
        if self._rng is None:
            if self.noise_std_position > 0 or self.noise_std_rotation > 0:
                # Set after a noise-free construction: it was ignored without a word.
                raise ParameterError(
                    "this GravityCompliancePlant's noise was set after it was built noise-free "
                    "without a generator: build it with rng=numpy.random.default_rng(seed)"
                )
            return x
        return with_noise(x, self._rng, self.noise_std_position, self.noise_std_rotation)

    def params(self) -> dict[str, object]:
        """The plant's description for result metadata."""
        return {
            "type": type(self).__name__,
            "robot": self.robot.source,
            "frame": self.robot.frame,
            "stiffness": self.stiffness.tolist(),
            "noise_std_position": self.noise_std_position,
            "noise_std_rotation": self.noise_std_rotation,
        }


__all__ = ["GravityCompliancePlant"]
