"""Calibration benchmark: measures issue 15's goals 1-4, 6 and 7 -> benchmarks/CALIBRATION.md.

    python benchmarks/calibration.py [--quick] [--out PATH]

Goals 2 and 3 also get what explains them: the estimator's efficiency (its error against the
linearized maximum-likelihood estimate from the same data, the Cramér-Rao bound and the
probability that an efficient estimator meets each bound) and the best any 20 poses can do
(the continuous I-optimal design's bound).

Goal 5 (tracking with the calibrated model) is measured by `fpik calibrate --study`, which
also shows goal 6 for one noise seed. Every number is measured here; nothing is asserted.
BLAS runs on one thread (the goal's "one core"): set before numpy is imported.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import datetime as dt
import time
from pathlib import Path

import numpy as np

import fpik_pin as fp
from fpik_pin.experiments import calibration_bounds as bounds
from fpik_pin.experiments import calibration_runs as runs
from fpik_pin.experiments.machine import load_average, machine, versions
from fpik_pin.perturb import perturbed_twin

HERE = Path(__file__).resolve().parent
#: Goal 2/3 bounds: N -> (RMS, max) in σ.
BOUNDS = {20: (2.5, 8.0), 50: (1.2, 3.0), 100: (0.8, 2.0)}
ORIENTATION_BOUND = 1.2


def arms() -> dict[str, tuple[fp.Robot, fp.Robot]]:
    out = {"paper": (fp.paper_arm("nominal"), fp.paper_arm("exact"))}
    for name in ("panda", "ur5"):
        nominal = fp.Robot.from_example_robot_data(name)
        out[name] = (nominal, perturbed_twin(nominal, np.random.default_rng(0))[0])
    return out


def goal1(models, seeds) -> list[str]:
    lines = [
        "## Goal 1: noise-free, N = 20 random poses",
        "",
        "Max over seeds of the max error at 1000 random q (goal: 1e-12 m and 1e-12 rad).",
        "",
        "| arm | seeds | position max [m] | orientation max [rad] | met |",
        "|---|---|---|---|---|",
    ]
    for arm, (nom, ex) in models.items():
        q_test = runs.test_configurations(nom)
        rows = [
            runs.simulated_calibration(nom, ex, n=20, sigma=0.0, seed=s, test_q=q_test)
            for s in seeds
        ]
        p = max(r["position_max"] for r in rows)
        o = max(r["orientation_max"] for r in rows)
        lines.append(
            f"| {arm} | {len(seeds)} | {p:.3g} | {o:.3g} | {'yes' if max(p, o) <= 1e-12 else 'NO'} |"
        )
    return [*lines, ""]


def goal23(models, sigmas, seeds) -> tuple[list[str], dict]:
    cases = [
        ("random", 20, "pose"),
        ("random", 50, "pose"),
        ("random", 100, "pose"),
        ("d-optimal", 20, "pose"),
        ("i-optimal", 20, "pose"),
        ("random", 20, "position"),
        ("random", 50, "position"),
        ("random", 100, "position"),
        ("d-optimal", 20, "position"),
        ("i-optimal", 20, "position"),
    ]
    lines = [
        "## Goals 2 and 3: with noise σ (m and rad), worst of the seeds",
        "",
        "Position RMS and max of the model error at 1000 random q, in σ; bounds N = 20: "
        "2.5 / 8, N = 50: 1.2 / 3, N = 100: 0.8 / 2; orientation RMS <= 1.2 σ. D-optimal "
        "N = 20 (and the I-optimal design, a separate method) is held to the random N = 50 bounds "
        "(goal 2's last line).",
        "",
        "| arm | data | poses | N | σ | RMS / σ | max / σ | orient. RMS / σ | bound | position met | orientation met |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    all_rows = {}
    for arm, (nom, ex) in models.items():
        rows = runs.noise_study(nom, ex, sigmas=sigmas, cases=cases, seeds=seeds, keep=True)
        all_rows[arm] = rows
        for method, n, measure in cases:
            for sigma in sigmas:
                m = {"method": method, "n": n, "measure": measure, "sigma": sigma}
                rms = runs.worst(rows, "position_rms_sigma", **m)
                mx = runs.worst(rows, "position_max_sigma", **m)
                bound = BOUNDS[50] if method != "random" else BOUNDS[n]
                ok = rms <= bound[0] and mx <= bound[1]
                orient, orient_ok = "-", "-"
                if measure == "pose":
                    o = runs.worst(rows, "orientation_rms_sigma", **m)
                    orient = f"{o:.2f}"
                    orient_ok = "yes" if o <= ORIENTATION_BOUND else "NO"
                lines.append(
                    f"| {arm} | {measure} | {method} | {n} | {sigma:g} | {rms:.2f} | {mx:.2f} | "
                    f"{orient} | {bound[0]:g} / {bound[1]:g} | {'yes' if ok else 'NO'} | "
                    f"{orient_ok} |"
                )
    return [*lines, ""], all_rows


def efficiency(models, all_rows, sigma, seeds) -> tuple[list[str], dict]:
    crbs = {}
    lines = [
        "## Goals 2 and 3 explained: is the estimator efficient?",
        "",
        f"σ = {sigma:g}, per case the {len(seeds)} seed(s). *LM vs linearized*: the largest difference "
        "between the calibration's position RMS and that of the linearized maximum-likelihood "
        "estimate at the true parameters from the same noisy data (0: nothing is lost to the "
        "iteration, the base-parameter reduction or the parametrization's curvature). *CRB*: "
        "the Cramér-Rao bound's expected RMS (mean over the seeds' pose sets), position and "
        "orientation. *P(meet)*: the probability that an efficient estimator meets the "
        "case's bound, per seed (mean) and for all seeds (product), from "
        f"{bounds.DRAWS} draws of the bound's Gaussian per seed.",
        "",
        "| arm | data | poses | N | LM vs linearized [σ] | CRB RMS / σ | CRB orient. / σ | "
        "P(RMS) seed / all | P(max) seed / all | P(orient.) seed / all |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for arm, (nom, ex) in models.items():
        q_test = runs.test_configurations(nom)
        truth = {m: bounds.true_parameters(nom, ex, measure=m) for m in ("pose", "position")}
        keys = sorted(
            {(r["method"], r["n"], r["measure"]) for r in all_rows[arm]},
            key=lambda k: (k[2], k[0] != "random", k[0], k[1]),
        )
        for method, n, measure in keys:
            rows = [
                r
                for r in all_rows[arm]
                if (r["method"], r["n"], r["measure"], r["sigma"]) == (method, n, measure, sigma)
            ]
            b = BOUNDS[50] if method != "random" else BOUNDS[n]
            lim = {"rms": b[0], "max": b[1], "orientation_rms": ORIENTATION_BOUND}
            eff = [
                bounds.efficiency(
                    nom, r["result"], r["q"], r["measured"], truth[measure], q_test, bounds=lim
                )
                for r in rows
            ]
            diff = max(
                abs(e["linearized_rms"] - r["position_rms_sigma"])
                for e, r in zip(eff, rows, strict=True)
            )

            def prob(key, eff=eff):
                p = [e[key] for e in eff]
                return f"{np.mean(p):.2f} / {np.prod(p):.2f}"

            crb = np.mean([e["crb_rms"] for e in eff])
            crbs[arm, measure, method, n] = crb
            orient = "-"
            p_orient = "-"
            if measure == "pose":
                orient = f"{np.mean([e['crb_orientation_rms'] for e in eff]):.2f}"
                p_orient = prob("p_orientation")
            lines.append(
                f"| {arm} | {measure} | {method} | {n} | {diff:.1e} | {crb:.2f} | {orient} | "
                f"{prob('p_rms')} | {prob('p_max')} | {p_orient} |"
            )
    return [*lines, ""], crbs


def design(models, n, crbs) -> list[str]:
    lines = [
        f"## Goal 2's last line explained: the best any {n} poses can do",
        "",
        "The expected position RMS at random poses [σ] of the designs measured above "
        "(the Cramér-Rao bound, mean over the seeds' designs) against the continuous "
        f"I-optimal design ({bounds.POOL} candidates, Yu's multiplicative algorithm) and "
        "the lower bound it gives for every design of n poses (convexity of tr(M⁻¹A): "
        "φ* ≥ 2φ(M) - max_x tr(J_x M⁻¹AM⁻¹J_xᵀ), the max over the pool and "
        f"{bounds.CHECK} fresh random poses). The goal asks RMS ≤ "
        f"{BOUNDS[50][0]:g} σ of every seed.",
        "",
        "| arm | data | D-optimal (CRB) | I-optimal (CRB) | continuous design | "
        "bound (any design) | check / pool max |",
        "|---|---|---|---|---|---|---|",
    ]
    for arm, (nom, _) in models.items():
        for measure in ("pose", "position"):
            d = bounds.design_bound(nom, n, measure=measure)
            dopt = crbs.get((arm, measure, "d-optimal", n), float("nan"))
            iopt = crbs.get((arm, measure, "i-optimal", n), float("nan"))
            lines.append(
                f"| {arm} | {measure} | {dopt:.2f} | {iopt:.2f} | {d['continuous']:.2f} | "
                f"{d['bound']:.2f} | {d['check_ratio']:.3f} |"
            )
    return [*lines, ""]


def design_time(models, sizes=(20, 50)) -> list[str]:
    lines = [
        "## Design time",
        "",
        "Wall time of one `excitation_poses` call (seed 0, pose data, BLAS on one thread), "
        "against the random design of the same N timed in the same run.",
        "",
        "| arm | method | N | design [s] | random [s] |",
        "|---|---|---|---|---|",
    ]
    for arm, (nom, _) in models.items():
        for method in ("d-optimal", "i-optimal"):
            for n in sizes:
                t = time.perf_counter()
                fp.excitation_poses(nom, n, method, rng=np.random.default_rng(0))
                td = time.perf_counter() - t
                t = time.perf_counter()
                fp.excitation_poses(nom, n, rng=np.random.default_rng(0))
                tr = time.perf_counter() - t
                lines.append(f"| {arm} | {method} | {n} | {td:.2f} | {tr:.4f} |")
    return [*lines, ""]


def goal4(models) -> list[str]:
    lines = [
        "## Goal 4: base parameter counts",
        "",
        "| arm | n | data | base parameters | 4n+6 / 4n+3 | unidentifiable (named) |",
        "|---|---|---|---|---|---|",
    ]
    for arm, (nom, ex) in models.items():
        for measure in ("pose", "position"):
            r = runs.simulated_calibration(nom, ex, n=30, sigma=0.0, seed=0, measure=measure)
            res = r["result"]
            named = [p for p in res.parameters if not p.identified]
            expect = 4 * nom.nq + (6 if measure == "pose" else 3)
            reasons = sorted({p.reason for p in named})
            lines.append(
                f"| {arm} | {nom.nq} | {measure} | {res.structural_rank} | {expect} | "
                f"{len(named)} ({', '.join(reasons)}), e.g. {named[0].name} |"
            )
    return [*lines, ""]


def goal6(seeds) -> list[str]:
    from fpik_pin.calibration import calibrate_results
    from fpik_pin.experiments.scenarios import Q_INI, scenario

    nom, ex = fp.paper_arm("nominal"), fp.paper_arm("exact")
    s, _, targets = scenario("S1").trajectory(nom)
    q_test = runs.test_configurations(nom)
    lines = [
        "## Goal 6: from the S1 run's own data (pinv, σ = 1e-5 m and rad)",
        "",
        "The run records every iteration (`track(..., record='iterations')`); one noise "
        "seed per row. Goal: model position RMS at 1000 random q <= 5 mm.",
        "",
        "| noise seed | pairs | condition | poorly determined | predicted [m] | RMS [m] | max [m] | met |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for seed in seeds:
        plant = fp.ModelPlant(ex, 1e-5, 1e-5, rng=np.random.default_rng(seed))
        run = runs.track_with(nom, plant, targets, Q_INI, "pinv", s=s, record=True)
        res = runs._quiet(
            calibrate_results, nom, [run], iterations=True, sigma_position=1e-5, sigma_rotation=1e-5
        )
        err = runs.model_error(res.robot(), ex.pose12, q_test)
        poor = sum(1 for p in res.parameters if p.identified and p.effect > 1e-4)
        lines.append(
            f"| {seed} | {len(res.train_index)} | {res.condition:.3g} | {poor} | "
            f"{res.predicted_error:.3g} | {err['position_rms']:.3g} | "
            f"{err['position_max']:.3g} | {'yes' if err['position_rms'] <= 5e-3 else 'NO'} |"
        )
    return [*lines, ""]


def goal7(repeats) -> list[str]:
    nom, ex = fp.paper_arm("nominal"), fp.paper_arm("exact")
    lines = [
        "## Goal 7: speed, one core, end to end (`calibrate` on noisy poses)",
        "",
        "Median of the repeats. Reference: the same number of `pose12_and_jacobian12` calls "
        "of the nominal model, timed in the same run.",
        "",
        "| N | calibrate [s] | reference [s] | ratio | goal [s] | met |",
        "|---|---|---|---|---|---|",
    ]
    for n, goal in ((50, 0.2), (1000, 2.0)):
        q = fp.excitation_poses(nom, n, rng=np.random.default_rng(1))
        plant = fp.ModelPlant(ex, 1e-4, 1e-4, rng=np.random.default_rng(2))
        X = np.array([plant.measure(qk) for qk in q])
        times, refs = [], []
        for _ in range(repeats):
            t = time.perf_counter()
            runs._quiet(fp.calibrate, nom, q, X)
            times.append(time.perf_counter() - t)
            t = time.perf_counter()
            for qk in q:
                nom.pose12_and_jacobian12(qk)
            refs.append(time.perf_counter() - t)
        tc, tr = float(np.median(times)), float(np.median(refs))
        lines.append(
            f"| {n} | {tc:.3f} | {tr:.4f} | {tc / tr:.0f} | {goal:g} | {'yes' if tc <= goal else 'NO'} |"
        )
    return [*lines, ""]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(HERE / "CALIBRATION.md"))
    args = ap.parse_args()
    t0 = time.perf_counter()
    models = arms()
    seeds = [0] if args.quick else [0, 1, 2, 3, 4]
    sigmas = [1e-4] if args.quick else [1e-4, 1e-3]
    lines = [
        "# Calibration benchmark (issue 15, goals 1-4, 6 and 7)",
        "",
        f"- Date: {dt.datetime.now(dt.timezone.utc).isoformat(timespec='seconds')}",
        f"- Machine: {machine()}; {versions()}; BLAS threads: 1",
        f"- Load average at the start (1, 5, 15 min): {load_average()}",
        f"- Command: `python benchmarks/calibration.py{' --quick' if args.quick else ''}`",
        "- Twins: panda and ur5 perturbed with `perturbed_twin(seed 0)` (default magnitudes); "
        "the paper arm's exact model.",
        "",
    ]
    lines += goal1(models, seeds)
    part, all_rows = goal23(models, sigmas, seeds)
    lines += part
    part, crbs = efficiency(models, all_rows, sigmas[0], seeds)
    lines += part
    del all_rows
    lines += design(models, 20, crbs)
    lines += design_time(models, (20,) if args.quick else (20, 50))
    lines += goal4(models)
    lines += goal6(seeds)
    lines += goal7(3 if args.quick else 5)
    lines.append(f"Total {time.perf_counter() - t0:.0f} s.")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
