"""Running the comparison: every scenario with the paper's FPI and each rival.

A run is named by a :class:`RunSpec` (scenario key + rival label) and is self-contained, so
runs can go to a process pool: each worker builds the paper arms itself.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterable
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.exceptions import ParameterError
from fpik_pin.experiments.scenarios import SCENARIOS, scenario
from fpik_pin.experiments.singularity import (
    Q_FOLD_8DOF,
    Q_SINGULAR_8DOF,
    ROW_PATH_SPAN,
    crossing_weights,
    row_space_path,
    singular_arms,
    singular_trajectory,
)
from fpik_pin.paper_arms import paper_arm
from fpik_pin.plant import ModelPlant
from fpik_pin.progress import progress_bar
from fpik_pin.robot import Robot
from fpik_pin.solvers import SecantSolver, Solver, make_solver
from fpik_pin.tracking import PAPER_SCHEDULE, TrackResult, track, track_open_loop

#: Keys of the singularity studies (not the paper's): the locked 6-DoF arm through its singular
#: pose; the redundant 8-DoF arm along a straight joint path through one of its singular poses;
#: and two paths that a solver stepping in row(J̆) takes itself (so it cannot steer around):
#: through that singular pose, and through a model-mismatch fold.
SINGULAR = "singular"
SINGULAR_8DOF = "singular-8dof"
SINGULAR_8DOF_OWN = "singular-8dof-own"
FOLD_8DOF = "fold-8dof"
STUDIES = (SINGULAR, SINGULAR_8DOF, SINGULAR_8DOF_OWN, FOLD_8DOF)
#: The paper's driver commands whatever the solver proposes (the library's default clamps).
PAPER_JOINT_LIMITS = "ignore"

#: label -> (solver registry name, parameters). "fpi" is the paper's method with its defaults.
RIVALS: dict[str, tuple[str, dict[str, Any]]] = {
    "fpi": ("fpi", {}),
    "fpi-task": ("fpi", {"counter_rotation": "task"}),
    "fpi-off": ("fpi", {"counter_rotation": "off"}),
    "fpi-auto-R": ("fpi", {"R_a": "auto"}),
    "fpi-krylov": ("fpi-krylov", {}),
    "pinv": ("pinv", {}),
    "dls": ("dls", {}),
    "dls-adaptive": ("dls", {"adaptive": True}),
    "svd": ("svd", {}),
    "jt": ("jt", {}),
    "broyden": ("broyden", {}),
    "secant": ("secant", {}),
    "oracle": ("oracle", {}),
    "open-loop": ("open-loop", {}),
}

#: What each label is, for the report.
RIVAL_NOTES: dict[str, str] = {
    "fpi": "the paper's FPI, paper defaults (R_a = 100, λ_a = 5e-4, N in joint space)",
    "fpi-task": "FPI with the counter-rotation N in the 12-dim task space",
    "fpi-off": "FPI without counter-rotation",
    "fpi-auto-R": 'FPI with R_a = "auto" (equal-norm augmentation always holds)',
    "fpi-krylov": "our inversion-free improvement: 6 CGLS sweeps per measurement",
    "pinv": "pseudoinverse of the nominal Jacobian (eq. 2.3), measured feedback",
    "dls": "damped least squares, μ = 1e-4",
    "dls-adaptive": "DLS with the singular-value-dependent damping (Chiaverini 1997)",
    "svd": "truncated SVD, σ < 1e-2 dropped",
    "jt": "Jacobian transpose, gain 5e-4 (the FPI's first-order step without N)",
    "broyden": "Broyden rank-1 correction of the nominal Jacobian, DLS steps",
    "secant": "inversion-free: Kalman-filtered model error, CGLS steps, null-space probes",
    "oracle": "pseudoinverse of the EXACT Jacobian: the unreachable ideal",
    "open-loop": "pseudoinverse IK on the nominal model alone, no measurements",
}


#: What each label steps with, for the jump analysis: "nominal" (J̆), "exact" (J), "learned"
#: (a model the saved run does not record), "none" (no feedback). Unknown labels: "learned".
RIVAL_MODEL: dict[str, str] = {
    "fpi": "nominal",
    "fpi-task": "nominal",
    "fpi-off": "nominal",
    "fpi-auto-R": "nominal",
    "fpi-krylov": "nominal",
    "pinv": "nominal",
    "dls": "nominal",
    "dls-adaptive": "nominal",
    "svd": "nominal",
    "jt": "nominal",
    "broyden": "learned",
    "secant": "learned",
    "oracle": "exact",
    "open-loop": "none",
}


@dataclass(frozen=True)
class RunSpec:
    """One run of the comparison.

    Attributes:
        scenario: "S1" ... "S5" or :data:`SINGULAR`.
        label: A key of :data:`RIVALS`.
        quick: Short trajectory (tests and smoke checks).
    """

    scenario: str
    label: str
    quick: bool = False

    def __post_init__(self):
        if self.scenario not in (*SCENARIOS, *STUDIES):
            raise ParameterError(
                f'scenario "{self.scenario}" unknown; scenarios: {", ".join([*SCENARIOS, *STUDIES])}'
            )
        if self.label not in RIVALS:
            raise ParameterError(f'rival "{self.label}" unknown; rivals: {", ".join(RIVALS)}')

    @property
    def name(self) -> str:
        """File-name friendly id, e.g. ``S1_fpi``."""
        return f"{self.scenario}_{self.label}"


@functools.lru_cache(maxsize=2)
def cached_arm(variant: str) -> Robot:
    """The paper arm of a variant, built once per process."""
    return paper_arm(variant)


def arms(key: str) -> tuple[Robot, Robot]:
    """(nominal, exact) models of a scenario: the paper arms, or the locked 6-DoF pair."""
    if key == SINGULAR:
        return singular_arms()
    return cached_arm("nominal"), cached_arm("exact")


@functools.lru_cache(maxsize=8)
def _study_path(key: str, quick: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, q generating, targets) of a singularity study, built once per process."""
    nominal, exact = arms(key)
    s = SCENARIOS["S1"].grid(quick)
    if quick:  # keep the crossing inside the short grid
        s = s - s[len(s) // 2] + 0.5
    if key in (SINGULAR_8DOF_OWN, FOLD_8DOF):
        if not quick:
            lo, hi = ROW_PATH_SPAN
            s = s[(s > lo - 1e-9) & (s < hi + 1e-9)]
        q_mid = Q_SINGULAR_8DOF if key == SINGULAR_8DOF_OWN else Q_FOLD_8DOF
        q = row_space_path(nominal, q_mid, crossing_weights(), s)
        targets = np.array([exact.pose12(qk) for qk in q])
    else:
        q_sing = Q_SINGULAR_8DOF if key == SINGULAR_8DOF else None
        q, targets = singular_trajectory(exact, s, q_sing)
    return s, q, targets


def scenario_inputs(key: str, quick: bool = False) -> dict[str, Any]:
    """s, targets, q0, generating q, F, W of a scenario (paper or singular)."""
    if key in STUDIES:
        s, q, targets = (a.copy() for a in _study_path(key, quick))
        return {
            "s": s,
            "targets": targets,
            "q0": q[0].copy(),
            "q_generating": q,
            "F": None,
            "W": None,
        }
    sc = scenario(key)
    s, q, targets = sc.trajectory(arms(key)[0], quick)
    return {"s": s, "targets": targets, "q0": q[0].copy(), "q_generating": q, "F": sc.F, "W": sc.W}


def make_rival(label: str, plant: ModelPlant, F: Any = None, W: Any = None) -> Solver | None:
    """The solver of a rival label (None for the open-loop answer, which is not a solver)."""
    name, params = RIVALS[label]
    if name == "open-loop":
        return None
    if name == "secant":  # its noise level defaults to the plant's
        return SecantSolver.from_plant(plant, F=F, W=W, **params)
    return make_solver(name, plant=plant, F=F, W=W, **params)


def run_one(spec: RunSpec) -> TrackResult:
    """Runs one spec and returns its result (``meta`` holds scenario and label)."""
    import warnings

    inputs = scenario_inputs(spec.scenario, spec.quick)
    nominal, exact = arms(spec.scenario)
    plant = ModelPlant(exact)
    solver = make_rival(spec.label, plant, inputs["F"], inputs["W"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if solver is None:
            result = track_open_loop(
                nominal,
                plant,
                inputs["targets"],
                inputs["q0"],
                None,
                PAPER_SCHEDULE,
                s=inputs["s"],
                joint_limits=PAPER_JOINT_LIMITS,
            )
        else:
            result = track(
                nominal,
                plant,
                inputs["targets"],
                inputs["q0"],
                solver,
                PAPER_SCHEDULE,
                s=inputs["s"],
                joint_limits=PAPER_JOINT_LIMITS,
            )
    result.meta.update({"scenario": spec.scenario, "label": spec.label, "quick": spec.quick})
    return result


def default_workers() -> int:
    """Processes for the comparison: the machine's cores, at most 8."""
    return max(1, min(8, os.cpu_count() or 1))


def run_all(
    specs: Iterable[RunSpec],
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    progress: bool = False,
) -> dict[RunSpec, TrackResult]:
    """Runs specs, in parallel on ``executor`` (default: a process pool of ``workers``).

    Results do not depend on the executor: each run is deterministic and independent.
    """
    specs = list(specs)
    bar = None
    if progress:
        bar = progress_bar(total=len(specs), desc="fpik paper", unit="run")
    results: dict[RunSpec, TrackResult] = {}
    workers = default_workers() if workers is None else checks.whole("workers", workers, 1)
    if executor is None and workers == 1:
        for spec in specs:
            results[spec] = run_one(spec)
            if bar is not None:
                bar.update(1)
    else:
        own = executor is None
        pool = executor or ProcessPoolExecutor(max_workers=workers)
        try:
            futures = {pool.submit(run_one, spec): spec for spec in specs}
            from concurrent.futures import as_completed

            for future in as_completed(futures):
                results[futures[future]] = future.result()
                if bar is not None:
                    bar.update(1)
        finally:
            if own:
                pool.shutdown()
    if bar is not None:
        bar.close()
    return {spec: results[spec] for spec in specs}


def eigenvalue_range(result: TrackResult) -> tuple[np.ndarray, np.ndarray]:
    """Min and max real part of eig(J̆ᵀ(q) J(q)) along a run (Fig. 19).

    J, the exact arm's Jacobian, is used here as a diagnostic only; no solver sees it.
    """
    nominal, exact = cached_arm("nominal"), cached_arm("exact")
    lo, hi = [], []
    for q in result.q:
        ev = np.linalg.eigvals(nominal.jacobian12(q).T @ exact.jacobian12(q)).real
        lo.append(ev.min())
        hi.append(ev.max())
    return np.array(lo), np.array(hi)


__all__ = [
    "FOLD_8DOF",
    "RIVALS",
    "RIVAL_MODEL",
    "RIVAL_NOTES",
    "SINGULAR",
    "SINGULAR_8DOF",
    "SINGULAR_8DOF_OWN",
    "STUDIES",
    "RunSpec",
    "cached_arm",
    "default_workers",
    "eigenvalue_range",
    "make_rival",
    "run_all",
    "run_one",
    "scenario_inputs",
]
