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

Its tables, figure and ``fpik paper`` section are :mod:`fpik_pin.experiments.noise_report`'s
(re-exported here).
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import asdict, dataclass

import numpy as np

from fpik_pin.exceptions import ParameterError
from fpik_pin.experiments.noise_report import goal_table, noise_figure, section_text, solver_table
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


#: The paper section's cases (quick: S1 alone, one level).
SECTION_CASES = ("S1", "singular-8dof", "panda")


def section_jobs(quick: bool = False) -> list[tuple]:
    """The jobs of the ``fpik paper`` noise section (:func:`run_job` each)."""
    cases, levels = (("S1",), (1e-5,)) if quick else (SECTION_CASES, LEVELS)
    return study_jobs(cases, levels, tuple(SOLVERS), quick=quick)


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
