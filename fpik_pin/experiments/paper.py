"""``fpik paper``: every result figure of Section 4, the saved runs and the report.

Outputs in the chosen directory:

* ``fig03_*.png`` ... ``fig19_*.png``: the paper's figures, numbered as in the paper;
* ``comparison_*.png``: our extra figures (all solvers on one plot, the singularity study);
* ``results/<scenario>_<solver>.npz``: every run's :class:`~fpik_pin.tracking.TrackResult`;
* ``pages/<scenario>.html``: standalone meshcat pages of the paper FPI runs (when available);
* ``report.md``: the tables and the verdict on each claim.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fpik_pin import atomic
from fpik_pin.exceptions import ResultFileError
from fpik_pin.experiments import noise, report, sections
from fpik_pin.experiments.machine import load_average, machine, versions
from fpik_pin.experiments.paper_figures import write_figures
from fpik_pin.experiments.runs import (
    RIVALS,
    STUDIES,
    RunSpec,
    arms,
    default_workers,
    eigenvalue_range,
    run_one,
)
from fpik_pin.experiments.scenarios import SCENARIOS
from fpik_pin.progress import progress_bar
from fpik_pin.solvers import SOLVERS, Solver
from fpik_pin.tracking import TrackResult


@dataclass
class PaperOutputs:
    """What :func:`reproduce_paper` wrote."""

    out: Path
    report: Path
    figures: list[Path] = field(default_factory=list)
    results: list[Path] = field(default_factory=list)
    pages: list[Path] = field(default_factory=list)
    wall_time: float = 0.0
    load: str = "n/a"  # load averages at the start and the end (the machine may be shared)
    timings: sections.Timings | None = None  # wall and CPU time per section


def all_specs(quick: bool = False) -> list[RunSpec]:
    """Every scenario (S1-S5 and the singularity study) with every rival."""
    return [RunSpec(key, label, quick) for key in (*SCENARIOS, *STUDIES) for label in RIVALS]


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

    The outputs replace an earlier run's in ``out`` as a whole (:func:`fpik_pin.atomic.output_set`):
    afterwards ``out`` holds this run's files and none of the earlier run's, and a run that
    fails or is interrupted leaves the earlier set as it was.

    Args:
        out: Output directory (created).
        quick: Short trajectories (every figure still written; for tests and smoke checks).
        progress: tqdm progress bar over the runs (on a terminal only).
        workers: Processes (default: the machine's cores, at most 8).
        html: Write a standalone meshcat page per paper scenario (if visualization is available).
        command: The command line quoted in the report.
        reuse: Do not run: load ``out/results/*.npz`` from an earlier run and rebuild the
            figures, pages and report from them.

    Returns:
        The paths written.

    Raises:
        ResultFileError: With ``reuse``, a saved run that is missing or unreadable.
        OutputError: ``out`` cannot hold the outputs.
    """
    final = Path(out)
    with atomic.output_set(final) as staged:
        outputs = _reproduce(staged, quick, progress, workers, html, command, reuse)
    moved = {name: final / Path(p).relative_to(staged.stage) for name, p in vars(outputs).items()
             if isinstance(p, Path)}  # fmt: skip
    lists = {name: [final / p.relative_to(staged.stage) for p in getattr(outputs, name)]
             for name in ("figures", "results", "pages")}  # fmt: skip
    return dataclasses.replace(outputs, **moved, **lists)


