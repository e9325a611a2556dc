"""The online loop: a controller that sends q and reads its sensor at a fixed rate.

`fp.Tracker` carries the solver's state between readings; the loop is yours:

    tracker.reset(q0, sensor.read())            # where the arm is, and what the sensor says
    every tick:
        q_cmd = tracker.step(target)            # the next command, within the joint limits
        arm.send(q_cmd)
        tracker.observe(sensor.read())          # the pose reached (None when lost)

Here the arm and its sensor are simulated (an "exact" twin of ur5 seen with 0.1 mm of noise),
the targets are a 5 cm circle, and the loop runs at --rate Hz. At the end it prints the
achieved rate, the time per step (Tracker.step + observe, without the sensor) and the errors.

    python examples/online_loop.py --rate 250 --seconds 2
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import fpik_pin as fp
from fpik_pin.perturb import perturbed_twin
from fpik_pin.trajectories import home_configuration, load


def main() -> None:
    """Runs the loop at the requested rate and prints its timing and errors."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="ur5")
    p.add_argument("--rate", type=float, default=250.0, help="control rate [Hz]")
    p.add_argument("--seconds", type=float, default=2.0, help="how long the loop runs [s]")
    p.add_argument("--noise", type=float, default=1e-4, help="sensor position noise std [m]")
    args = p.parse_args()

    nominal = fp.load_robot(args.robot)
    twin, _ = perturbed_twin(nominal, np.random.default_rng(0))
    sensor = fp.ModelPlant(twin, noise_std_position=args.noise, rng=np.random.default_rng(1))
    q0 = home_configuration(nominal)
    ticks = int(args.rate * args.seconds)
    targets = load("circle:0.05:yz", nominal, q0, 1.0, 1.0 / max(ticks - 1, 1)).poses[:ticks]

    tracker = fp.Tracker(nominal, fp.DampedLeastSquaresSolver())  # clamps to the URDF limits
    q = q0.copy()
    tracker.reset(q, sensor.measure(q))
    period = 1.0 / args.rate
    step_times, errors = [], []
    start = next_tick = time.perf_counter()
    for k in range(ticks):
        t0 = time.perf_counter()
        q = tracker.step(targets[k])  # the command
        reading = sensor.measure(q)  # on a real arm: send q, then read the sensor
        tracker.observe(reading)
        step_times.append(time.perf_counter() - t0)
        errors.append(np.linalg.norm(sensor.true_pose(q)[9:] - targets[k][9:]))
        next_tick += period
        pause = next_tick - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
    elapsed = time.perf_counter() - start
    step_ms = 1e3 * np.array(step_times)
    settled = np.array(errors[ticks // 10 :])
    print(f"{ticks} steps in {elapsed:.3f} s: achieved rate {ticks / elapsed:.1f} Hz "
          f"(asked {args.rate:g} Hz)")  # fmt: skip
    print(f"time per step: median {np.median(step_ms):.3f} ms, 95th percentile "
          f"{np.percentile(step_ms, 95):.3f} ms, max {step_ms[1:].max():.3f} ms (the first, "
          f"with compilation: {step_ms[0]:.0f} ms)")  # fmt: skip
    print(f"true position error after the first 10 %: rms {np.sqrt(np.mean(settled**2)):.3g} m, "
          f"max {settled.max():.3g} m; {tracker.dropped} readings lost")  # fmt: skip


if __name__ == "__main__":
    main()
