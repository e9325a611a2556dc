"""A Monte-Carlo sweep over model errors: one trajectory, many "exact" twins of one arm.

How well does a solver track when the real arm differs from its URDF by a few degrees and
millimetres? Draw --twins perturbed twins (the magnitudes of `fpik perturb`), track the same
path on each with the nominal model, and look at the spread of the errors. The runs go to a
process pool (fp.track_batch; any concurrent.futures executor works, e.g. a dask cluster).

    python examples/monte_carlo_twins.py --twins 16 --solver dls
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import fpik_pin as fp
from fpik_pin.batch import TrackTask
from fpik_pin.perturb import perturbed_twin
from fpik_pin.trajectories import home_configuration, load


def main() -> None:
    """Draws the twins, runs them on a process pool, prints the spread."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="panda")
    p.add_argument("--twins", type=int, default=8)
    p.add_argument("--solver", default="dls", choices=sorted(fp.SOLVERS))
    p.add_argument("--axis-deg", type=float, default=5.0, help="largest axis tilt [deg]")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()

    nominal = fp.load_robot(args.robot)
    q0 = home_configuration(nominal)
    traj = load("circle:0.05:yz", nominal, q0, duration=0.3, resolution=2e-3)
    tasks = []
    for seed in range(args.twins):
        twin, _ = perturbed_twin(nominal, np.random.default_rng(seed), axis_deg=args.axis_deg)
        plant = fp.ModelPlant(twin)
        solver = fp.make_solver(args.solver, plant=plant)
        tasks.append(TrackTask(nominal, plant, traj.poses, q0, solver, s=traj.s))
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        results = fp.track_batch(tasks, pool)
    worst = np.array([r.position_error[10:].max() for r in results])
    print(f"{args.twins} twins of {nominal.name} (axis tilt <= {args.axis_deg:g} deg), "
          f"{len(traj)} grid points, solver {args.solver}")  # fmt: skip
    print(f"max position error per twin [m]: median {np.median(worst):.3g}, "
          f"90th percentile {np.percentile(worst, 90):.3g}, worst {worst.max():.3g} "
          f"(twin {int(np.argmax(worst))}); all ok: {all(r.ok for r in results)}")  # fmt: skip


if __name__ == "__main__":
    main()
