"""Calibration from data with outliers: plain least squares against the robust losses.

    python benchmarks/calibration_outliers.py [--seeds 3] [--quick] [--out FILE]

Arms: the paper arm (catalog ``paper:nominal`` against ``paper:exact``), and panda, ur5, kinova
and so100 against their ``perturbed_twin`` (seed 0). Per case: N random excitation poses
measured on the exact arm with noise σ (m and rad), a fraction of them made outliers
(experiments/calibration_outliers.add_outliers: moved by a distance in a random direction and,
with poses, turned by distance / 0.1 m rad), calibrated under every loss on the same data; the
model error at 1000 random q (their own seed) in σ, worst of the seeds. Writes
CALIBRATION_OUTLIERS.md next to this file. Every number is measured here.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import datetime as dt
import time
from pathlib import Path

import numpy as np

import fpik_pin as fp
from fpik_pin.calibration import LOSSES
from fpik_pin.experiments import calibration_runs as runs
from fpik_pin.experiments.calibration_outliers import ROTATION_LEVER, WITHOUT, outlier_case
from fpik_pin.experiments.machine import load_average, machine, versions
from fpik_pin.perturb import perturbed_twin
from fpik_pin.progress import progress_bar

HERE = Path(__file__).resolve().parent
ARMS = ("paper", "panda", "ur5", "kinova", "so100")
MEASURES = ("pose", "position")
FRACTIONS = (0.0, 0.01, 0.05, 0.1, 0.2)
SIZES = (1e-3, 1e-2, 1e-1)
#: The model-error columns: the plain fit without the outliers (the reference), then each loss.
COLUMNS = (WITHOUT, *LOSSES)
N, SIGMA = 100, 1e-4


def _models(name: str) -> tuple[fp.Robot, fp.Robot]:
    if name == "paper":
        return fp.load_robot("paper:nominal"), fp.load_robot("paper:exact")
    nominal = fp.load_robot(name)
    return nominal, perturbed_twin(nominal, np.random.default_rng(0))[0]


def _cases(quick: bool):
    for fraction in FRACTIONS:
        for size in SIZES[-1:] if fraction == 0 else SIZES:
            if quick and fraction not in (0.0, 0.2):
                continue
            yield fraction, size


def measure_all(arms, seeds, quick):
    """rows: (arm, measure, fraction, size, sigma, seed) -> outlier_case's dict."""
    rows = {}
    jobs = [
        (arm, measure, fraction, size, sigma, seed)
        for arm in arms
        for measure in MEASURES
        for fraction, size in [*_cases(quick), (0.0, 0.0)]
        for sigma in ((0.0,) if size == 0.0 else (SIGMA,))
        for seed in seeds
    ]
    models = {arm: _models(arm) for arm in arms}
    tests = {arm: runs.test_configurations(models[arm][0]) for arm in arms}
    for job in progress_bar(jobs, desc="calibrations", unit="case"):
        arm, measure, fraction, size, sigma, seed = job
        nominal, exact = models[arm]
        rows[job] = outlier_case(
            nominal, exact, tests[arm], n=N, sigma=sigma, measure=measure,
            fraction=fraction, size=size, seed=seed, losses=LOSSES,
        )  # fmt: skip
    return rows


def _worst(rows, key, **match):
    names = ("arm", "measure", "fraction", "size", "sigma", "seed")
    picked = [v for k, v in rows.items() if all(k[names.index(m)] == x for m, x in match.items())]
    return {loss: max(r[loss][key] for r in picked) for loss in COLUMNS} if picked else None


