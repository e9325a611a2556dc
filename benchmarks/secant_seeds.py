"""The secant solver over probe seeds: issue 13's "same numbers over 10 probe seeds".

    python benchmarks/secant_seeds.py [--seeds 10] [--levels 0 1e-6 1e-5 1e-4] [--workers 2]
                                      [--cases S1 ...] [--runs PATH] [--out PATH]

Every case of the noise study (S1-S5, the four singularity studies, the panda and ur5 twins),
noise-free and at each σ, the secant once per probe seed and the oracle and pinv once (their
numbers do not depend on the seed), through ``fpik_pin.experiments.noise.run_case``. The secant
runs its compiled twin in the compiled lane, noisy runs included (the plant's noise drawn
ahead; tests/test_kernels_secant.py checks the twin against the numpy reference on noisy runs).
Each finished run is appended to ``--runs`` (JSON lines) at once, so an interrupted sweep keeps
what it did and a rerun skips it; the table (``goal_table``: median [min, max] over seeds) goes to ``--out``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from fpik_pin.experiments.noise import CASES, LEVELS, CaseRun, goal_table, run_case

HERE = Path(__file__).resolve().parent
RIVALS = ("oracle", "pinv")


def _job(args: tuple) -> dict:
    case, solver, sigma, seed = args
    return run_case(case, solver, sigma, probe_seed=seed).__dict__


def _key(case: str, solver: str, sigma: float, seed: int) -> tuple:
    return (case, solver, float(sigma), int(seed))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--levels", type=float, nargs="+", default=[0.0, *LEVELS])
    parser.add_argument("--cases", nargs="+", default=list(CASES))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--runs", type=Path, default=HERE / "secant_seeds.jsonl")
    parser.add_argument("--out", type=Path, default=HERE / "SECANT_SEEDS.md")
    parser.add_argument("--table-only", action="store_true", help="only write the table")
    args = parser.parse_args(argv)
    done: dict[tuple, dict] = {}
    if args.runs.exists():
        for line in args.runs.read_text().splitlines():
            rec = json.loads(line)
            done[_key(rec["case"], rec["solver"], rec["sigma"], rec["probe_seed"])] = rec
    # Seed-major order: an interrupted sweep has every cell for its first seeds.
    jobs = [
        _key(case, "secant", sigma, seed)
        for seed in range(args.seeds)
        for sigma in args.levels
        for case in args.cases
    ]
    jobs = [
        *(_key(c, r, s, 0) for s in args.levels for c in args.cases for r in RIVALS),
        *jobs,
    ]
    todo = [] if args.table_only else [j for j in jobs if j not in done]
    load0 = os.getloadavg()
    with ProcessPoolExecutor(max_workers=args.workers) as pool, args.runs.open("a") as out:
        futures = {pool.submit(_job, job): job for job in todo}
        for n, future in enumerate(as_completed(futures), 1):
            rec = future.result()
            done[futures[future]] = rec
            out.write(json.dumps(rec) + "\n")
            out.flush()
            print(f"{n}/{len(todo)} {futures[future]}", file=sys.stderr, flush=True)
    load1 = os.getloadavg()
    runs = [CaseRun(**done[j]) for j in jobs if j in done]
    seeds = sorted({r.probe_seed for r in runs if r.solver == "secant"})
    lines = [
        "# The secant solver over probe seeds (issue 13)",
        "",
        f"- Date: {dt.datetime.now(dt.timezone.utc).isoformat(timespec='seconds')}",
        f"- Command: `python benchmarks/secant_seeds.py {' '.join(argv or sys.argv[1:])}`",
        f"- Probe seeds: {len(seeds)} ({', '.join(map(str, seeds))}); cells show the median "
        "[min, max] over them; the oracle and pinv ran once per (case, σ).",
        f"- Load average (1, 5, 15 min): {', '.join(f'{v:.2f}' for v in load0)} at the start, "
        f"{', '.join(f'{v:.2f}' for v in load1)} at the end (only numbers, no timings, here).",
        "",
        goal_table(runs),
        "",
    ]
    args.out.write_text("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
