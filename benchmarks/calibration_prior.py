"""What calibrate(prior=...) does: model accuracy and parameter sizes with and without it.

    python benchmarks/calibration_prior.py [--prior M,RAD] [--seeds 5]

Twins as benchmarks/calibration.py (perturbed_twin seed 0, the paper's exact arm) plus so100;
random excitation poses, noise σ (m and rad), worst of the seeds. Prints a markdown table:
position RMS and max of the model error at 1000 random q [σ] and the largest |turn
parameter| [rad], plain fit against the fit with the prior. Every number is measured here.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse

import numpy as np

import fpik_pin as fp
from fpik_pin.experiments import calibration_runs as runs
from fpik_pin.perturb import perturbed_twin

ARMS = ("paper", "panda", "ur5", "so100")
CASES = [(20, "position"), (50, "position"), (20, "pose"), (50, "pose")]
SIGMAS = (1e-4, 1e-3)


def _models(name: str) -> tuple[fp.Robot, fp.Robot]:
    if name == "paper":
        return fp.paper_arm("nominal"), fp.paper_arm("exact")
    nominal = fp.load_robot(name)
    return nominal, perturbed_twin(nominal, np.random.default_rng(0))[0]


def _worst(nominal, exact, q_test, n, measure, sigma, seeds, prior):
    rms, top, turn = 0.0, 0.0, 0.0
    for seed in range(seeds):
        row = runs.simulated_calibration(
            nominal, exact, n=n, sigma=sigma, seed=seed, measure=measure, test_q=q_test, prior=prior
        )
        rms = max(rms, row["position_rms_sigma"])
        top = max(top, row["position_max_sigma"])
        turn = max(turn, *(abs(p.value) for p in row["result"].parameters if p.unit == "rad"))
    return rms, top, turn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prior", default="0.05,0.1", help="M,RAD (default 0.05,0.1)")
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    prior = tuple(float(v) for v in args.prior.split(","))
    print(f"prior {prior[0]:g} m, {prior[1]:g} rad; worst of {args.seeds} seeds\n")
    print("| arm | data | N | σ | RMS / σ plain → prior | max / σ plain → prior | "
          "largest turn [rad] plain → prior |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for name in ARMS:
        nominal, exact = _models(name)
        q_test = runs.test_configurations(nominal)
        for n, measure in CASES:
            for sigma in SIGMAS:
                a = _worst(nominal, exact, q_test, n, measure, sigma, args.seeds, None)
                b = _worst(nominal, exact, q_test, n, measure, sigma, args.seeds, prior)
                print(
                    f"| {name} | {measure} | {n} | {sigma:g} | {a[0]:.2f} → {b[0]:.2f} | "
                    f"{a[1]:.2f} → {b[1]:.2f} | {a[2]:.3f} → {b[2]:.3f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
