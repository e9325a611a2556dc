"""The calibration experiment's measurements (issue 15's goals), as functions of their setup.

Each function returns plain numbers (dicts, lists) so that the study's report and the
benchmark script quote the same measurements. Models are compared at
:data:`TEST_POSES` random configurations drawn within the joint limits with their own seed,
never the poses the calibration saw.
"""

from __future__ import annotations

import time
import warnings
import weakref
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from fpik_pin.calibration import CalibrationWarning, calibrate, excitation_poses
from fpik_pin.experiments.scenarios import Q_INI, scenario
from fpik_pin.metrics import summary
from fpik_pin.plant import ModelPlant
from fpik_pin.pose import orientation_error
from fpik_pin.robot import Robot
from fpik_pin.solvers import DampedLeastSquaresSolver, make_solver
from fpik_pin.tracking import PAPER_SCHEDULE, TrackResult, solve, track, track_open_loop

#: Random configurations at which a model is compared with the arm it should describe.
TEST_POSES = 1000
#: Seed of those configurations.
TEST_SEED = 424242
#: The solvers tracked with the calibrated model: the paper's FPI, the pseudoinverse, the best
#: adaptive solver of the comparison (Broyden: smallest S1-S5 errors without the exact model)
#: and open-loop IK.
TRACKING_SOLVERS = ("pinv", "fpi", "broyden", "open-loop")


def test_configurations(robot: Robot, count: int = TEST_POSES) -> np.ndarray:
    """The comparison configurations (seeded, within the joint limits), (count, nq)."""
    rng = np.random.default_rng(TEST_SEED)
    return np.array([robot.random_configuration(rng) for _ in range(count)])


def model_error(model: Robot, measure_fn, q: np.ndarray) -> dict[str, float]:
    """RMS and max position [m] and orientation [rad] error of ``model`` against a measurement.

    Args:
        model: The model (e.g. a calibration's ``robot()``).
        measure_fn: q -> pose12 of the real arm (e.g. ``exact.pose12``, ``plant.measure``).
        q: Configurations (N, nq).
    """
    a = np.array([model.pose12(qk) for qk in q])
    b = np.array([measure_fn(qk) for qk in q])
    pe = np.linalg.norm(a[:, 9:] - b[:, 9:], axis=1)
    oe = orientation_error(a, b)
    return {
        "position_rms": float(np.sqrt(np.mean(pe**2))),
        "position_max": float(pe.max()),
        "orientation_rms": float(np.sqrt(np.mean(oe**2))),
        "orientation_max": float(oe.max()),
    }


def _quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        return fn(*args, **kwargs)


#: Designs already made, per robot: (n, method, measure, params, seed) -> q. Equal noise levels
#: in m and rad weigh the rows alike whatever σ is, so every σ of a study shares one design.
_DESIGNS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _excitation(nominal: Robot, n: int, method: str, measure: str, params: str, seed: int):
    if method == "random":
        return excitation_poses(nominal, n, rng=np.random.default_rng(seed))
    designs = _DESIGNS.setdefault(nominal, {})
    key = (n, method, measure, params, seed)
    if key not in designs:
        designs[key] = excitation_poses(
            nominal, n, method, rng=np.random.default_rng(seed), measure=measure, params=params
        )
    return designs[key]


def simulated_calibration(
    nominal: Robot,
    exact: Robot,
    *,
    n: int,
    sigma: float,
    seed: int,
    method: str = "random",
    measure: str = "pose",
    params: str = "placements,tool",
    test_q: np.ndarray | None = None,
    **options: Any,
) -> dict[str, Any]:
    """Calibrates from n excitation poses measured on ``exact`` with noise σ (m and rad).

    ``options`` go to :func:`~fpik_pin.calibrate` (e.g. ``prior``).

    Returns:
        The model error against ``exact`` at the test configurations (also divided by σ),
        the rank, the condition number, the wall time, the result itself (``result``) and
        its data (``q``, ``measured``).
    """
    q = _excitation(nominal, n, method, measure, params, seed)
    plant = ModelPlant(exact, sigma, sigma, rng=np.random.default_rng(seed + 1000))
    X = (
        np.array([plant.measure(qk) for qk in q])
        if sigma > 0
        else np.array([exact.pose12(qk) for qk in q])
    )
    t0 = time.perf_counter()
    result = _quiet(
        calibrate,
        nominal,
        q,
        X,
        measure=measure,
        params=params,
        sigma_position=sigma if sigma > 0 else 1e-4,
        sigma_rotation=sigma if sigma > 0 else 1e-4,
        **options,
    )
    wall = time.perf_counter() - t0
    q_test = test_q if test_q is not None else test_configurations(nominal)
    err = model_error(result.robot(), exact.pose12, q_test)
    out: dict[str, Any] = {
        "n": n,
        "sigma": sigma,
        "seed": seed,
        "method": method,
        "measure": measure,
        "rank": result.rank,
        "structural_rank": result.structural_rank,
        "condition": result.condition,
        "wall_time": wall,
        "calibrate_time": result.wall_time,
        **err,
        "result": result,
        "q": q,
        "measured": X,
    }
    if sigma > 0:
        out["position_rms_sigma"] = err["position_rms"] / sigma
        out["position_max_sigma"] = err["position_max"] / sigma
        out["orientation_rms_sigma"] = err["orientation_rms"] / sigma
    return out


