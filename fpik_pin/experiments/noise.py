"""The noise study: every solver on every run, noise-free and under sensor noise, TRUE errors.

Cases: the paper's S1-S5, both singularity studies (:mod:`fpik_pin.experiments.runs`) and two
arms of example-robot-data (panda, ur5) against a perturbed exact twin
(:func:`fpik_pin.perturb.perturbed_twin`, seed :data:`TWIN_SEED`) along a smooth joint path of
the twin (so every target is reachable). Each case runs with a noise-free
:class:`~fpik_pin.plant.ModelPlant` and with noise σ (position [m] and rotation [rad]) of each
level; every solver of a (case, σ) cell sees the same noise stream.

What is measured, after the first :data:`~fpik_pin.metrics.SETTLING_POINTS` grid points:

* the *measured* error the driver reports (target vs the reading: it contains the noise) and
  the *true* error (target vs the exact model's pose at the recorded q: what the tool does);
* the peak joint step between grid points and the joint travel (max |q - q0|), each also as
  a ratio to the oracle's on the same path, noise and seed;
* ``run_warnings`` and the status;
* for the solvers that take a ``probe_seed`` (``secant``), the spread over probe seeds.

Everything is seeded: the same arguments give the same numbers.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from fpik_pin.atomic import atomic_path
from fpik_pin.exceptions import ParameterError
from fpik_pin.experiments.runs import STUDIES, arms, scenario_inputs
from fpik_pin.experiments.scenarios import SCENARIOS
from fpik_pin.metrics import SETTLING_POINTS, summary
from fpik_pin.plant import ModelPlant
from fpik_pin.pose import orientation_error, position_error
from fpik_pin.progress import progress_bar
from fpik_pin.robot import Robot
from fpik_pin.solvers import SOLVERS, SecantSolver, Solver, make_solver
from fpik_pin.tracking import PAPER_SCHEDULE, track

#: Noise levels of the issue's goals [m and rad].
LEVELS = (1e-6, 1e-5, 1e-4)
#: Arms of example-robot-data run against a perturbed twin.
TWINS = ("panda", "ur5")
#: Every case of the study.
CASES = (*SCENARIOS, *STUDIES, *TWINS)
#: Seed of the twins' perturbation and of their joint paths.
TWIN_SEED = 0
#: Grid points of a twin's path (quick: 60).
TWIN_POINTS = 300
#: Joint travel along a twin's path [rad] (along a seeded unit direction).
TWIN_AMPLITUDE = 0.6
#: Solvers compared by default: the new one, the unreachable ideal and the inversion rival.
DEFAULT_SOLVERS = ("secant", "oracle", "pinv")


@functools.lru_cache(maxsize=4)
def _twin(name: str) -> tuple[Robot, Robot]:
    from fpik_pin.perturb import perturbed_twin

    nominal = Robot.from_example_robot_data(name)
    exact, _ = perturbed_twin(nominal, np.random.default_rng(TWIN_SEED), label=":noise-study")
    return nominal, exact


def case_inputs(key: str, quick: bool = False) -> dict:
    """nominal, exact, s, targets, q0, F, W of a case."""
    if key in TWINS:
        nominal, exact = _twin(key)
        K = 60 if quick else TWIN_POINTS
        s = np.linspace(0.0, 1.0, K)
        d = np.random.default_rng(TWIN_SEED).normal(size=nominal.nq)
        d /= np.sqrt(d @ d)
        q0 = nominal.middle_configuration()
        q = q0[None, :] + (TWIN_AMPLITUDE * 0.5 * (1.0 - np.cos(np.pi * s)))[:, None] * d
        targets = np.array([exact.pose12(qk) for qk in q])
        return {"nominal": nominal, "exact": exact, "s": s, "targets": targets, "q0": q0,
                "F": None, "W": None}  # fmt: skip
    if key not in CASES:
        raise ParameterError(f'case "{key}" unknown; cases: {", ".join(CASES)}')
    inputs = scenario_inputs(key, quick)
    nominal, exact = arms(key)
    return {**inputs, "nominal": nominal, "exact": exact}


def _solver(name: str, plant: ModelPlant, F, W, probe_seed: int) -> Solver:
    if name == SecantSolver.name:
        return SecantSolver.from_plant(plant, F=F, W=W, probe_seed=probe_seed)
    return make_solver(name, plant=plant, F=F, W=W)


@dataclass(frozen=True)
class CaseRun:
    """The numbers of one run (see the module docstring); errors are RMS after settling."""

    case: str
    solver: str
    sigma: float
    probe_seed: int
    status: str
    position_rms: float
    orientation_rms: float
    true_position_rms: float
    true_orientation_rms: float
    peak_joint_step: float
    joint_travel: float
    warnings: int
    probes: int


def run_case(
    key: str,
    solver: str,
    sigma: float = 0.0,
    *,
    probe_seed: int = 0,
    quick: bool = False,
) -> CaseRun:
    """One run of a case; the noise stream depends only on (case, σ).

    Every solver with a compiled twin runs it, noisy plants included (the compiled lane draws
    the plant's noise ahead: :meth:`~fpik_pin.plant.ModelPlant.draw_noise`).
    """
    inp = case_inputs(key, quick)
    rng = None
    if sigma > 0:
        rng = np.random.default_rng([CASES.index(key), round(-np.log10(sigma) * 100)])
    plant = ModelPlant(inp["exact"], sigma, sigma, rng=rng)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = track(
            inp["nominal"],
            plant,
            inp["targets"],
            inp["q0"],
            _solver(solver, plant, inp["F"], inp["W"], probe_seed),
            PAPER_SCHEDULE,
            s=inp["s"],
        )
    sm = summary(r)
    done = len(r.q)
    nan = float("nan")
    tp = to = np.full(1, nan)
    if done > SETTLING_POINTS:
        true = np.array([inp["exact"].pose12(q) for q in r.q[SETTLING_POINTS:]])
        tp = position_error(inp["targets"][SETTLING_POINTS:done], true)
        to = orientation_error(inp["targets"][SETTLING_POINTS:done], true)
    probe = r.diagnostics.get("probe")
    return CaseRun(
        case=key,
        solver=solver,
        sigma=float(sigma),
        probe_seed=int(probe_seed),
        status=r.status if done == len(inp["targets"]) else f"{r.status} ({done} points)",
        position_rms=sm["position_rms"],
        orientation_rms=sm["orientation_rms"],
        true_position_rms=float(np.sqrt(np.mean(tp**2))),
        true_orientation_rms=float(np.sqrt(np.mean(to**2))),
        peak_joint_step=sm["peak_joint_step"],
        joint_travel=sm["joint_travel"],
        warnings=len(r.warnings),
        probes=0 if probe is None else int(np.sum(probe > 0)),
    )


def study_jobs(
    cases: Sequence[str] = CASES,
    levels: Sequence[float] = LEVELS,
    solvers: Sequence[str] = DEFAULT_SOLVERS,
    *,
    probe_seeds: Iterable[int] = (0,),
    quick: bool = False,
) -> list[tuple]:
    """The (case, solver, σ, probe seed, quick) jobs of :func:`noise_study`, in its order.

    Raises:
        ParameterError: An unknown case or solver, or a level that is not > 0.
    """
    unknown = [c for c in cases if c not in CASES] + [s for s in solvers if s not in SOLVERS]
    if unknown:
        raise ParameterError(
            f"unknown case or solver {', '.join(unknown)}; cases: {', '.join(CASES)}; "
            f"solvers: {', '.join(SOLVERS)}"
        )
    if not all(np.isfinite(v) and v > 0 for v in levels):
        raise ParameterError(f"noise levels must be finite numbers > 0, got {list(levels)}")
    seeds = list(probe_seeds)
    return [
        (key, name, float(sigma), seed, quick)
        for key in cases
        for sigma in (0.0, *levels)
        for name in solvers
        for seed in (seeds if name == SecantSolver.name else seeds[:1])
    ]


def run_job(job: tuple) -> CaseRun:
    """One job of :func:`study_jobs`."""
    key, solver, sigma, seed, quick = job
    return run_case(key, solver, sigma, probe_seed=seed, quick=quick)


def noise_study(
    cases: Sequence[str] = CASES,
    levels: Sequence[float] = LEVELS,
    solvers: Sequence[str] = DEFAULT_SOLVERS,
    *,
    probe_seeds: Iterable[int] = (0,),
    quick: bool = False,
    executor: Executor | None = None,
    workers: int = 1,
    progress: bool = False,
) -> list[CaseRun]:
    """Every (case, σ ∈ {0} ∪ levels, solver) run; the secant once per probe seed.

    Raises:
        ParameterError: An unknown case or solver, or a level that is not > 0.
    """
    jobs = study_jobs(cases, levels, solvers, probe_seeds=probe_seeds, quick=quick)
    bar = None
    if progress:
        bar = progress_bar(total=len(jobs), desc="noise study", unit="run")
    out = []
    if executor is None and workers <= 1:
        for job in jobs:
            out.append(run_job(job))
            if bar is not None:
                bar.update(1)
    else:
        pool = executor or ProcessPoolExecutor(max_workers=workers)
        try:
            for r in pool.map(run_job, jobs):
                out.append(r)
                if bar is not None:
                    bar.update(1)
        finally:
            if executor is None:
                pool.shutdown()
    if bar is not None:
        bar.close()
    return out


def _cell(runs: list[CaseRun], key: str, solver: str, sigma: float) -> list[CaseRun]:
    return [r for r in runs if r.case == key and r.solver == solver and r.sigma == sigma]


def _spread(values: list[float], fmt: str = "{:.2g}") -> str:
    arr = np.asarray(values, dtype=float)
    if not np.any(np.isfinite(arr)):  # e.g. a run that stopped before settling
        return "nan"
    if arr.size == 1 or np.nanmin(arr) == np.nanmax(arr):
        return fmt.format(float(np.nanmedian(arr)))
    return f"{fmt.format(float(np.nanmedian(arr)))} [{fmt.format(float(np.nanmin(arr)))}, " + (
        f"{fmt.format(float(np.nanmax(arr)))}]"
    )


def goal_table(runs: list[CaseRun], solver: str = SecantSolver.name) -> str:
    """Markdown: per case and σ, ``solver``'s numbers against the oracle's and pinv's.

    Errors are RMS after settling; under noise they are also given in units of σ. A cell with
    several probe seeds shows the median and [min, max].
    """
    lines = [
        "| case | σ | meas. pos. RMS [m] | TRUE pos. RMS [m] (/σ) | TRUE ori. RMS [rad] | "
        "oracle TRUE pos. /σ | pinv TRUE pos. /σ | peak step [rad] (/oracle) | "
        "travel [rad] (/oracle) | warnings | probes |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    keys = list(dict.fromkeys(r.case for r in runs))
    sigmas = sorted({r.sigma for r in runs})
    for key in keys:
        for sigma in sigmas:
            mine = _cell(runs, key, solver, sigma)
            if not mine:
                continue
            oracle = _cell(runs, key, "oracle", sigma)
            pinv = _cell(runs, key, "pinv", sigma)
            o = oracle[0] if oracle else None
            scale = sigma if sigma > 0 else 1.0

            def rel(attr: str, o=o, mine=mine) -> str:
                if o is None:
                    return ""
                return " (" + _spread([getattr(m, attr) / getattr(o, attr) for m in mine]) + ")"

            tp = [m.true_position_rms for m in mine]
            tp_txt = _spread(tp) + (f" ({_spread([v / scale for v in tp])})" if sigma else "")
            bad = [m.status for m in mine if m.status != "ok"]
            lines.append(
                f"| {key} | {sigma:g} | {_spread([m.position_rms for m in mine])} | {tp_txt} | "
                f"{_spread([m.true_orientation_rms for m in mine])} | "
                f"{_spread([p.true_position_rms / scale for p in oracle]) if oracle and sigma else ''} | "
                f"{_spread([p.true_position_rms / scale for p in pinv]) if pinv and sigma else ''} | "
                f"{_spread([m.peak_joint_step for m in mine])}{rel('peak_joint_step')} | "
                f"{_spread([m.joint_travel for m in mine])}{rel('joint_travel')} | "
                f"{max(m.warnings for m in mine)}{' ' + bad[0] if bad else ''} | "
                f"{_spread([m.probes for m in mine], '{:.0f}')} |"
            )
    return "\n".join(lines)


#: Line styles per solver, so that equal curves stay distinguishable.
_STYLES = ("o-", "s--", "^-.", "v:", "D-", "x--", "P-.", "*:", "h-", "<--", ">-.", "p:")


def noise_figure(runs: list[CaseRun], path=None):
    """TRUE steady-state position RMS vs σ, one panel per case, one line per solver (log-log).

    Returns:
        The matplotlib Figure (also written as PNG to ``path`` when given).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    keys = list(dict.fromkeys(r.case for r in runs))
    solvers = list(dict.fromkeys(r.solver for r in runs))
    sigmas = sorted({r.sigma for r in runs if r.sigma > 0})
    cols = min(3, len(keys))
    rows = -(-len(keys) // cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(5.2 * cols, 4.0 * rows), dpi=110, squeeze=False, sharex=True
    )
    for ax, key in zip(axes.flat, keys, strict=False):
        for i, name in enumerate(solvers):
            ys = []
            for sigma in sigmas:
                cell = _cell(runs, key, name, sigma)
                ys.append(np.median([c.true_position_rms for c in cell]) if cell else np.nan)
            ax.loglog(sigmas, ys, _STYLES[i % len(_STYLES)], label=name, markersize=5)
        ax.loglog(sigmas, 2.5 * np.asarray(sigmas), "k:", linewidth=1, label="goal 2.5σ")
        ax.set_title(key)
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylabel("TRUE position RMS [m]")
        ax.set_xlabel("sensor noise σ [m and rad]")
    for ax in list(axes.flat)[len(keys) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, ncol=2, loc="upper left")
    fig.suptitle("Steady-state TRUE position error (exact model at the recorded q) vs noise")
    fig.tight_layout()
    if path is not None:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
    plt.close(fig)
    return fig


def solver_table(runs: list[CaseRun]) -> str:
    """Markdown: solvers × (case, σ): TRUE steady-state position RMS in units of σ."""
    keys = list(dict.fromkeys(r.case for r in runs))
    solvers = list(dict.fromkeys(r.solver for r in runs))
    sigmas = sorted({r.sigma for r in runs if r.sigma > 0})
    cols = [(k, sg) for k in keys for sg in sigmas]
    lines = [
        "| solver | " + " | ".join(f"{k} σ={sg:g}" for k, sg in cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    for name in solvers:
        cells = []
        for key, sigma in cols:
            cell = _cell(runs, key, name, sigma)
            if not cell:
                cells.append("")
                continue
            value = np.median([c.true_position_rms for c in cell]) / sigma
            bad = any(c.status != "ok" or c.warnings for c in cell)
            cells.append(f"{value:.3g}{' (!)' if bad else ''}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: The paper section's cases (quick: S1 alone, one level).
SECTION_CASES = ("S1", "singular-8dof", "panda")


def section_jobs(quick: bool = False) -> list[tuple]:
    """The jobs of the ``fpik paper`` noise section (:func:`run_job` each)."""
    cases, levels = (("S1",), (1e-5,)) if quick else (SECTION_CASES, LEVELS)
    return study_jobs(cases, levels, tuple(SOLVERS), quick=quick)


def section_text(runs: list[CaseRun], out) -> tuple[str, str]:
    """The ``fpik paper`` noise section from its runs (in :func:`section_jobs` order).

    Returns:
        (markdown of the section, the figure's file name, written in ``out``).
    """
    cases = list(dict.fromkeys(r.case for r in runs))
    name = "noise_true_error.png"
    noise_figure(runs, Path(out) / name)
    text = "\n".join(
        [
            "## Sensor noise: TRUE error of every solver",
            "",
            f"ModelPlant noise σ on position [m] and rotation [rad]; cases {', '.join(cases)}. "
            "Each cell: steady-state TRUE position RMS (exact model at the recorded q vs the "
            "target) divided by σ; (!) marks a run with warnings or that stopped. The issue's "
            "goal for the secant solver is ≤ 2.5.",
            "",
            solver_table(runs),
            "",
            f"![TRUE error vs noise]({name})",
            "",
        ]
    )
    return text, name


def paper_section(out, *, quick: bool = False, workers: int = 1) -> tuple[str, str]:
    """Runs every solver for the ``fpik paper`` noise section.

    Returns:
        (markdown of the section, the figure's file name written in ``out``).
    """
    jobs = section_jobs(quick)
    if workers <= 1:
        runs = [run_job(job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            runs = list(pool.map(run_job, jobs))
    return section_text(runs, out)


def to_records(runs: list[CaseRun]) -> list[dict]:
    """JSON-serializable rows."""
    return [asdict(r) for r in runs]


__all__ = [
    "CASES",
    "DEFAULT_SOLVERS",
    "LEVELS",
    "TWINS",
    "CaseRun",
    "case_inputs",
    "goal_table",
    "noise_figure",
    "noise_study",
    "paper_section",
    "run_case",
    "run_job",
    "section_jobs",
    "section_text",
    "solver_table",
    "study_jobs",
    "to_records",
]
