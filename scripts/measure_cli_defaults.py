"""Measures `fpik track` with each solver on every arm `fpik robots` lists.

The README's examples (a 5 cm circle, a 5 cm line) on a perturbed twin (seed 0) with the
paper's schedule; prints a table of the max position error after the warm-up [m] per arm and
solver, and the chosen tolerance's margin. The CLI defaults (fpik_pin/cli/track.py) come from
it: `python scripts/measure_cli_defaults.py > docs/results/cli_defaults.md`.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile

SOLVERS = ("fpi", "fpi-krylov", "dls", "pinv")
TRAJECTORIES = ("circle:0.05:yz", "line:0,0.05,0")


def robots() -> list[str]:
    out = subprocess.run([sys.executable, "-m", "fpik_pin.cli", "robots"], capture_output=True,
                         text=True, check=True).stdout  # fmt: skip
    return [line.split()[0] for line in out.splitlines()[1:] if line.strip()]


def main() -> None:
    print("| robot | trajectory | " + " | ".join(SOLVERS) + " |")
    print("|---|---|" + "---|" * len(SOLVERS))
    for robot in robots():
        for traj in TRAJECTORIES:
            cells = []
            for solver in SOLVERS:
                with tempfile.TemporaryDirectory() as out:
                    twin = [] if robot == "paper" else ["--perturb-seed", "0"]
                    p = subprocess.run(
                        [sys.executable, "-m", "fpik_pin.cli", "track", "--robot", robot, *twin,
                         "--trajectory", traj, "--solver", solver, "--out", out, "--json",
                         "--no-plots", "--quiet", "--tol-position", "1"],
                        capture_output=True, text=True,
                    )  # fmt: skip
                    if p.returncode == 2:
                        cells.append("error")
                        continue
                    m = json.loads(p.stdout)
                    cells.append(f"{m['position_max']:.2g}")
            print(f"| {robot} | {traj} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
