"""The noise study: how tracking error grows with sensor noise, for a few solvers.

Scenario: the first ``points`` grid points of the paper's S1 (q1 generates the trajectory on the
nominal 8-DoF arm; :mod:`fpik_pin.experiments.scenarios`), tracked on the *exact* arm measured
through a :class:`~fpik_pin.plant.ModelPlant` whose readings carry Gaussian noise: position
noise of standard deviation σ [m] per axis and rotation noise of σ [rad] (R · exp([w]x),
w ~ N(0, σ² I)). The schedule is the paper's (60 iterations at the first 10 grid points, then 10).

What is measured, over the settled second half of the grid:

* the *true* error: target vs the exact arm's pose at the q the solver settled on (what the
  tool really does; the noise is not in it),
* the *measured* error the driver reports (target vs the noisy reading; it contains the noise).

Each (solver, σ) cell pools ``repeats`` runs with independent noise seeds. Everything is seeded:
the same arguments give bit-identical arrays.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fpik_pin import checks
from fpik_pin.atomic import atomic_path
from fpik_pin.exceptions import ParameterError
from fpik_pin.experiments.scenarios import Q_INI, scenario
from fpik_pin.paper_arms import paper_arm
from fpik_pin.plant import ModelPlant
from fpik_pin.pose import orientation_error, position_error
from fpik_pin.solvers import SOLVERS, make_solver
from fpik_pin.solvers.fpi import AbstractRadiusWarning
from fpik_pin.tracking import PAPER_SCHEDULE, Schedule, track

#: Noise standard deviations [m and rad]: 1e-5 ... 1e-2, two per decade.
DEFAULT_LEVELS = tuple(float(v) for v in np.logspace(-5, -2, 7))
#: The paper's FPI, our inversion-free Krylov FPI and three inversion-based rivals.
DEFAULT_SOLVERS = ("fpi", "fpi-krylov", "pinv", "dls", "broyden")
#: Grid points of S1 used (s from 0 to (points - 1) · 1e-3).
DEFAULT_POINTS = 300
#: Noise seeds per (solver, level) at most (the study keeps every run's settled errors).
MAX_REPEATS = 1000


@dataclass
class NoiseStudy:
    """The result of :func:`noise_study`; arrays are indexed [solver, level].

    Attributes:
        levels: Noise standard deviations σ [m for position, rad for rotation], shape (L,).
        solvers: Solver names, length S.
        position_error: Median true position error over the settled window [m], (S, L).
        position_error_p95: 95th percentile of the same [m], (S, L).
        orientation_error: Median true orientation error (geodesic) [rad], (S, L).
        measured_position_error: Median position error the driver reports (noisy readings)
            [m], (S, L).
        baseline_position_error: Median true position error without noise [m], (S,).
        baseline_orientation_error: The same for orientation [rad], (S,).
        finite: True where every run stayed finite and finished with status "ok", (S, L).
        points: Grid points per run. repeats: Runs (noise seeds) per cell. seed: Base seed.
        rotation_noise: Whether the readings' rotations were noisy too.
    """

    levels: np.ndarray
    solvers: list[str]
    position_error: np.ndarray
    position_error_p95: np.ndarray
    orientation_error: np.ndarray
    measured_position_error: np.ndarray
    baseline_position_error: np.ndarray
    baseline_orientation_error: np.ndarray
    finite: np.ndarray
    points: int
    repeats: int
    seed: int
    rotation_noise: bool = True
    meta: dict[str, object] = field(default_factory=dict)

    @property
    def noise_gain(self) -> np.ndarray:
        """Median true position error per unit of noise σ [m/m], (S, L)."""
        return self.position_error / self.levels[None, :]


def _settled_errors(exact, targets, result, skip: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """True position and orientation errors over the settled window, and whether it was clean."""
    done = len(result.q)
    clean = result.ok and done == len(targets) and bool(np.all(np.isfinite(result.q)))
    if done <= skip:
        return np.full(1, np.inf), np.full(1, np.inf), False
    true = np.array([exact.pose12(q) for q in result.q[skip:]])
    return (
        position_error(targets[skip:done], true),
        orientation_error(targets[skip:done], true),
        clean,
    )


def noise_study(
    levels: Sequence[float] = DEFAULT_LEVELS,
    solvers: Sequence[str] = DEFAULT_SOLVERS,
    *,
    points: int = DEFAULT_POINTS,
    repeats: int = 3,
    seed: int = 0,
    schedule: Schedule = PAPER_SCHEDULE,
    rotation_noise: bool = True,
) -> NoiseStudy:
    """Tracks S1's first grid points under sensor noise of each level, for each solver.

    Args:
        levels: Noise standard deviations σ, each > 0 [m for position, rad for rotation].
        solvers: Registry names (see :data:`fpik_pin.SOLVERS`).
        points: Grid points of S1 per run, >= 4 (the second half is the settled window).
        repeats: Runs with independent noise seeds per (solver, level), >= 1.
        seed: Base seed; run r of level i uses ``default_rng([seed, i, r])`` for every solver,
            so the solvers see the same noise stream.
        schedule: Iterations per grid point (default the paper's).
        rotation_noise: Also perturb the measured rotation by σ [rad] (default True);
            False: position noise only.

    Returns:
        The medians and percentiles as arrays; see :class:`NoiseStudy`.

    Raises:
        ParameterError: A level that is not a finite number > 0, an unknown solver, points < 4
            or repeats < 1.
    """
    levels_arr = checks.real_array("levels", levels)
    if levels_arr.ndim != 1 or levels_arr.size == 0:
        raise ParameterError(f"levels must be a non-empty 1-D sequence, got {levels!r}")
    if not np.all(np.isfinite(levels_arr) & (levels_arr > 0)):
        raise ParameterError(f"noise levels must be finite numbers > 0, got {levels_arr.tolist()}")
    if isinstance(solvers, str) or not all(isinstance(name, str) for name in solvers):
        raise ParameterError(f"solvers must be a sequence of solver names, got {solvers!r:.60}")
    unknown = [name for name in solvers if name not in SOLVERS]
    if unknown:
        raise ParameterError(
            f"unknown solver(s) {', '.join(unknown)}; solvers: {', '.join(SOLVERS)}"
        )
    points = checks.whole("points", points, 4)
    repeats = checks.whole("repeats", repeats, 1, MAX_REPEATS)
    seed = checks.whole("seed", seed, 0)
    rotation_noise = checks.flag("rotation_noise", rotation_noise)

    nominal, exact = paper_arm("nominal"), paper_arm("exact")
    s1 = scenario("S1")
    s = s1.grid()[:points]
    targets = np.array([nominal.pose12(q) for q in s1.joints(s)])
    skip = points // 2
    S, L = len(solvers), levels_arr.size
    pos_med = np.empty((S, L))
    pos_p95 = np.empty((S, L))
    ori_med = np.empty((S, L))
    meas_med = np.empty((S, L))
    finite = np.ones((S, L), dtype=bool)
    base_pos = np.empty(S)
    base_ori = np.empty(S)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AbstractRadiusWarning)
        for i, name in enumerate(solvers):
            plant = ModelPlant(exact)
            solver = make_solver(name, plant=plant)
            r = track(nominal, plant, targets, Q_INI, solver, schedule, s=s, joint_limits="ignore")
            pe, oe, _ = _settled_errors(exact, targets, r, skip)
            base_pos[i], base_ori[i] = np.median(pe), np.median(oe)
            for j, sigma in enumerate(levels_arr):
                pos, ori, meas = [], [], []
                for rep in range(repeats):
                    plant = ModelPlant(
                        exact,
                        noise_std_position=sigma,
                        noise_std_rotation=sigma if rotation_noise else 0.0,
                        rng=np.random.default_rng([seed, j, rep]),
                    )
                    r = track(
                        nominal,
                        plant,
                        targets,
                        Q_INI,
                        make_solver(name, plant=plant),
                        schedule,
                        s=s,
                        joint_limits="ignore",  # the paper's driver
                    )
                    pe, oe, clean = _settled_errors(exact, targets, r, skip)
                    finite[i, j] &= clean
                    pos.append(pe)
                    ori.append(oe)
                    meas.append(r.position_error[skip:])
                pos_all = np.concatenate(pos)
                pos_med[i, j] = np.median(pos_all)
                pos_p95[i, j] = np.percentile(pos_all, 95)
                ori_med[i, j] = np.median(np.concatenate(ori))
                meas_med[i, j] = np.median(np.concatenate(meas))
    return NoiseStudy(
        levels=levels_arr.copy(),
        solvers=list(solvers),
        position_error=pos_med,
        position_error_p95=pos_p95,
        orientation_error=ori_med,
        measured_position_error=meas_med,
        baseline_position_error=base_pos,
        baseline_orientation_error=base_ori,
        finite=finite,
        points=points,
        repeats=repeats,
        seed=seed,
        rotation_noise=rotation_noise,
        meta={"scenario": "S1", "schedule": schedule.to_dict(), "settled_from": skip},
    )


#: Line styles per solver, so that solvers with equal curves stay distinguishable.
_STYLES = ("o-", "s--", "^-.", "v:", "D-", "x--", "P-.", "*:")


def noise_figure(studies: NoiseStudy | Sequence[NoiseStudy], path=None):
    """Log-log plots of the settled true position error vs the noise level, one per study.

    Each panel has one line per solver (the median) with a band up to the 95th percentile and
    the line error = σ for reference.

    Args:
        studies: One :class:`NoiseStudy` or several (e.g. position and rotation noise, and
            position noise alone), drawn side by side with a shared error axis.
        path: Where to write a PNG (optional).

    Returns:
        The matplotlib Figure.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    studies = [studies] if isinstance(studies, NoiseStudy) else list(studies)
    fig, axes = plt.subplots(
        1, len(studies), figsize=(6.2 * len(studies), 4.8), dpi=110, sharey=True, squeeze=False
    )
    for ax, study in zip(axes[0], studies, strict=True):
        for i, name in enumerate(study.solvers):
            (line,) = ax.loglog(
                study.levels,
                study.position_error[i],
                _STYLES[i % len(_STYLES)],
                label=name,
                markersize=5,
            )
            ax.fill_between(
                study.levels,
                study.position_error[i],
                study.position_error_p95[i],
                color=line.get_color(),
                alpha=0.08,
                linewidth=0,
            )
        ax.loglog(study.levels, study.levels, "k-", linewidth=0.8, alpha=0.6, label="error = σ")
        if study.rotation_noise:
            ax.set_xlabel("sensor noise σ: position [m] and rotation [rad]")
            ax.set_title("noise on position and rotation")
        else:
            ax.set_xlabel("sensor noise σ: position [m] (rotation exact)")
            ax.set_title("noise on position only")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, ncol=2, loc="upper left")
    axes[0][0].set_ylabel("settled true position error [m]\n(median; band up to 95th percentile)")
    fig.suptitle(
        f"Paper arm, S1 (first {studies[0].points} grid points, paper schedule): "
        "tracking error vs sensor noise"
    )
    fig.tight_layout()
    if path is not None:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
    return fig


__all__ = [
    "DEFAULT_LEVELS",
    "DEFAULT_POINTS",
    "DEFAULT_SOLVERS",
    "NoiseStudy",
    "noise_figure",
    "noise_study",
]
