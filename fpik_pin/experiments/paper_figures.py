"""The figures of ``fpik paper``: the paper's own (numbered as in Section 4) and our comparisons.

Each figure is one independent job (a plotting function and its arguments), so that the
report can draw them on its process pool.
"""

from __future__ import annotations

from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin import plots, plots_comparison
from fpik_pin.experiments import report, sections
from fpik_pin.experiments.runs import RIVALS, STUDIES, RunSpec, scenario_inputs
from fpik_pin.experiments.scenarios import SCENARIOS
from fpik_pin.experiments.study import StudyAnalysis
from fpik_pin.tracking import TrackResult

_KIND_NAMES = {
    "tracking": "tracking",
    "errors": "errors",
    "joints": "joints",
    "angles": "rotation_angles",
    "generating": "generating_joints",
    "eigenvalues": "eigenvalues",
}
#: Solvers on the own-path diagnostics figures (every solver is in the tables and on the
#: joint-step and error figures).
DIAGNOSED = ("fpi", "pinv", "dls", "dls-adaptive", "svd", "fpi-krylov", "secant", "oracle")

_STUDY_TITLES = {
    "singular": "Singularity study (6-DoF arm, forced crossing)",
    "singular-8dof": "Singularity study (8-DoF arm, straight joint path)",
    "singular-8dof-own": "Singularity study (8-DoF arm, the solvers' own path through it)",
    "fold-8dof": "Fold study (8-DoF arm, own path through det(J J̆ᵀ) = 0)",
}


def _figure_name(number: int, key: str, kind: str) -> str:
    return f"fig{number:02d}_{key}_{_KIND_NAMES[kind]}.png"


def _figure_jobs(
    results: dict[RunSpec, TrackResult],
    out: Path,
    eigen: tuple[np.ndarray, np.ndarray] | None,
    quick: bool,
    studies: dict[str, StudyAnalysis],
) -> dict[str, list[tuple[Any, tuple]]]:
    """Per scenario, the figures to draw as (plots function, arguments)."""
    by = {(spec.scenario, spec.label): r for spec, r in results.items()}
    jobs: dict[str, list[tuple[Any, tuple]]] = {}
    for key, sc in SCENARIOS.items():
        r = by.get((key, "fpi"))
        if r is None:
            continue
        jobs[key] = []
        for kind, number in sorted(sc.figures.items(), key=lambda kv: kv[1]):
            path = out / _figure_name(number, key, kind)
            label = f"Fig. {number} ({key}, paper FPI): "
            if kind == "tracking":
                job = (plots.plot_tracking, (r, path, label + "tool position, nominal vs realized"))
            elif kind == "errors":
                job = (plots.plot_errors, (r, path, label + "tracking errors"))
            elif kind == "joints":
                job = (plots.plot_joints, (r, path, label + "joint coordinates of the solution"))
            elif kind == "angles":
                text = label + "angles of N and of the abstract rotation"
                job = (plots.plot_angles, (r, path, text))
            elif kind == "generating":
                inputs = scenario_inputs(key, quick)
                text = label + "generating joint motion (nominal model)"
                job = (
                    plots.plot_generating,
                    (inputs["s"], inputs["q_generating"], sc.moving, path, text),
                )
            elif kind == "eigenvalues" and eigen is not None:
                text = label + "min / max Re λ(J̆ᵀ J)"
                job = (plots.plot_eigenvalues, (r.s, eigen[0], eigen[1], path, text))
            else:
                continue
            jobs[key].append(job)
        rivals = {lab: by[(key, lab)] for lab in RIVALS if (key, lab) in by}
        path = out / f"comparison_{key}_position.png"
        jobs[key].append(
            (
                plots_comparison.plot_comparison,
                (rivals, path, f"{key}: position error of each solver"),
            )
        )
    for key in STUDIES:
        runs = {lab: by[(key, lab)] for lab in RIVALS if (key, lab) in by}
        if not runs or key not in studies:
            continue
        analysis = studies[key]
        stem = f"comparison_{key.replace('-', '_')}"
        title = _STUDY_TITLES[key]
        marks = {
            lab: [(j.s, j.step, j.cause) for j in p.jumps] for lab, p in analysis.paths.items()
        }
        fields = ("sigma_exact", "sigma_nominal", "min_re_eig", "null_angle_deg")
        own = {
            lab: (p.result.s, {f: getattr(p.diag, f) for f in fields})
            for lab, p in analysis.paths.items()
            if lab in DIAGNOSED and len(p.result.q)
        }
        generating = {f: getattr(analysis.generating, f) for f in fields}
        s_gen = scenario_inputs(key, quick)["s"]
        jump_s = {lab: [j.s for j in analysis.paths[lab].jumps] for lab in own}
        jobs[key] = [
            (
                plots_comparison.plot_joint_steps,
                (
                    runs,
                    out / f"{stem}_joint_steps.png",
                    f"{title}: joint step per grid point (markers: jumps by cause)",
                    marks,
                ),
            ),
            (
                plots_comparison.plot_path_diagnostics,
                (
                    s_gen,
                    generating,
                    own,
                    out / f"{stem}_diagnostics.png",
                    f"{title}: along each solver's own path",
                    jump_s,
                ),
            ),
            (
                plots_comparison.plot_comparison,
                (runs, out / f"{stem}_position.png", f"{title}: position error"),
            ),
        ]
    return jobs


def write_figures(
    results: dict[RunSpec, TrackResult],
    out: Path,
    eigen: tuple[np.ndarray, np.ndarray] | None,
    quick: bool,
    studies: dict[str, StudyAnalysis] | None = None,
    executor: Executor | None = None,
    timings: sections.Timings | None = None,
) -> dict[str, list[str]]:
    """The paper's figures from the "fpi" runs, and our comparison figures.

    Figures are drawn on ``executor`` when given (each is one independent PNG); each job's
    time goes to ``timings`` (section "figures") when given.

    Returns:
        Scenario key -> the file names written.
    """
    if studies is None:
        studies = report.analyse_studies(results, executor)
    jobs = _figure_jobs(results, out, eigen, quick, studies)
    pool = executor if executor is not None else sections.InlineExecutor()
    futures = {
        key: [pool.submit(sections.timed, fn, *args) for fn, args in group]
        for key, group in jobs.items()
    }
    timings = timings if timings is not None else sections.Timings()
    return {
        key: [timings.collect("figures", f).name for f in group] for key, group in futures.items()
    }


__all__ = ["DIAGNOSED", "write_figures"]
