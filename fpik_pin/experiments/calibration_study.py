"""``fpik calibrate --study``: calibration, then adaptive tracking on top of it.

Sections (each number is measured here; the docs quote them):

1. an excitation set on the paper arm: residuals before and after (figure);
2. the model error against the exact arm vs sensor noise, random and D-optimal poses, full
   poses and positions only, paper arm and a perturbed panda (figure);
3. S1 and S4 tracked with the calibrated model by pinv, the paper's FPI, Broyden and
   open-loop IK; a panda circle open-loop;
4. calibration from the S1 run's own data, grid points only vs every iteration;
5. a plant the model class cannot express (joint compliance under gravity): what calibration
   leaves and what the adaptive solvers correct on top.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin import atomic
from fpik_pin.calibration import calibrate_results
from fpik_pin.compliance import GravityCompliancePlant
from fpik_pin.experiments import calibration_runs as runs
from fpik_pin.experiments.calibration_figures import plot_noise_curve, plot_residuals
from fpik_pin.experiments.scenarios import Q_INI, scenario
from fpik_pin.metrics import summary
from fpik_pin.paper_arms import paper_arm
from fpik_pin.perturb import perturbed_twin
from fpik_pin.plant import ModelPlant
from fpik_pin.progress import progress_bar
from fpik_pin.robot import Robot
from fpik_pin.trajectories import generate, home_configuration

#: The excitation calibration behind the tracking runs: N poses, noise σ [m and rad].
N_TRACK, SIGMA_TRACK = 50, 1e-4
#: Noise of the tracking run whose own data are calibrated [m and rad].
SIGMA_RUN = 1e-5
#: Joint stiffness of the compliant panda [N m/rad].
STIFFNESS = 3000.0
#: The panda twin's perturbation seed and the circle it tracks.
PANDA_SEED, CIRCLE = 0, "circle:0.05:yz"


def _noise_cases(quick: bool) -> list[tuple[str, int, str]]:
    if quick:
        return [("random", 50, "pose"), ("d-optimal", 20, "pose")]
    return [
        ("random", 20, "pose"),
        ("random", 50, "pose"),
        ("random", 100, "pose"),
        ("d-optimal", 20, "pose"),
        ("random", 50, "position"),
    ]


def run_study(out: str | Path, *, quick: bool = False, progress: bool = False) -> dict[str, Any]:
    """Runs every section, writes ``calibration.md`` and the figures into ``out``.

    The files replace an earlier run's set as a whole (:func:`fpik_pin.atomic.output_set`): a
    run that fails or is interrupted leaves the earlier set as it was.

    Returns:
        ``report`` (path), ``figures`` (paths) and ``numbers`` (everything measured).

    Raises:
        OutputError: ``out`` cannot hold the outputs.
    """
    final = Path(out)
    with atomic.output_set(final) as staged:
        written = _run_study(staged.stage, quick, progress)
    return {
        **written,
        "report": final / written["report"].name,
        "figures": [final / f.name for f in written["figures"]],
    }


def _run_study(out: Path, quick: bool, progress: bool) -> dict[str, Any]:
    """:func:`run_study` writing into the staging directory ``out``."""
    t0 = time.perf_counter()
    steps = progress_bar(total=5, enabled=progress, desc="calibration study")
    nominal, exact = paper_arm("nominal"), paper_arm("exact")
    panda = Robot.from_example_robot_data("panda")
    panda_twin, _ = perturbed_twin(panda, np.random.default_rng(PANDA_SEED), label=":seed0")
    numbers: dict[str, Any] = {}
    figures = []

    # 1. the excitation calibration on the paper arm
    cal = runs.simulated_calibration(nominal, exact, n=N_TRACK, sigma=SIGMA_TRACK, seed=0)
    result = cal.pop("result")
    del cal["q"], cal["measured"]
    numbers["excitation"] = {**cal, "summary": result.summary()}
    figures.append(
        plot_residuals(
            result,
            out / "calibration_residuals.png",
            f"Paper arm, {N_TRACK} random poses, σ = {SIGMA_TRACK:g} m/rad: residuals per sample",
        )
    )
    param_sets = []
    for params in ("placements,tool", "offsets,tool", "tool"):
        row = runs.simulated_calibration(
            panda, panda_twin, n=N_TRACK, sigma=SIGMA_TRACK, seed=0, params=params
        )
        for key in ("result", "q", "measured"):
            row.pop(key)
        param_sets.append({"params": params, **row})
    panda_nominal = runs.model_error(panda, panda_twin.pose12, runs.test_configurations(panda))
    param_sets.insert(0, {"params": "none (nominal model)", "rank": 0, **panda_nominal})
    numbers["parameter_sets"] = param_sets
    steps.update()

    # 2. error vs noise
    sigmas = [1e-4] if quick else [1e-5, 1e-4, 1e-3]
    seeds = [0] if quick else [0, 1, 2, 3, 4]
    cases = _noise_cases(quick)
    noise = {}
    for arm, (nom, ex) in (("paper", (nominal, exact)), ("panda", (panda, panda_twin))):
        noise[arm] = runs.noise_study(nom, ex, sigmas=sigmas, cases=cases, seeds=seeds)
        figures.append(
            plot_noise_curve(
                noise[arm],
                out / f"calibration_noise_{arm}.png",
                f"{arm}: model error vs sensor noise (worst of {len(seeds)} seeds)",
                cases,
            )
        )
    numbers["noise"] = noise
    steps.update()

    # 3. tracking with the calibrated model
    calibrated = result.robot()
    numbers["tracking"] = runs.tracking_study(
        nominal, calibrated, ModelPlant(exact), quick=quick, exact=exact
    )
    pcal = runs.simulated_calibration(panda, panda_twin, n=N_TRACK, sigma=SIGMA_TRACK, seed=0)
    panda_cal = pcal.pop("result").robot()
    q_home = home_configuration(panda)
    traj = generate(CIRCLE, panda, q_home, 1.0, 1e-2 if quick else 1e-3)
    circle = []
    for label, model in (("nominal", panda), ("calibrated", panda_cal)):
        q0 = runs.ik_start(model, traj.poses[0], q_home)
        r = runs.track_with(model, ModelPlant(panda_twin), traj.poses, q0, "open-loop", s=traj.s)
        circle.append(
            {"model": label, **{k: summary(r)[k] for k in ("position_rms", "position_max")}}
        )
    numbers["panda_circle"] = circle
    steps.update()

    # 4. from the S1 run's own data
    sc = scenario("S1")
    s, _, targets = sc.trajectory(nominal, quick=quick)
    plant = ModelPlant(exact, SIGMA_RUN, SIGMA_RUN, rng=np.random.default_rng(7))
    run = runs.track_with(nominal, plant, targets, Q_INI, "pinv", s=s, record=True)
    own = {}
    q_test = runs.test_configurations(nominal)
    for label, iterations in (("grid points", False), ("every iteration", True)):
        res = runs._quiet(
            calibrate_results,
            nominal,
            [run],
            iterations=iterations,
            sigma_position=SIGMA_RUN,
            sigma_rotation=SIGMA_RUN,
        )
        own[label] = {
            "samples": len(res.train_index),
            "rank": res.rank,
            "structural_rank": res.structural_rank,
            "condition": res.condition,
            "predicted_error": res.predicted_error,
            "poorly_determined": sum(
                1 for p in res.parameters if p.identified and p.effect > 10 * SIGMA_RUN
            ),
            "not_excited": [p.name for p in res.parameters if p.reason == "not excited"],
            **runs.model_error(res.robot(), exact.pose12, q_test),
        }
    numbers["own_data"] = own
    steps.update()

    # 5. compliance under gravity
    compliant = GravityCompliancePlant(panda_twin, STIFFNESS)
    q = runs.excitation_poses(panda, N_TRACK, rng=np.random.default_rng(3))
    X = np.array([compliant.measure(qk) for qk in q])
    cres = runs._quiet(runs.calibrate, panda, q, X)
    cmodel = cres.robot()
    p_test = q_test_panda = runs.test_configurations(panda)
    comp = {
        "stiffness": STIFFNESS,
        "deflection_max_rad": float(
            max(np.abs(compliant.deflection(qk)).max() for qk in p_test[:200])
        ),
        "nominal_vs_plant": runs.model_error(panda, compliant.measure, q_test_panda),
        "calibrated_vs_plant": runs.model_error(cmodel, compliant.measure, q_test_panda),
        "tracking": [],
    }
    for name in ("open-loop", "pinv", "broyden"):
        q0 = runs.ik_start(cmodel, traj.poses[0], q_home)
        r = runs.track_with(cmodel, compliant, traj.poses, q0, name, s=traj.s)
        comp["tracking"].append(
            {"solver": name, **{k: summary(r)[k] for k in ("position_rms", "position_max")}}
        )
    numbers["compliance"] = comp
    steps.update()
    steps.close()
    numbers["wall_time"] = time.perf_counter() - t0
    numbers["quick"] = quick
    report = atomic.write_text(out / "calibration.md", _report(numbers, figures))
    return {"report": report, "figures": figures, "numbers": numbers}


def _g(x: float) -> str:
    return f"{x:.3g}"


def _report(n: dict[str, Any], figures: list[Path]) -> str:
    ex = n["excitation"]
    s = ex["summary"]
    lines = [
        "# Calibration study",
        "",
        f"Written by `fpik calibrate --study`{' --quick' if n['quick'] else ''} in "
        f"{n['wall_time']:.0f} s. Models are compared at {runs.TEST_POSES} random q within the "
        "joint limits, never the calibration's own poses.",
        "",
        f"## 1. Excitation: paper arm, {ex['n']} random poses, σ = {_g(ex['sigma'])} m and rad",
        "",
        f"{ex['rank']} of {ex['structural_rank']} base parameters, condition {_g(ex['condition'])}, "
        f"{_g(ex['calibrate_time'])} s. Residual position RMS {_g(s['before']['position_rms'])} m "
        f"→ {_g(s['after']['position_rms'])} m; against the exact arm: position RMS "
        f"{_g(ex['position_rms'])} m = {ex['position_rms_sigma']:.2f} σ (max "
        f"{ex['position_max_sigma']:.2f} σ), orientation RMS {ex['orientation_rms_sigma']:.2f} σ.",
        "",
        f"![residuals]({figures[0].name})",
        "",
        f"Parameter sets on the panda twin ({N_TRACK} random poses, σ = {_g(SIGMA_TRACK)}): "
        "model error at random q.",
        "",
        "| parameters | identified | position RMS [m] | position max [m] |",
        "|---|---|---|---|",
    ]
    for r in n["parameter_sets"]:
        lines.append(
            f"| {r['params']} | {r['rank']} | {_g(r['position_rms'])} | {_g(r['position_max'])} |"
        )
    lines += [
        "",
        "## 2. Error vs noise (position RMS and max at random q, in σ; worst seed)",
        "",
    ]
    for arm, rows in n["noise"].items():
        lines += [
            f"**{arm}**",
            "",
            "| poses | N | data | σ | RMS / σ | max / σ | orientation RMS / σ |",
            "|---|---|---|---|---|---|---|",
        ]
        keys = sorted(
            {(r["method"], r["n"], r["measure"], r["sigma"]) for r in rows},
            key=lambda k: (k[2], k[0], k[1], k[3]),
        )
        for method, N, measure, sigma in keys:
            m = {"method": method, "n": N, "measure": measure, "sigma": sigma}
            orient = (
                runs.worst(rows, "orientation_rms_sigma", **m)
                if measure == "pose"
                else float("nan")
            )
            lines.append(
                f"| {method} | {N} | {measure} | {_g(sigma)} | "
                f"{runs.worst(rows, 'position_rms_sigma', **m):.2f} | "
                f"{runs.worst(rows, 'position_max_sigma', **m):.2f} | "
                + ("-" if measure != "pose" else f"{orient:.2f}")
                + " |"
            )
        lines += ["", f"![noise {arm}](calibration_noise_{arm}.png)", ""]
    lines += [
        "## 3. Tracking with the calibrated model (paper arm, noise-free exact arm)",
        "",
        "Steady state after the first 10 grid points. Nominal runs start at q_ini, "
        "calibrated runs at the calibrated model's IK of the first target.",
        "",
        "| scenario | solver | model | position RMS [m] | position max [m] | status |",
        "|---|---|---|---|---|---|",
    ]
    for r in n["tracking"]:
        lines.append(
            f"| {r['scenario']} | {r['solver']} | {r['model']} | {_g(r['position_rms'])} | "
            f"{_g(r['position_max'])} | {r['status']} |"
        )
    lines += ["", f"Panda (twin seed {PANDA_SEED}) open-loop IK on {CIRCLE}:", ""]
    for r in n["panda_circle"]:
        lines.append(
            f"* {r['model']} model: position RMS {_g(r['position_rms'])} m, max "
            f"{_g(r['position_max'])} m"
        )
    lines += [
        "",
        f"## 4. From the S1 run's own data (pinv, σ = {_g(SIGMA_RUN)} m and rad)",
        "",
        "| pairs used | samples | identified / base | poorly determined (> 10 σ) | condition "
        "| predicted error [m] | model position RMS [m] | max [m] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, r in n["own_data"].items():
        lines.append(
            f"| {label} | {r['samples']} | {r['rank']} / {r['structural_rank']} | "
            f"{r['poorly_determined']} | {_g(r['condition'])} | {_g(r['predicted_error'])} | "
            f"{_g(r['position_rms'])} | {_g(r['position_max'])} |"
        )
    for label, r in n["own_data"].items():
        if r["not_excited"]:
            lines.append(
                f"\n{label}: not excited by the run (identifiable from other poses): "
                + ", ".join(r["not_excited"])
            )
    c = n["compliance"]
    lines += [
        "",
        f"## 5. Joint compliance under gravity (panda twin, k = {_g(c['stiffness'])} N m/rad)",
        "",
        f"Largest joint deflection {_g(c['deflection_max_rad'])} rad. Model against the "
        f"compliant arm: nominal position RMS {_g(c['nominal_vs_plant']['position_rms'])} m, "
        f"calibrated {_g(c['calibrated_vs_plant']['position_rms'])} m (max "
        f"{_g(c['calibrated_vs_plant']['position_max'])} m): what a kinematic model cannot "
        "express. Tracking the circle with the calibrated model on the compliant arm:",
        "",
    ]
    for r in c["tracking"]:
        lines.append(
            f"* {r['solver']}: position RMS {_g(r['position_rms'])} m, max {_g(r['position_max'])} m"
        )
    return "\n".join(lines) + "\n"


__all__ = ["run_study"]