def noise_study(
    nominal: Robot,
    exact: Robot,
    *,
    sigmas: Sequence[float],
    cases: Iterable[tuple[str, int, str]],
    seeds: Sequence[int],
    keep: bool = False,
) -> list[dict[str, Any]]:
    """The error-vs-noise measurements: every (method, n, measure) case, σ and seed.

    ``keep``: each row keeps its ``result``, ``q`` and ``measured`` (else dropped).
    """
    q_test = test_configurations(nominal)
    rows = []
    for method, n, measure in cases:
        for sigma in sigmas:
            for seed in seeds:
                row = simulated_calibration(
                    nominal,
                    exact,
                    n=n,
                    sigma=sigma,
                    seed=seed,
                    method=method,
                    measure=measure,
                    test_q=q_test,
                )
                if not keep:
                    for key in ("result", "q", "measured"):
                        row.pop(key)
                rows.append(row)
    return rows


def worst(rows: list[dict[str, Any]], key: str, **match: Any) -> float:
    """The largest ``key`` among the rows that match every ``match`` item."""
    values = [r[key] for r in rows if all(r.get(k) == v for k, v in match.items())]
    return max(values) if values else float("nan")


# ------------------------------------------------------------------------ tracking
def ik_start(model: Robot, target: np.ndarray, q_guess: np.ndarray) -> np.ndarray:
    """Point IK of ``target`` on ``model`` alone (no real arm), from ``q_guess``."""
    res = solve(
        model,
        ModelPlant(model),
        target,
        q_guess,
        DampedLeastSquaresSolver(mu=1e-9),
        tol_position=1e-12,
        tol_orientation=1e-12,
        max_iter=500,
    )
    return res.q


def track_with(
    model: Robot,
    plant,
    targets: np.ndarray,
    q0: np.ndarray,
    solver: str,
    *,
    s: np.ndarray | None = None,
    record: bool = False,
) -> TrackResult:
    """One tracking run with ``model`` as the solver's model (``open-loop``: no feedback)."""
    if solver == "open-loop":
        return track_open_loop(model, plant, targets, q0, s=s)
    kwargs: dict[str, Any] = {"s": s}
    if record:
        kwargs["record"] = "iterations"
    return track(model, plant, targets, q0, make_solver(solver), PAPER_SCHEDULE, **kwargs)


def tracking_study(
    nominal: Robot,
    calibrated: Robot,
    plant,
    keys: Sequence[str] = ("S1", "S4"),
    *,
    quick: bool = False,
    solvers: Sequence[str] = TRACKING_SOLVERS,
    exact: Robot | None = None,
) -> list[dict[str, Any]]:
    """Paper scenarios tracked with the nominal and with the calibrated model.

    The nominal runs start at the paper's q_ini; the calibrated runs start at the calibrated
    model's IK of the first target (the FPI is lag-limited: a start on the trajectory is what
    a calibrated model makes possible). With ``exact``, the FPI also runs with the exact model
    as its own model, from its IK: the lag floor no calibration can go below.
    """
    rows = []
    for key in keys:
        sc = scenario(key)
        s, _, targets = sc.trajectory(nominal, quick=quick)
        q0_cal = ik_start(calibrated, targets[0], Q_INI)
        for name in solvers:
            setups = [("nominal", nominal, Q_INI), ("calibrated", calibrated, q0_cal)]
            if exact is not None and name == "fpi":
                setups.append(("exact (lag floor)", exact, ik_start(exact, targets[0], Q_INI)))
            for label, model, q0 in setups:
                result = track_with(model, plant, targets, q0, name, s=s)
                m = summary(result)
                rows.append(
                    {
                        "scenario": key,
                        "solver": name,
                        "model": label,
                        "position_rms": m["position_rms"],
                        "position_max": m["position_max"],
                        "orientation_rms": m["orientation_rms"],
                        "final_position_error": m["final_position_error"],
                        "status": result.status,
                    }
                )
    return rows


__all__ = [
    "TEST_POSES",
    "TRACKING_SOLVERS",
    "ik_start",
    "model_error",
    "noise_study",
    "simulated_calibration",
    "test_configurations",
    "track_with",
    "tracking_study",
    "worst",
]
