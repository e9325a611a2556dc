"""The sensor boundary: the real arm is reachable only through ``measure(q)``.

A :class:`Plant` is anything with ``nq`` and ``measure(q) -> pose12``: a real arm with a tracker,
or :class:`ModelPlant`, which measures with a model (the paper's exact arm or any URDF). Solvers
and the tracking driver receive a Plant and the *nominal* :class:`~fpik_pin.robot.Robot`;
nothing else of the real arm, so the exact model cannot leak into a solver by accident.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import ConfigurationError, MeasurementError, ParameterError
from fpik_pin.pose import pose12, small_rotation
from fpik_pin.robot import KinematicsBuffers, Robot


@runtime_checkable
class Plant(Protocol):
    """The real arm as a sensor.

    Attributes:
        nq: Number of joint coordinates the plant accepts.
    """

    nq: int

    def measure(self, q: np.ndarray) -> np.ndarray:
        """Moves to (or is at) joint position q and returns the measured pose12.

        Args:
            q: Joint coordinates [rad or m], shape (nq,).

        Returns:
            The measured pose of the end effector, pose12 order, shape (12,).

        Raises:
            MeasurementError: The measurement was lost (the driver counts it and goes on).
        """
        ...


def with_noise(
    x: np.ndarray, rng: np.random.Generator, std_position: float, std_rotation: float
) -> np.ndarray:
    """A pose12 as a noisy sensor reads it: R exp([w]x), w ~ N(0, σ_r² I); p + N(0, σ_p² I).

    Args:
        x: The true pose12.
        rng: The noise's generator.
        std_position: σ_p [m], ≥ 0 (0: none drawn).
        std_rotation: σ_r [rad], ≥ 0 (0: none drawn); the rotation stays orthonormal.
    """
    rotation, position = x[:9].reshape(3, 3), x[9:]
    if std_rotation > 0:
        rotation = rotation @ small_rotation(rng, std_rotation)
    if std_position > 0:
        position = position + rng.normal(0.0, std_position, 3)
    return pose12(rotation, position)


class NoiseDraws:
    """Sensor noise drawn ahead for a run that applies it itself (the compiled lane).

    The same normals, in the same order, as that many calls of :func:`with_noise` with the
    same generator: numpy's Generator gives the same normals drawn in one block as one
    reading at a time (tested).

    Attributes:
        values: Shape (measurements, 6), C order: row m is the rotation vector w [rad] of
            reading m (R · exp([w]x)) and its position offset [m]; zeros for a level that
            is 0 (nothing is drawn for it).
    """

    def __init__(
        self, rng: np.random.Generator, measurements: int, std_rotation: float,
        std_position: float,
    ):  # fmt: skip
        self._rng = rng
        self._width = 3 * (std_rotation > 0) + 3 * (std_position > 0)
        state = rng.bit_generator.state
        z = rng.standard_normal((measurements, self._width))
        rng.bit_generator.state = state  # commit() advances it by what was used
        self.values = np.zeros((measurements, 6))
        if std_rotation > 0:
            self.values[:, :3] = std_rotation * z[:, :3]
        if std_position > 0:
            self.values[:, 3:] = std_position * z[:, self._width - 3 :]
        self._committed = False

    def commit(self, used: int) -> None:
        """Advances the generator past the first ``used`` readings' draws (once)."""
        if self._committed:
            raise ParameterError("these noise draws were already committed")
        if not 0 <= used <= len(self.values):
            raise ParameterError(f"used must be in [0, {len(self.values)}], got {used}")
        self._committed = True
        self._rng.standard_normal((used, self._width))


#: The largest position noise std [m] of a model plant: beyond, no position sensor.
MAX_NOISE_POSITION = 1e3
#: The largest rotation noise std [rad]: beyond π a reading's rotation is as good as random
#: (and draws of, say, 1e200 rad give NaN rotations).
MAX_NOISE_ROTATION = math.pi