def report(rows, arms, seeds, quick) -> list[str]:
    head = " | ".join(LOSSES)
    cols = " | ".join(COLUMNS)
    sep = "|---" * (len(COLUMNS) + 3) + "|"
    lines = [
        "## Summary: model error at 1000 random q, position RMS / σ",
        "",
        f"Worst over the arms ({', '.join(arms)}), pose and position data and the seeds; "
        f"N = {N}, σ = {SIGMA:g} m and rad. `linear` is the plain fit (the default), "
        f"`{WITHOUT}` the plain fit on the same data without the outliers (the reference: "
        "what a robust fit can hope to match).",
        "",
        f"| outliers | size | cases | {cols} |",
        sep,
    ]
    for fraction, size in _cases(quick):
        w = _worst(rows, "position_rms", fraction=fraction, size=size, sigma=SIGMA)
        count = len(arms) * len(MEASURES) * len(seeds)
        cells = " | ".join(f"{w[loss] / SIGMA:.2f}" for loss in COLUMNS)
        shown = "-" if fraction == 0 else f"{size * 1e3:g} mm"
        lines.append(f"| {100 * fraction:g} % | {shown} | {count} | {cells} |")
    lines += [
        "",
        f"Worst ratio of each fit's error to `{WITHOUT}`'s on the same data (same case and "
        "seed), over arms, data, sizes and seeds:",
        "",
        f"| outliers | {head} |",
        "|---" * (len(LOSSES) + 1) + "|",
    ]
    for fraction in FRACTIONS:
        picked = [r for k, r in rows.items() if k[2] == fraction and k[4] == SIGMA]
        if not picked:
            continue
        cells = " | ".join(
            f"{max(r[x]['position_rms'] / r[WITHOUT]['position_rms'] for r in picked):.2f}"
            for x in LOSSES
        )
        lines.append(f"| {100 * fraction:g} % | {cells} |")
    lines += [
        "",
        "## Clean data: the robust fits against the plain one",
        "",
        "Largest position difference between each loss's model and the plain model at 1000 "
        "random q, worst over arms, data and seeds [m] (noise-free: fitted with σ = 1e-4; "
        "noisy: σ = 1e-4, no outliers), and the model error RMS / σ (noisy).",
        "",
        f"| data | {head} |",
        "|---" * (len(LOSSES) + 1) + "|",
    ]
    for label, sigma, size in (("noise-free", 0.0, 0.0), ("noisy", SIGMA, SIZES[-1])):
        diffs = {loss: 0.0 for loss in LOSSES}
        for k, r in rows.items():
            if k[2] == 0.0 and k[3] == size and k[4] == sigma:
                for loss in LOSSES:
                    d = np.linalg.norm(
                        r[loss]["poses"][:, 9:] - r["linear"]["poses"][:, 9:], axis=1
                    )
                    diffs[loss] = max(diffs[loss], float(d.max()))
        lines.append(
            f"| {label}: max difference [m] | "
            + " | ".join(f"{diffs[x]:.2g}" for x in LOSSES)
            + " |"
        )
    w = _worst(rows, "position_rms", fraction=0.0, size=SIZES[-1], sigma=SIGMA)
    lines.append(
        "| noisy: error RMS / σ | " + " | ".join(f"{w[x] / SIGMA:.3f}" for x in LOSSES) + " |"
    )
    lines += [
        "",
        "## Are the standard deviations meaningful?",
        "",
        "Actual model error RMS / the result's predicted_error (the tool position's std at "
        "random poses from the parameters' covariance; ≈ 1 when the stds are right), over "
        "every case with outliers: median and 90th percentile.",
        "",
        f"| quantile | {cols} |",
        "|---" * (len(COLUMNS) + 1) + "|",
    ]
    ratios = {
        loss: [r[loss]["position_rms"] / r[loss]["predicted"] for k, r in rows.items() if k[2] > 0]
        for loss in COLUMNS
    }
    for q in (50, 90):
        lines.append(
            f"| {q} % | " + " | ".join(f"{np.percentile(ratios[x], q):.2f}" for x in COLUMNS) + " |"
        )
    lines += [
        "",
        "## Which samples were caught",
        "",
        "Samples flagged or down-weighted below 0.5: the planted outliers caught, as a share of "
        "all planted, and clean samples so marked (false alarms), as a share of all clean "
        "ones, over every arm, data, fraction and seed.",
        "",
        f"| size | {' | '.join(f'{x}: caught, false' for x in LOSSES)} |",
        "|---" * (len(LOSSES) + 1) + "|",
    ]
    for size in SIZES:
        picked = [r for k, r in rows.items() if k[2] > 0 and k[3] == size]
        planted = sum(r["linear"]["planted"] for r in picked)
        clean = N * len(picked) - planted
        cells = " | ".join(
            f"{100 * sum(r[x]['caught'] for r in picked) / planted:.0f} %, "
            f"{100 * sum(r[x]['false_alarms'] for r in picked) / clean:.1f} %"
            for x in LOSSES
        )
        lines.append(f"| {size * 1e3:g} mm | {cells} |")
    lines += [
        "",
        "## Time cost",
        "",
        "Wall time of calibrate under each loss / the plain fit's on the same data (same run, "
        "one after the other): median and max over every case; the plain fit's median [s].",
        "",
        f"| | {head} |",
        "|---" * (len(LOSSES) + 1) + "|",
    ]
    t = {
        loss: [r[loss]["wall_time"] / r["linear"]["wall_time"] for r in rows.values()]
        for loss in LOSSES
    }
    lines.append("| median ratio | " + " | ".join(f"{np.median(t[x]):.2f}" for x in LOSSES) + " |")
    lines.append("| max ratio | " + " | ".join(f"{np.max(t[x]):.1f}" for x in LOSSES) + " |")
    plain = np.median([r["linear"]["wall_time"] for r in rows.values()])
    lines += [f"| plain fit median | {plain:.3f} s |" + " |" * (len(LOSSES) - 1), ""]
    lines += [
        "## Every case",
        "",
        "Position RMS / σ, worst of the seeds.",
        "",
        f"| arm | data | outliers | size | {cols} |",
        "|---" * (len(COLUMNS) + 4) + "|",
    ]
    for arm in arms:
        for measure in MEASURES:
            for fraction, size in _cases(quick):
                w = _worst(
                    rows,
                    "position_rms",
                    arm=arm,
                    measure=measure,
                    fraction=fraction,
                    size=size,
                    sigma=SIGMA,
                )
                shown = "-" if fraction == 0 else f"{size * 1e3:g} mm"
                cells = " | ".join(f"{w[x] / SIGMA:.2f}" for x in COLUMNS)
                lines.append(f"| {arm} | {measure} | {100 * fraction:g} % | {shown} | {cells} |")
    return [*lines, ""]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="two arms, one seed, 0 and 20 %% only")
    ap.add_argument("--out", default=str(HERE / "CALIBRATION_OUTLIERS.md"))
    args = ap.parse_args()
    t0 = time.perf_counter()
    arms = ARMS[:2] if args.quick else ARMS
    seeds = list(range(1 if args.quick else args.seeds))
    lines = [
        "# Calibration with outliers (issue 15: real-arm data)",
        "",
        f"- Date: {dt.datetime.now(dt.timezone.utc).isoformat(timespec='seconds')}",
        f"- Machine: {machine()}; {versions()}; BLAS threads: 1",
        f"- Load average at the start (1, 5, 15 min): {load_average()}",
        f"- Command: `python benchmarks/calibration_outliers.py{' --quick' if args.quick else ''}"
        f"{'' if args.seeds == 3 else f' --seeds {args.seeds}'}`",
        f"- Arms: {', '.join(arms)} (paper: its nominal and exact models; the others against "
        "perturbed_twin seed 0); N = 100 random excitation poses, seeds "
        f"{', '.join(map(str, seeds))}; outliers moved by the size in a random direction and, "
        f"with poses, turned by size / {ROTATION_LEVER:g} m rad.",
        "",
    ]
    rows = measure_all(arms, seeds, args.quick)
    lines += report(rows, arms, seeds, args.quick)
    lines.append(f"Total {time.perf_counter() - t0:.0f} s.")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