def _reproduce(staged, quick, progress, workers, html, command, reuse) -> PaperOutputs:
    """:func:`reproduce_paper` writing into the staging area ``staged``."""
    timings = sections.Timings()
    load = load_average()
    out, source = staged.stage, staged.directory
    (out / "results").mkdir(parents=True, exist_ok=True)
    outputs = PaperOutputs(out=out, report=out / "report.md")
    workers = workers or default_workers()
    # One pool for every job: the comparison runs, then the noise study's runs queued behind
    # them, so the cores stay busy while this process analyses the runs and queues the figures
    # and pages. Every job is deterministic and independent: the order changes no number.
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else sections.InlineExecutor()
    try:
        specs = all_specs(quick)
        noise_jobs = noise.section_jobs(quick)
        bar = _progress_bar(progress, (0 if reuse else len(specs)) + len(noise_jobs))
        runs = {}
        if reuse:
            results = timings.run("loading", load_results, source, quick)
            for spec in results:  # the saved runs stay as they are, in the new set
                staged.keep(f"results/{spec.name}.npz")
        else:
            runs = {
                spec: _submit(pool, bar, run_and_save, spec, out / "results")
                for spec in _heaviest_first(specs)
            }
        noise_futures = [_submit(pool, bar, noise.run_job, job) for job in noise_jobs]
        if not reuse:
            results = {spec: timings.collect("runs", runs[spec]) for spec in specs}
        outputs.results = [out / "results" / f"{spec.name}.npz" for spec in results]
        s5 = results.get(RunSpec("S5", "fpi", quick))
        eigen = timings.run("diagnostics", eigenvalue_range, s5) if s5 is not None else None
        studies = timings.run("diagnostics", report.analyse_studies, results)
        pages = [
            pool.submit(sections.timed, write_page, r, spec.scenario, _page_path(out, spec))
            for spec, r in results.items()
            if html and spec.label == "fpi"
        ]
        names = write_figures(results, out, eigen, quick, studies, pool, timings)
        outputs.figures = [out / n for group in names.values() for n in group]
        outputs.pages = [timings.collect("pages", f) for f in pages]
        noise_runs = [timings.collect("noise study", f) for f in noise_futures]
        if bar is not None:
            bar.close()
        section, figure = timings.run("figures", noise.section_text, noise_runs, out)
        outputs.figures.append(out / figure)
        body = timings.run(
            "report", report.render_body, results, eigen=eigen, figures=names, studies=studies
        )
    finally:
        pool.shutdown(cancel_futures=True)  # on an error, the queued jobs are dropped
    timings.finish()
    outputs.wall_time = timings.total_wall
    outputs.timings = timings
    header: dict[str, Any] = {
        "date": _dt.date.today().isoformat(),
        "machine": machine(),
        "command": command,
        "versions": versions(),
        "grid_points": len(next(iter(results.values())).s),
        "quick": quick,
        "wall_time": outputs.wall_time,
        "load": f"{load} at the start, {load_average()} at the end",
        "timing": f"{timings.line()}; {workers} worker process{'es' if workers > 1 else ''}",
    }
    outputs.load = header["load"]
    atomic.write_text(outputs.report, report.render_header(header) + body + "\n" + section)
    return outputs


def _page_path(out: Path, spec: RunSpec) -> Path:
    return out / "pages" / f"{spec.scenario}.html"


def run_and_save(spec: RunSpec, directory: Path) -> TrackResult:
    """Runs one spec and saves it as ``directory/<spec.name>.npz`` (in the worker)."""
    result = run_one(spec)
    result.save(Path(directory) / f"{spec.name}.npz")
    return result


def _heaviest_first(specs: list[RunSpec]) -> list[RunSpec]:
    """The runs without a compiled twin first: the longest jobs go first, the pool stays full."""
    return sorted(specs, key=lambda spec: RIVALS[spec.label][0] not in _GENERIC_LANE)


#: Solvers that run in the generic (numpy) lane in ``fpik paper`` (no compiled twin).
_GENERIC_LANE = frozenset(
    name for name, cls in SOLVERS.items() if cls.compiled_step is Solver.compiled_step
)


def _progress_bar(progress: bool, total: int):
    """A tqdm bar over ``total`` runs (None when not shown)."""
    if not progress or not total:
        return None
    return progress_bar(total=total, desc="fpik paper", unit="run")


def _submit(pool: Executor, bar, fn, *args):
    """``pool.submit(timed, fn, *args)``, advancing ``bar`` (if any) when it finishes."""
    future = pool.submit(sections.timed, fn, *args)
    if bar is not None:
        future.add_done_callback(lambda _: bar.update(1))
    return future


def write_page(result: TrackResult, key: str, path: Path) -> Path:
    """The standalone meshcat page of one run of scenario ``key``."""
    from fpik_pin import viz

    path.parent.mkdir(parents=True, exist_ok=True)
    nominal, exact = arms(key)
    return viz.write_html(result, nominal, path, real_robot=exact)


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
            "| claim of Section 4 | cause of the jumps | verdict |",
            "|---|---|---|",
            *[f"| {c.text} | {c.cause or '-'} | {c.verdict} |" for c in claims],
        ]
    )


__all__ = [
    "PaperOutputs",
    "all_specs",
    "load_results",
    "reproduce_paper",
    "summary_markdown",
]
