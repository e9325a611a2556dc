"""Measures `fpik track` with each solver on every arm `fpik robots` lists.

The README's examples (a 5 cm circle, a 5 cm line) on a perturbed twin (seed 0; the paper arm
with its exact twin) with the paper's schedule and the CLI's default start and tolerances.
Prints a markdown table: per arm, trajectory and solver the max position [m] and orientation
[rad] error after the warm-up and the CLI's verdict (pass: within the default tolerances);
a run that does not finish shows its exit code and the last line it wrote on stderr. The CLI
defaults (fpik_pin/cli/track.py) come from it:
`python scripts/measure_cli_defaults.py` (its table is in benchmarks/CLI_DEFAULTS.md).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

SOLVERS = ("fpi", "fpi-krylov", "dls", "pinv")
TRAJECTORIES = ("circle:0.05:yz", "line:0,0.05,0")


def fpik(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fpik_pin.cli", *argv], capture_output=True,
                          text=True)  # fmt: skip


def robots() -> list[str]:
    listing = json.loads(fpik("robots", "--json").stdout)
    return [r["name"] for r in listing["robots"]]


def cell(robot: str, traj: str, solver: str) -> str:
    with tempfile.TemporaryDirectory() as out:
        twin = [] if robot == "paper" else ["--perturb-seed", "0"]  # paper: its exact arm
        p = fpik("track", "--robot", robot, *twin, "--trajectory", traj, "--solver", solver,
                 "--out", out, "--json", "--no-plots", "--quiet")  # fmt: skip
    try:
        m = json.loads(p.stdout)
    except json.JSONDecodeError:
        last = (p.stderr.strip().splitlines() or [""])[-1][:120].replace("|", "/")
        return f"exit {p.returncode}: {last}"
    verdict = "pass" if m["passed"] else "FAIL"
    return f"{m['position_max']:.1e} m, {m['orientation_max']:.1e} rad {verdict}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="*", help="only these arms (default: fpik robots)")
    parser.add_argument("--solvers", nargs="*", default=SOLVERS, help="default: %(default)s")
    parser.add_argument("--jobs", type=int, default=1, help="runs at once (default 1)")
    args = parser.parse_args()
    names = args.robots or robots()
    print("| robot | trajectory | " + " | ".join(args.solvers) + " |")
    print("|---|---|" + "---|" * len(args.solvers), flush=True)
    start = time.perf_counter()
    with ThreadPoolExecutor(args.jobs) as pool:
        for robot in names:
            for traj in TRAJECTORIES:
                cells = pool.map(lambda s, r=robot, t=traj: cell(r, t, s), args.solvers)
                print(f"| {robot} | {traj} | " + " | ".join(cells) + " |", flush=True)
    print(f"\n{len(names)} arms in {time.perf_counter() - start:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
