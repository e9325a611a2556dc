"""From measured poses to a guarded online loop: calibrate, then track with the corrected model.

The way to a real arm, simulated end to end (the "real" arm is a perturbed twin of ur5, its
sensor has --noise of noise):

1. measure the arm at excitation poses drawn within its joint limits;
2. ``fp.calibrate``: the corrected model, checked on held-out poses;
3. an online loop (``fp.Tracker``) on the corrected model, with the guards a real arm wants:
   a bound on each command's joint change, a stop when the sensor stops delivering, and a
   watchdog on the readings against the corrected model's prediction, set from the
   calibration's own hold-out residual;
4. halfway through, the sensor's frame starts to drift (--drift [m] per reading: a camera
   mount creeping). The loop follows its sensor, so the measured tracking error stays small
   while the arm walks off its path; the watchdog stops it.

    python examples/calibrate_then_track.py --poses 50 --drift 5e-5
"""

from __future__ import annotations

import argparse

import numpy as np

import fpik_pin as fp
from fpik_pin.perturb import perturbed_twin
from fpik_pin.trajectories import home_configuration, load

#: The watchdog's bound, as a multiple of the calibration's worst hold-out residual.
RESIDUAL_MARGIN = 3.0


class DriftingSensor:
    """The twin's sensor, whose frame slides along x by ``rate`` [m] a reading after ``at``."""

    def __init__(self, plant: fp.ModelPlant, rate: float, at: int):
        self.plant, self.rate, self.at, self.readings = plant, rate, at, 0
        self.nq = plant.nq

    def measure(self, q: np.ndarray) -> np.ndarray:
        """The twin's noisy pose12 at q, its position moved by the drift so far [m]."""
        self.readings += 1
        f = self.plant.measure(q)
        f[9] += self.rate * max(0, self.readings - self.at)
        return f


def main() -> None:
    """Calibrates the twin from its measured poses, then runs the guarded loop and reports."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="ur5")
    p.add_argument("--poses", type=int, default=50, help="excitation poses measured")
    p.add_argument("--noise", type=float, default=1e-4, help="sensor noise std [m and rad]")
    p.add_argument("--ticks", type=int, default=400, help="loop steps along a 5 cm circle")
    p.add_argument("--drift", type=float, default=5e-5, help="the sensor's drift [m per "
                   "reading] from halfway on (0: none)")  # fmt: skip
    args = p.parse_args()

    nominal = fp.load_robot(args.robot)
    twin, _ = perturbed_twin(nominal, np.random.default_rng(0))
    plant = fp.ModelPlant(twin, args.noise, args.noise, np.random.default_rng(1))

    q = fp.excitation_poses(nominal, args.poses, rng=np.random.default_rng(2))
    measured = np.array([plant.measure(qi) for qi in q])
    result = fp.calibrate(nominal, q, measured, sigma_position=args.noise,
                          sigma_rotation=args.noise, holdout=0.2)  # fmt: skip
    model = result.robot()
    held_out = result.holdout_after.summary()
    probe = np.random.default_rng(3).uniform(nominal.lower, nominal.upper, (500, nominal.nq))
    before, after = (
        np.array([np.linalg.norm(twin.pose12(x)[9:] - m.pose12(x)[9:]) for x in probe])
        for m in (nominal, model)
    )
    print(f"calibration from {args.poses} poses: hold-out position RMS "
          f"{held_out['position_rms']:.3g} m, max {held_out['position_max']:.3g} m")  # fmt: skip
    print(f"model error at 500 random q: nominal {np.sqrt(np.mean(before**2)):.3g} m RMS, "
          f"calibrated {np.sqrt(np.mean(after**2)):.3g} m RMS")  # fmt: skip

    bound = RESIDUAL_MARGIN * held_out["position_max"]
    q0 = home_configuration(model)
    targets = load("circle:0.05:yz", model, q0, 1.0, 1.0 / max(args.ticks - 1, 1)).poses
    sensor = DriftingSensor(plant, args.drift, args.ticks // 2)
    tracker = fp.Tracker(model, fp.DampedLeastSquaresSolver(), max_step=0.05, max_lost=5,
                         max_model_residual=bound)  # fmt: skip
    tracker.reset(q0, sensor.measure(q0))
    measured_error, true_error = [], []
    try:
        for target in targets:
            command = tracker.step(target)
            reading = sensor.measure(command)
            measured_error.append(np.linalg.norm(reading[9:] - target[9:]))
            true_error.append(np.linalg.norm(plant.true_pose(command)[9:] - target[9:]))
            tracker.observe(reading)
        print(f"loop: {args.ticks} steps, no guard fired; measured tracking error max "
              f"{max(measured_error):.3g} m, true {max(true_error):.3g} m")  # fmt: skip
    except fp.TrackingError as exc:
        print(f"loop stopped at reading {sensor.readings} (the drift began after reading "
              f"{sensor.at}): {exc.kind} residual {exc.error:.3g} m > bound {bound:.3g} m; "
              f"measured tracking error max {max(measured_error):.3g} m, the arm's true "
              f"error then {true_error[-1]:.3g} m")  # fmt: skip


if __name__ == "__main__":
    main()