class ModelPlant:
    """A plant that measures with a model, optionally with Gaussian sensor noise.

    Args:
        robot: The model of the real arm (e.g. ``paper_arm("exact")``).
        noise_std_position: Standard deviation of the position noise [m], in [0, 1000].
        noise_std_rotation: Standard deviation of the rotation noise [rad], in [0, π]: the
            measured rotation is R · exp([w]x), w ~ N(0, σ² I), so it stays orthonormal.
        rng: Random generator for the noise (required when there is noise).
    """

    def __init__(
        self,
        robot: Robot,
        noise_std_position: float = 0.0,
        noise_std_rotation: float = 0.0,
        rng: np.random.Generator | None = None,
    ):
        if not isinstance(robot, Robot):
            raise ParameterError(f"robot must be a fpik_pin Robot, got {type(robot).__name__}")
        checks.real("noise_std_position", noise_std_position, least=0.0, most=MAX_NOISE_POSITION)
        checks.real("noise_std_rotation", noise_std_rotation, least=0.0, most=MAX_NOISE_ROTATION)
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise ParameterError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if (noise_std_position > 0 or noise_std_rotation > 0) and rng is None:
            rng = np.random.default_rng(0)
        self.robot = robot
        self.nq = robot.nq
        self.noise_std_position = float(noise_std_position)
        self.noise_std_rotation = float(noise_std_rotation)
        self._rng = rng
        self.calls = 0

    def kinematics_buffers(self) -> KinematicsBuffers | None:
        """The compiled lane's way past :meth:`measure`, when it measures the same.

        For a ModelPlant (not a subclass overriding :meth:`measure`): fresh
        :class:`~fpik_pin.robot.KinematicsBuffers` of the plant's robot (their own Pinocchio
        data and configuration, never shared with the nominal robot or with another run).
        After their ``forward`` of Pinocchio's configuration of q (q itself, or with
        continuous joints their ``q`` filled through their ``q_map``), the parent joint's
        placement composed with the frame's offset is the pose :meth:`measure` returns, to
        rounding, before its noise: a
        :attr:`noisy` plant's caller adds the draws of :meth:`draw_noise` as
        :func:`with_noise` does. The caller adds its measurements to :attr:`calls`. None when
        the shortcut does not apply.
        """
        if type(self).measure is not ModelPlant.measure:
            return None
        return self.robot.kinematics_buffers()

    @property
    def noisy(self) -> bool:
        """Whether :meth:`measure` adds noise (a noise level is > 0)."""
        return not self._noise_free

    def draw_noise(self, measurements: int) -> NoiseDraws | None:
        """The noise of the next ``measurements`` readings, drawn ahead (None: noise-free).

        Row m holds what :meth:`measure` would draw for its m-th reading from now, in its
        order (the rotation vector, then the position offset). The generator is left as it
        was: :meth:`NoiseDraws.commit` then advances it past the readings actually taken, so
        later readings continue the stream as if :meth:`measure` had made them (a run that
        raises before committing leaves it where it was).

        Args:
            measurements: How many readings to draw for (an upper bound), ≥ 0.
        """
        if self._noise_free:
            return None
        measurements = checks.whole("measurements", measurements)
        return NoiseDraws(self._generator(), measurements, self.noise_std_rotation,
                          self.noise_std_position)  # fmt: skip

    def _generator(self) -> np.random.Generator:
        """The noise's generator; a plant built noise-free without one has none to read.

        Raises:
            ParameterError: Noise switched on after a noise-free construction without ``rng``
                (a generator made here would restart in every copy of the plant: a batch's
                chunks would all draw the same noise).
        """
        if self._rng is None:
            raise ParameterError(
                f"this ModelPlant's noise (noise_std_position={self.noise_std_position:g}, "
                f"noise_std_rotation={self.noise_std_rotation:g}) was set after it was built "
                "noise-free without a generator: build it with rng=numpy.random.default_rng(seed)"
            )
        return self._rng

    @property
    def _noise_free(self) -> bool:
        return self.noise_std_position == 0.0 and self.noise_std_rotation == 0.0

    def true_pose(self, q: np.ndarray) -> np.ndarray:
        """The model's pose12 at q without sensor noise: what the arm really did."""
        return self.robot.pose12(q)

    def measure(self, q: np.ndarray) -> np.ndarray:
        """The model's pose12 at q, plus noise; see :meth:`Plant.measure`."""
        try:
            x = self.robot.pose12(q)
        except ConfigurationError as exc:
            raise MeasurementError(f"plant cannot measure at this q: {exc}") from exc
        self.calls += 1
        if self._noise_free:
            return x
        return with_noise(x, self._generator(), self.noise_std_position, self.noise_std_rotation)

    def params(self) -> dict[str, object]:
        """The plant's description for result metadata."""
        return {
            "type": type(self).__name__,
            "robot": self.robot.source,
            "frame": self.robot.frame,
            "noise_std_position": self.noise_std_position,
            "noise_std_rotation": self.noise_std_rotation,
        }


__all__ = ["MeasurementError", "ModelPlant", "NoiseDraws", "Plant", "with_noise"]
