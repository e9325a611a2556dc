"""Lost readings: what they cost each stateful solver (docs/real-arm.md, "A lost reading").

    python benchmarks/lost_readings.py [--seeds 8] [--points 200] [--fraction 0.3]

Part 1: the online loop of tests/test_online.py on the paper arm (20 grid points of a q1
motion, 3 steps each; readings 5, 17, 18 and 40 lost, each lost step taken again): the largest
joint distance [rad] between the accepted q of that run and of a run that lost none, per
solver. Part 2: S1 (the first ``--points`` grid points, the paper schedule, its joint limits
ignored) through ``fp.track`` with a sensor that loses each reading with probability
``--fraction`` (seeded): the RMS true position error over the last half of the grid points,
median and worst over the seeds, and the same run with none lost.
"""

from __future__ import annotations

import argparse

import numpy as np

import fpik_pin as fp
from fpik_pin.experiments.scenarios import Q_INI, scenario

SOLVERS = ("fpi", "secant", "broyden")
LOSE = (5, 17, 18, 40)


class LosingSensor:
    """A noise-free model of the exact arm that loses each reading with probability p.

    The first reading (at q0, which a run needs to start) is never lost.
    """

    def __init__(self, exact: fp.Robot, p: float, rng: np.random.Generator):
        self.robot, self.nq, self.p, self.rng = exact, exact.nq, p, rng
        self.started = False

    def measure(self, q: np.ndarray) -> np.ndarray | None:
        lost = self.started and self.rng.random() < self.p
        self.started = True
        return None if lost else self.robot.pose12(q)

    def true_pose(self, q: np.ndarray) -> np.ndarray:
        return self.robot.pose12(q)


def loop_distance(nominal: fp.Robot, exact: fp.Robot, name: str) -> float:
    """Part 1: the largest |q| difference [rad] of the accepted pairs, lost against none."""
    qs = np.tile(Q_INI, (20, 1))
    qs[:, 0] += 1e-3 * np.arange(20)
    targets = np.repeat([nominal.pose12(q) for q in qs], 3, axis=0)
    runs = []
    for lose in ((), LOSE):
        tracker = fp.Tracker(nominal, fp.make_solver(name), record=True)
        tracker.reset(Q_INI, exact.pose12(Q_INI))
        for i, target in enumerate(targets):
            if i in lose:
                tracker.step(target)
                tracker.observe(None)
            tracker.observe(exact.pose12(tracker.step(target)))
        runs.append(tracker.history[0])
    return float(np.max(np.abs(runs[0] - runs[1])))


def s1_error(nominal, exact, name: str, points: int, p: float, seed: int) -> float:
    """Part 2: the RMS true position error [m] over the last half of the grid points."""
    _, _, targets = scenario("S1").trajectory(nominal)
    plant = LosingSensor(exact, p, np.random.default_rng(seed))
    result = fp.track(
        nominal, plant, targets[:points], Q_INI, fp.make_solver(name), joint_limits="ignore"
    )
    tail = np.asarray(result.true_position_error)[points // 2 :]
    return float(np.sqrt(np.mean(tail * tail)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--points", type=int, default=200)
    parser.add_argument("--fraction", type=float, default=0.3)
    args = parser.parse_args(argv)
    nominal, exact = fp.load_robot("paper:nominal"), fp.load_robot("paper:exact")
    print("part 1: largest accepted-q distance from the run without lost readings [rad]")
    for name in SOLVERS:
        print(f"  {name:8s} {loop_distance(nominal, exact, name):.3g}")
    print(f"part 2: S1, {args.points} grid points, {args.fraction:.0%} lost, {args.seeds} seeds")
    for name in SOLVERS:
        lost = [
            s1_error(nominal, exact, name, args.points, args.fraction, seed)
            for seed in range(args.seeds)
        ]
        none = s1_error(nominal, exact, name, args.points, 0.0, 0)
        print(
            f"  {name:8s} median {np.median(lost):.3g} m, worst {max(lost):.3g} m, "
            f"none lost {none:.3g} m"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
