"""``fpik paper``: every result figure of Section 4, the saved runs and the report.

Outputs in the chosen directory:

* ``fig03_*.png`` ... ``fig19_*.png``: the paper's figures, numbered as in the paper;
* ``comparison_*.png``: our extra figures (all solvers on one plot, the singularity study);
* ``results/<scenario>_<solver>.npz``: every run's :class:`~fpik_pin.tracking.TrackResult`;
* ``pages/<scenario>.html``: standalone meshcat pages of the paper FPI runs (when available);
* ``report.md``: the tables and the verdict on each claim.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin import atomic, plots
from fpik_pin.exceptions import ResultFileError
from fpik_pin.experiments import noise, report
from fpik_pin.experiments.runs import (
    RIVALS,
    SINGULAR,
    STUDIES,
    RunSpec,
    arms,
    default_workers,
    eigenvalue_range,
    run_all,
    scenario_inputs,
)
from fpik_pin.experiments.scenarios import SCENARIOS
from fpik_pin.experiments.singularity import sigma6
from fpik_pin.tracking import TrackResult, package_versions

_KIND_NAMES = {
    "tracking": "tracking",
    "errors": "errors",
    "joints": "joints",
    "angles": "rotation_angles",
    "generating": "generating_joints",
    "eigenvalues": "eigenvalues",
}
#: Rivals drawn on the comparison figures (all rivals are in the tables).
COMPARED = (
    "fpi", "fpi-off", "fpi-krylov", "pinv", "dls-adaptive", "jt", "broyden", "secant", "open-loop",
)  # fmt: skip


@dataclass
class PaperOutputs:
    """What :func:`reproduce_paper` wrote."""

    out: Path
    report: Path
    figures: list[Path] = field(default_factory=list)
    results: list[Path] = field(default_factory=list)
    pages: list[Path] = field(default_factory=list)
    wall_time: float = 0.0


def all_specs(quick: bool = False) -> list[RunSpec]:
    """Every scenario (S1-S5 and the singularity study) with every rival."""
    return [RunSpec(key, label, quick) for key in (*SCENARIOS, *STUDIES) for label in RIVALS]


def _versions() -> str:
    return ", ".join(f"{name} {v}" for name, v in package_versions().items())


def machine() -> str:
    """A one-line description of this machine."""
    return f"{platform.system()} {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def _figure_name(number: int, key: str, kind: str) -> str:
    return f"fig{number:02d}_{key}_{_KIND_NAMES[kind]}.png"


def write_figures(
    results: dict[RunSpec, TrackResult],
    out: Path,
    eigen: tuple[np.ndarray, np.ndarray] | None,
    quick: bool,
) -> dict[str, list[str]]:
    """The paper's figures from the "fpi" runs, and our comparison figures."""
    by = {(spec.scenario, spec.label): r for spec, r in results.items()}
    names: dict[str, list[str]] = {}
    for key, sc in SCENARIOS.items():
        r = by.get((key, "fpi"))
        if r is None:
            continue
        names[key] = []
        for kind, number in sorted(sc.figures.items(), key=lambda kv: kv[1]):
            name = _figure_name(number, key, kind)
            path = out / name
            label = f"Fig. {number} ({key}, paper FPI): "
            if kind == "tracking":
                plots.plot_tracking(r, path, label + "tool position, nominal vs realized")
            elif kind == "errors":
                plots.plot_errors(r, path, label + "tracking errors")
            elif kind == "joints":
                plots.plot_joints(r, path, label + "joint coordinates of the solution")
            elif kind == "angles":
                plots.plot_angles(r, path, label + "angles of N and of the abstract rotation")
            elif kind == "generating":
                inputs = scenario_inputs(key, quick)
                plots.plot_generating(
                    inputs["s"],
                    inputs["q_generating"],
                    sc.moving,
                    path,
                    label + "generating joint motion (nominal model)",
                )
            elif kind == "eigenvalues" and eigen is not None:
                plots.plot_eigenvalues(
                    r.s, eigen[0], eigen[1], path, label + "min / max Re λ(J̆ᵀ J)"
                )
            names[key].append(name)
        rivals = {lab: by[(key, lab)] for lab in COMPARED if (key, lab) in by}
        name = f"comparison_{key}_position.png"
        plots.plot_comparison(rivals, out / name, f"{key}: position error of each solver")
        names[key].append(name)
    for key in STUDIES:
        runs = {lab: by[(key, lab)] for lab in RIVALS if (key, lab) in by}
        if not runs:
            continue
        exact = arms(key)[1]
        inputs = scenario_inputs(key, quick)
        sig = np.array([sigma6(exact, q) for q in inputs["q_generating"]])
        stem = f"comparison_{key.replace('-', '_')}"
        title = "6-DoF arm" if key == SINGULAR else "redundant 8-DoF arm"
        names[key] = [
            plots.plot_joint_steps(
                runs,
                sig,
                out / f"{stem}_joint_steps.png",
                f"Singularity study ({title}): joint steps",
            ).name,
            plots.plot_comparison(
                runs, out / f"{stem}_position.png", f"Singularity study ({title}): position error"
            ).name,
        ]
    return names


