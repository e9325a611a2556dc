"""Runs the noise study of docs/reliability.md and writes docs/reliability_noise.png.

Usage: python scripts/reliability_study.py [--out docs/reliability_noise.png] [--quick]

Prints the table of settled errors (true position error, its ratio to σ, orientation error)
for the noise levels and solvers of :func:`fpik_pin.experiments.reliability.noise_study`, for
noise on both position and rotation and for position noise alone.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from fpik_pin.experiments.reliability import NoiseStudy, noise_figure, noise_study

ROOT = Path(__file__).resolve().parent.parent


def print_table(study: NoiseStudy, title: str) -> None:
    print(f"\n{title} (S1, first {study.points} points, {study.repeats} seeds per cell)")
    print("solver       no noise [m] " + " ".join(f"{s:>9.0e}" for s in study.levels))
    for i, name in enumerate(study.solvers):
        cells = " ".join(f"{v:9.2e}" for v in study.position_error[i])
        print(f"{name:12s} {study.baseline_position_error[i]:12.2e} {cells}")
    print("median true position error / σ:")
    for i, name in enumerate(study.solvers):
        print(f"{name:12s} {'':12s} " + " ".join(f"{v:9.3g}" for v in study.noise_gain[i]))
    print("median true orientation error [rad]:")
    for i, name in enumerate(study.solvers):
        cells = " ".join(f"{v:9.2e}" for v in study.orientation_error[i])
        print(f"{name:12s} {study.baseline_orientation_error[i]:12.2e} {cells}")
    if not study.finite.all():
        print("runs not clean (non-finite or stopped early):", np.argwhere(~study.finite).tolist())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "reliability_noise.png"))
    parser.add_argument("--quick", action="store_true", help="fewer points and seeds")
    args = parser.parse_args()
    kwargs = {"points": 60, "repeats": 1} if args.quick else {}
    t0 = time.perf_counter()
    both = noise_study(**kwargs)
    print_table(both, "noise on position [m] and rotation [rad]")
    position_only = noise_study(rotation_noise=False, **kwargs)
    print_table(position_only, "noise on position only [m]")
    noise_figure([both, position_only], args.out)
    print(f"\nwrote {args.out} in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
