r"""A sensor plug-in: a simulated motion-capture system, as `fpik track --plant` loads it.

A real plug-in talks to its hardware in ``measure(q)``: send q to the arm, wait until it
settles, read the tracker. This one simulates the whole chain so the example runs anywhere: an
"exact" twin of the arm (the real arm), seen by a motion-capture system whose frame is not the
robot's base, tracking a marker that is not the tool frame, with Gaussian noise and readings
lost now and then. Any class with ``nq`` and ``measure(q)`` will do; nothing else is required.

    fpik track --robot ur5 --plant examples/mocap_plant.py:MocapPlant \\
        --plant-args '{"robot": "ur5", "base": [1, 0.5, 0, 0, 0, 0.3826834, 0.9238795],
                       "marker": [0, 0.05, 0.03, 0, 0, 0, 1], "noise": 0.0005}' \\
        --base-frame 1,0.5,0,0,0,0.3826834,0.9238795 --marker 0,0.05,0.03,0,0,0,1 \\
        --trajectory circle:0.05:yz --out run/
"""

from __future__ import annotations

import numpy as np

import fpik_pin as fp
from fpik_pin.perturb import perturbed_twin
from fpik_pin.pose import from_quaternion, pose12, small_rotation


def _matrix(values) -> np.ndarray:
    x = from_quaternion(np.asarray(values[:3], float), np.asarray(values[3:], float), tol=1e-6)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = x[:9].reshape(3, 3), x[9:]
    return T


class MocapPlant:
    """A simulated motion-capture sensor on a perturbed twin of an arm.

    Args:
        robot: The arm (a name or URDF path, as ``--robot`` takes).
        perturb_seed: Seed of the twin's model error (``fpik perturb``'s defaults).
        base: The robot base's pose in the capture frame: x, y, z [m], qx, qy, qz, qw.
        marker: The marker's pose in the tool frame, same form.
        noise: Position noise std [m]; the rotation gets ``noise / 0.1`` [rad].
        drop: Probability that a reading is lost (alternately an exception and NaN).
        seed: Seed of the noise and the drops.
        position_only: Return only the marker's position (3 values), like a single marker.
    """

    def __init__(
        self,
        robot: str = "ur5",
        perturb_seed: int = 0,
        base=(0, 0, 0, 0, 0, 0, 1),
        marker=(0, 0, 0, 0, 0, 0, 1),
        noise: float = 0.0,
        drop: float = 0.0,
        seed: int = 0,
        position_only: bool = False,
    ):
        nominal = fp.load_robot(robot)
        self.arm, _ = perturbed_twin(nominal, np.random.default_rng(perturb_seed))
        self.nq = self.arm.nq
        self.T_sb, self.T_tm = _matrix(base), _matrix(marker)
        self.noise, self.drop = float(noise), float(drop)
        self.position_only = bool(position_only)
        self.rng = np.random.default_rng(seed)
        self.lost = 0

    def _marker_in_capture(self, q: np.ndarray) -> np.ndarray:
        x = self.arm.pose12(q)
        T_bt = np.eye(4)
        T_bt[:3, :3], T_bt[:3, 3] = x[:9].reshape(3, 3), x[9:]
        T = self.T_sb @ T_bt @ self.T_tm
        return pose12(T[:3, :3], T[:3, 3])

    def true_pose(self, q: np.ndarray) -> np.ndarray:
        """The marker's pose without noise (a simulation knows it)."""
        x = self._marker_in_capture(q)
        return x[9:] if self.position_only else x

    def measure(self, q: np.ndarray) -> np.ndarray:
        """The marker's pose (or position) in the capture frame, noisy; sometimes lost."""
        if self.drop and self.rng.random() < self.drop:
            self.lost += 1
            if self.lost % 2:
                raise fp.MeasurementError("marker occluded")
            return np.full(3 if self.position_only else 12, np.nan)
        x = self._marker_in_capture(q)
        R, p = x[:9].reshape(3, 3), x[9:]
        if self.noise:
            R = R @ small_rotation(self.rng, self.noise / 0.1)
            p = p + self.rng.normal(0.0, self.noise, 3)
        return p if self.position_only else pose12(R, p)


def main() -> None:
    """The same from Python: the registration as arguments of RegisteredPlant."""
    from fpik_pin.metrics import summary
    from fpik_pin.sensors import RegisteredPlant, Registration
    from fpik_pin.trajectories import home_configuration, load

    base, marker = [1, 0.5, 0, 0, 0, 0.3826834, 0.9238795], [0, 0.05, 0.03, 0, 0, 0, 1]
    nominal = fp.load_robot("ur5")
    mocap = MocapPlant("ur5", base=base, marker=marker, noise=5e-4, drop=0.05)
    plant = RegisteredPlant(mocap, Registration(base=base, marker=marker))
    q0 = home_configuration(nominal)
    traj = load("circle:0.05:yz", nominal, q0, duration=0.2, resolution=1e-3)
    result = fp.track(nominal, plant, traj.poses, q0, fp.DampedLeastSquaresSolver(), s=traj.s)
    m = summary(result)
    print(f"{result.status}: {result.measurements} readings, {result.dropped} lost")
    print(f"measured position error rms {m['position_rms']:.3g} m (noise included); "
          f"true {m['true_position_rms']:.3g} m (sensor noise std 5e-4 m)")  # fmt: skip


if __name__ == "__main__":
    main()