def load_results(out: str | Path, quick: bool = False) -> dict[RunSpec, TrackResult]:
    """The saved runs of an earlier :func:`reproduce_paper` in ``out``.

    Raises:
        ResultFileError: A run is missing (the message names how many and the first) or
            unreadable, or was saved from a run of the other length (``--quick`` or not).
    """
    results = {}
    missing = []
    for spec in all_specs(quick):
        path = Path(out) / "results" / f"{spec.name}.npz"
        if not path.exists():
            missing.append(path.name)
            continue
        results[spec] = TrackResult.load(path)
        if bool(results[spec].meta.get("quick", quick)) != quick:
            raise ResultFileError(
                f"{path.name} was saved by a {'quick' if not quick else 'full'} run; "
                f"rerun without --reuse or {'drop' if not quick else 'add'} --quick"
            )
    if missing:
        raise ResultFileError(
            f"{len(missing)} saved runs missing in {str(Path(out) / 'results')!r} "
            f"(first: {missing[0]}); run `fpik paper --out {out}` first"
        )
    return results


def reproduce_paper(
    out: str | Path,
    *,
    quick: bool = False,
    progress: bool = True,
    workers: int | None = None,
    html: bool = True,
    command: str = "fpik paper",
    reuse: bool = False,
) -> PaperOutputs:
    """Runs Section 4 and the comparison, writes figures, results, pages and the report.

    Args:
        out: Output directory (created).
        quick: Short trajectories (every figure still written; for tests and smoke checks).
        progress: tqdm progress bar over the runs.
        workers: Processes (default: the machine's cores).
        html: Write a standalone meshcat page per paper scenario (if visualization is available).
        command: The command line quoted in the report.
        reuse: Do not run: load ``out/results/*.npz`` from an earlier run and rebuild the
            figures, pages and report from them.

    Returns:
        The paths written.

    Raises:
        ResultFileError: With ``reuse``, a saved run that is missing or unreadable.
    """
    t0 = time.perf_counter()
    out = Path(out)
    (out / "results").mkdir(parents=True, exist_ok=True)
    outputs = PaperOutputs(out=out, report=out / "report.md")
    if reuse:
        results = load_results(out, quick)
        outputs.results = [out / "results" / f"{spec.name}.npz" for spec in results]
    else:
        results = run_all(all_specs(quick), workers=workers, progress=progress)
        for spec, r in results.items():
            outputs.results.append(r.save(out / "results" / f"{spec.name}.npz"))
    s5 = results.get(RunSpec("S5", "fpi", quick))
    eigen = eigenvalue_range(s5) if s5 is not None else None
    names = write_figures(results, out, eigen, quick)
    outputs.figures = [out / n for group in names.values() for n in group]
    if html:
        outputs.pages = write_pages(results, out / "pages")
    outputs.wall_time = time.perf_counter() - t0
    header: dict[str, Any] = {
        "date": _dt.date.today().isoformat(),
        "machine": machine(),
        "command": command,
        "versions": _versions(),
        "grid_points": len(next(iter(results.values())).s),
        "quick": quick,
        "wall_time": outputs.wall_time,
    }
    text = report.render(results, eigen=eigen, figures=names, header=header)
    section, figure = noise.paper_section(out, quick=quick, workers=workers or default_workers())
    text, outputs.figures = text + "\n" + section, [*outputs.figures, out / figure]
    atomic.write_text(outputs.report, text)
    return outputs


def write_pages(results: dict[RunSpec, TrackResult], directory: Path) -> list[Path]:
    """One standalone meshcat page per scenario (its paper-FPI run)."""
    from fpik_pin import viz

    directory.mkdir(parents=True, exist_ok=True)
    pages = []
    for spec, r in results.items():
        if spec.label == "fpi":
            nominal, exact = arms(spec.scenario)
            pages.append(
                viz.write_html(r, nominal, directory / f"{spec.scenario}.html", real_robot=exact)
            )
    return pages


def summary_markdown(out: str | Path, quick: bool = False) -> str:
    """The main comparison table and the verdict on each claim of Section 4, as markdown.

    Args:
        out: The output directory of a :func:`reproduce_paper` run (its ``results/`` are read;
            missing runs are left out of the table).
        quick: Read the runs of a ``--quick`` reproduction.

    Returns:
        Two markdown tables, separated by a blank line.

    Raises:
        ResultFileError: The paper FPI run of S5 (the claims' eigenvalue range) is missing.
    """
    results = {}
    for spec in all_specs(quick):
        path = Path(out) / "results" / f"{spec.name}.npz"
        if path.exists():
            results[spec] = TrackResult.load(path)
    s5 = results.get(RunSpec("S5", "fpi", quick))
    if s5 is None:
        raise ResultFileError(f"no saved S5 fpi run in {str(Path(out) / 'results')!r}")
    claims = report.claims(results, eigenvalue_range(s5))
    return "\n".join(
        [
            report.main_table(results),
            "",
            "| claim of Section 4 | verdict |",
            "|---|---|",
            *[f"| {c.text} | {c.verdict} |" for c in claims],
        ]
    )


__all__ = [
    "COMPARED",
    "PaperOutputs",
    "all_specs",
    "load_results",
    "machine",
    "reproduce_paper",
    "summary_markdown",
    "write_figures",
]
