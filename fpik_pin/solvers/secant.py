"""An inversion-free solver that learns the model error from measurements (beyond the paper).

The model of the real arm is the nominal model plus a learned error in the 6-dim tangent space:
the measured pose is f(q) = f̆(q) ⊕ e(q) with e = [p - p̆; log(R R̆ᵀ)] (world axes), and e is
tracked by a Kalman filter whose state per row is [e(q_k), G] with G ≈ ∂e/∂q: prediction along
each joint step Δq (e ← e + G Δq; G drifts with the distance travelled), update with the
measured error (noise σ). Each block (3 position rows, 3 rotation rows) shares one (n+1)² covariance,
so an update is rank-1 products and one scalar division (the Sherman-Morrison form of RLS).

Why the measured error itself and not secants of it: a secant Δf of a noise-driven step
Δq ∝ -J⁺ n_old carries -n_old as well, so its noise is correlated with its regressor and the
estimate is biased toward J + M (closed-loop identification); the noise of a fresh reading is
independent of the q it was taken at. The filter also gives a noise-reduced pose estimate,
which is what the step aims from (unless ``raw_reading=True``).

The model Jacobian is J̆6 + [G_lin; J_l(e_ω) G_ang + (exp(e_ω) - I) J̆_ang] (SO(3)'s left
Jacobian J_l in closed form), mapped to pose12 with the tangent map at the estimated rotation,
so it has rank ≤ 6 and a null space like the real arm's.

Steps: at most ``sweeps`` CGLS sweeps on min |F½ (x^N - x̂) - F½ T(R̂) J6 W½ y|²: products with
the model and its transpose only. The sweeps stop once the residual is within ``discrepancy``
noise stds of the estimate (the discrepancy principle), so weak directions are not resolved
on noise alone; noise-free that never triggers. The step is then solved again with
Levenberg-Marquardt's damping λ² = ``uncertainty_damping`` times the filters' variance of the
pose change per unit step along it (where the model's weakest singular value is within its own
uncertainty of zero, the model's mean would send the arm along a fold of the model).
Cautious steps: the filters' std of the pose change a step predicts (the quadratic forms of
G's covariances with the step) may be at most ``step_caution`` times the residual the step is
to remove; a longer step is shortened to that length (near a singular pose a G error of the
size of its uncertainty can flip the sign of the model's weakest direction, and a full step
there is repelled into a run-away).

Null-space probes: the steps lie in the model's row space, so nothing but the trajectory's own
motion would teach G how the real arm responds along the nominal self-motion (where the fold
det(J J̆ᵀ) = 0 of a row-space solver comes from; docs/paper.md). At iteration ``probe_at`` after
a target change, when the filter's uncertainty along a null direction v of the model exceeds
``probe_need`` of its prior and ``probe_floor`` times :func:`probe_reach` (below that a probe's own
motion lets G drift as much as its reading teaches, so probing there never ends), the step
adds a probe a·v (v: a CGLS projection of the next of
:data:`PROBE_BLOCK` random vectors drawn from ``probe_seed`` at reset, used in turn,
orthogonal to the previous probe), and the next iteration takes it back. a gives the
reading a signal-to-noise ratio ``probe_snr`` against the current uncertainty, clipped to
[probe_min, probe_max]. A probe never reaches the recorded path while every grid point has at
least ``probe_at`` + 2 iterations. ``info["probe"]`` is its amplitude [rad] (0: none; negative:
the take-back).

Strictly inversion-free: nothing from numpy.linalg on the solving path (a test enforces it).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from fpik_pin.exceptions import ParameterError
from fpik_pin.kernels import secant as kernel
from fpik_pin.kernels import task
from fpik_pin.robot import Robot
from fpik_pin.solvers.base import CompiledStep, Solver, StepResult, step_arrays
from fpik_pin.solvers.cgls import CGLS_ATOL, CGLS_RTOL, Krylov, cgls, cgls_shifted
from fpik_pin.solvers.kalman import ErrorFilter
from fpik_pin.solvers.params import Flag, Integer, Real
from fpik_pin.solvers.pose_rows import rotation_weight_uniform, task_system
from fpik_pin.solvers.so3 import angular_rows, exp_and_left_jacobian, vee_log

#: Rounding floor of a secant [m, rad]: relative to the arm's reach for positions.
ROUNDING = 1e-13
#: Random probe directions drawn at reset from the seeded generator, used in turn (cyclically).
PROBE_BLOCK = 128
#: Default ``probe_floor``: a probe must find G's uncertainty at least this many times the level
#: that probing can reach against the noise (:func:`probe_reach`).
PROBE_FLOOR = 2.0
#: Default ``step_caution``: a step is shortened where the filters' std of the pose change it
#: predicts exceeds this multiple of the residual it is to remove.
STEP_CAUTION = 1.0
#: Default ``uncertainty_damping``: Levenberg-Marquardt damping of the step by this multiple of
#: the filters' variance of the pose change per unit step along the step the model proposes.
UNCERTAINTY_DAMPING = 1.0
#: Default discrepancy factor: CGLS stops once the residual is within this many noise stds.
DISCREPANCY = 1.0


def probe_reach(drift: float, noise: float, snr: float) -> float:
    """The smallest uncertainty of G along a direction that probing can keep [units of G].

    A probe of amplitude a, aimed at the signal-to-noise ratio ``snr`` against the uncertainty
    s (a s = snr √2 noise), divides the variance s² by 1 + snr² but moves the arm 2a (out and
    back), which lets G drift by ``drift`` · a in every direction: s'² = s²/(1 + snr²) +
    2 drift² a². That is below s² only while s⁴ > 4 drift² noise² (1 + snr²); below this s a
    probe adds as much uncertainty as it removes, and probing there would never stop.
    """
    return math.sqrt(2.0 * drift * noise * math.sqrt(1.0 + snr * snr))


class SecantSolver(Solver):
    """CGLS steps on the nominal model plus a Kalman-filtered tangent-space error model.

    ``noise_std`` is the noise of the position readings (0: noise-free, the filter then keeps
    only the newest reading); :meth:`from_plant` takes the plant's. Too small under real noise:
    the filter trusts noise-sized steps and the steps chase the noise (still finite; the
    error grows toward a pinv-like level). Too large: slower learning, larger probes, a lagging
    estimate. ``noise_std_rotation`` None means the same number as ``noise_std``. ``prior``
    and ``drift`` are relative to the nominal Jacobian's RMS entry (a Jacobian changes by
    about its own size per rad). ``max_step`` plays the part of the FPI's q_pp_max: a trust
    radius of the CGLS step (Steihaug), in W-scaled joint coordinates.
    """

    name: ClassVar[str] = "secant"
    #: What :meth:`step` carries on: the filters, the last pair, target and command, the
    #: probe, the probe directions used (the compiled lane's ``_compiled_state`` is not read).
    run_state: ClassVar[tuple[str, ...]] = (
        "_filters", "_drawn", "_prev", "_target", "_iteration", "_commanded", "_probe",
        "_last_probe_dir", "probes",
    )  # fmt: skip

    noise_std = Real(0.0, "noise of the position readings σ_p", unit="m", ge=0)
    noise_std_rotation = Real(
        None, "noise of the rotation readings σ_r (None: noise_std)", unit="rad", ge=0,
        optional=True,
    )  # fmt: skip
    sweeps = Integer(6, "CGLS sweeps per iteration at most", ge=1)
    prior = Real(0.3, "prior std of the learned error gradient G, relative", gt=0)
    drift = Real(1.0, "change of G per rad of joint motion, relative", ge=0)
    probe_at = Integer(1, "iteration after a target change that may probe", ge=0)
    probe_need = Real(0.05, "probe when G's uncertainty exceeds this fraction of the prior", ge=0)
    probe_floor = Real(
        PROBE_FLOOR, "probe only above this multiple of the uncertainty a probe can reach", ge=0
    )
    probe_snr = Real(3.0, "signal-to-noise ratio a probe aims at", gt=0)
    probe_min = Real(1e-4, "smallest probe", unit="rad", gt=0)
    probe_max = Real(1e-2, "largest probe", unit="rad", gt=0)
    probe_seed = Integer(0, "seed of the probe directions", ge=0)
    raw_reading = Flag(False, "step from the raw reading, not the filtered pose estimate")
    discrepancy = Real(
        DISCREPANCY, "CGLS stops once the residual is within this many noise stds", ge=0
    )
    max_step = Real(0.1, "trust radius of the CGLS step", unit="rad", gt=0)
    step_caution = Real(
        STEP_CAUTION, "the step's predicted-change std may reach this multiple of the residual "
        "(0: off)", ge=0,
    )  # fmt: skip
    uncertainty_damping = Real(
        UNCERTAINTY_DAMPING, "damping of the step by G's uncertainty along it (0: off)",
        ge=0,
    )  # fmt: skip

    def __init__(self, **params: Any):
        super().__init__(**params)
        if self.noise_std_rotation is None:
            self.noise_std_rotation = self.noise_std
        if self.probe_max < self.probe_min:
            raise ParameterError(
                f"probe_max ({self.probe_max}) must be >= probe_min ({self.probe_min})"
            )

    @classmethod
    def from_plant(cls, plant: Any, **kwargs: Any) -> SecantSolver:
        """A solver whose noise levels default to the plant's.

        Reads ``noise_std_position`` and ``noise_std_rotation`` when the plant has them (as
        :class:`~fpik_pin.plant.ModelPlant` does); 0 otherwise.
        """
        if "noise_std" not in kwargs:
            kwargs["noise_std"] = float(getattr(plant, "noise_std_position", 0.0))
            kwargs.setdefault(
                "noise_std_rotation", float(getattr(plant, "noise_std_rotation", 0.0))
            )
        return cls(**kwargs)

    def _reset_state(self, robot: Robot, q0: np.ndarray) -> None:
        x0, J12 = robot.pose12_and_jacobian12(q0)
        lin, ang = J12[9:], angular_rows(x0, J12)
        scale_lin = max(math.sqrt(float(np.mean(lin * lin))), 1e-12)
        scale_ang = max(math.sqrt(float(np.mean(ang * ang))), 1e-12)
        reach = max(1.0, math.sqrt(float(x0[9:] @ x0[9:])))
        n = robot.nq
        self._filters = (
            ErrorFilter(
                n, self.prior * scale_lin, math.hypot(self.noise_std, ROUNDING * reach),
                self.drift * scale_lin,
            ),
            ErrorFilter(
                n, self.prior * scale_ang, math.hypot(self.noise_std_rotation, ROUNDING),
                self.drift * scale_ang,
            ),
        )  # fmt: skip
        self._directions = np.random.default_rng(self.probe_seed).normal(size=(PROBE_BLOCK, n))
        self._drawn = 0
        self._compiled_par = self._kernel_constants(robot)
        self._compiled_state = kernel.initial_state(
            n, (self._filters[0].prior, self._filters[1].prior), self._directions, self.sweeps
        )
        self._prev: tuple[np.ndarray, np.ndarray] | None = None  # q, measured
        self._target: np.ndarray | None = None
        self._iteration = 0
        self._commanded: np.ndarray | None = None
        self._probe: np.ndarray | None = None  # the probe now applied, joint space [rad]
        self._last_probe_dir: np.ndarray | None = None
        self.probes = 0

    # ------------------------------------------------------------------ compiled twin

    def _kernel_constants(self, robot: Robot) -> np.ndarray:
        lin, ang = self._filters
        flin, fang = self._pose_weights()
        constants = {
            "sweeps": self.sweeps, "probe_at": self.probe_at,
            "need": self._probe_threshold(),
            "snr": self.probe_snr, "pmin": self.probe_min, "pmax": self.probe_max,
            "disc2": self.discrepancy**2, "radius": self.max_step,
            "raw": float(self.raw_reading), "prior_l": lin.prior, "noise_l": lin.noise,
            "drift_l": lin.drift, "prior_a": ang.prior, "noise_a": ang.noise,
            "drift_a": ang.drift, "flin": flin,
            "fang": fang, "rtol": CGLS_RTOL, "atol": CGLS_ATOL,
            "block": PROBE_BLOCK, "caution": self.step_caution,
            "damping": self.uncertainty_damping,
            "rows6": float(rotation_weight_uniform(self.F)),
        }  # fmt: skip
        return kernel.pack(task.pack([], self.F, self.W), constants, robot.lower, robot.upper)

    def compiled_step(self) -> CompiledStep | None:
        """The twin of :meth:`step` (:mod:`fpik_pin.kernels.secant`), after :meth:`reset`.

        Its state (filters, probe, the probe directions and their counter) lives in the
        kernel's row; ``probes`` is counted from the run's diagnostics when it ends.
        """
        if type(self).step not in (SecantSolver.step, CompiledSecantSolver.step) or not self.nq:
            return None
        return CompiledStep(
            kernel.core, self._compiled_par, self._compiled_state, kernel.DIAG_KEYS,
            self._count_probes,
        )  # fmt: skip

    def _count_probes(self, diagnostics: dict[str, np.ndarray]) -> None:
        self.probes += int(np.count_nonzero(diagnostics["probe"] > 0.0))

    # ------------------------------------------------------------------ learning

    def _learn(self, q: np.ndarray, measured: np.ndarray, x_nom: np.ndarray) -> float:
        """Filters the measured model error at q; returns the gain on the error estimate."""
        lin, ang = self._filters
        if self._prev is not None:
            q_old, f_old = self._prev
            dq = q - q_old
            if not np.any(dq) and np.array_equal(measured, f_old):
                return 0.0  # the same pair again (a lost step not rolled back; an arm at rest)
            lin.predict(dq)
            ang.predict(dq)
        R_m, R_n = measured[:9].reshape(3, 3), x_nom[:9].reshape(3, 3)
        gain = lin.update(measured[9:] - x_nom[9:])
        ang.update(vee_log(R_m @ R_n.T))
        return gain

    def model(self, x_nom: np.ndarray, J12: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(estimated pose12 of the real arm, its 6×n frame Jacobian) from the filters."""
        lin, ang = self._filters
        E, Jl = exp_and_left_jacobian(ang.error)
        R = E @ x_nom[:9].reshape(3, 3)
        # ω = J_l(e) ė + exp(e) ω̆ for R = exp([e]x) R̆; positions add.
        J6 = np.vstack((J12[9:] + lin.G, Jl @ ang.G + E @ angular_rows(x_nom, J12)))
        return np.concatenate((R.reshape(9), x_nom[9:] + lin.error)), J6

    def _pose_weights(self) -> tuple[float, float]:
        """(flin, fang): |F½ ·|² of a unit position error and of a unit rotation error δω.

        A rotation error δω is √2|δω| in R's 9 entries, spread over them: 2/3 of F's sum.
        """
        return float(np.sum(self.F[9:])), 2.0 * float(np.sum(self.F[:9])) / 3.0

    def _spread2(self, dq: np.ndarray) -> float:
        """The filters' variance of the pose change of a joint step dq (|F½ ·|², as the floor)."""
        lin, ang = self._filters
        flin, fang = self._pose_weights()
        return flin * lin.variance(dq) + fang * ang.variance(dq)

    # ------------------------------------------------------------------ probing

    def _probe_threshold(self) -> float:
        """G's uncertainty [m/rad] along a unit joint direction above which a probe pays."""
        lin = self._filters[0]
        reach = probe_reach(lin.drift, lin.noise, self.probe_snr)
        return max(self.probe_need * lin.prior, self.probe_floor * reach)

    def _null_direction(self, A: np.ndarray) -> np.ndarray | None:
        """A unit vector (scaled joint coordinates) in the model's null space, or None."""
        # The next vector of the seeded block drawn at reset (the compiled twin reads the same).
        u = self._directions[self._drawn % PROBE_BLOCK].copy()
        self._drawn += 1
        if self._last_probe_dir is not None:
            u -= (u @ self._last_probe_dir) * self._last_probe_dir
        u /= math.sqrt(float(u @ u))
        v = u - cgls(A, A @ u, 2 * self.sweeps)[0]
        norm = math.sqrt(float(v @ v))
        if norm < 1e-3:  # no null space (non-redundant arm) or lost in rounding
            return None
        v /= norm
        return v

    def _plan_probe(self, robot: Robot, q: np.ndarray, A: np.ndarray) -> np.ndarray | None:
        """The probe offset in scaled coordinates (W½ · offset is the joint motion), or None."""
        if A.shape[1] <= 6:
            return None
        v = self._null_direction(A)
        if v is None:
            return None
        joint_dir = self.W**0.5 * v
        lin = self._filters[0]
        spread = lin.uncertainty(joint_dir)
        if spread <= self._probe_threshold() * math.sqrt(float(joint_dir @ joint_dir)):
            return None
        amp = self.probe_snr * math.sqrt(2.0) * lin.noise / spread
        amp = min(max(amp, self.probe_min), self.probe_max)
        offset = amp * joint_dir
        q_probe = q + offset
        if np.any(q_probe < robot.lower) or np.any(q_probe > robot.upper):
            return None
        self._last_probe_dir = v
        return amp * v

    # ------------------------------------------------------------------ the step

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step` (the readable reference of the compiled twin)."""
        q = np.asarray(q, dtype=float)
        x_nom, J12 = robot.pose12_and_jacobian12(q)
        realized = self._commanded is not None and np.array_equal(q, self._commanded)
        trust = self._learn(q, measured, x_nom)
        if self._target is None or not np.array_equal(target, self._target):
            self._target = np.array(target, dtype=float, copy=True)
            self._iteration = 0
        else:
            self._iteration += 1
        estimate, J6 = self.model(x_nom, J12)
        pose = measured if self.raw_reading else estimate
        sw = np.sqrt(self.W)
        A, e, rest = task_system(self.F, self.W, pose, J6, target)
        offset = np.zeros(robot.nq)
        probe_amp = 0.0
        if self._probe is not None:
            if realized:  # take the probe back (only its null-space part: see cgls below)
                offset = -self._probe / sw
                probe_amp = -math.sqrt(float(self._probe @ self._probe))
            self._probe = None
        elif self._iteration == self.probe_at:
            planned = self._plan_probe(robot, q, A)
            if planned is not None:
                offset = planned
                self._probe = sw * planned
                probe_amp = math.sqrt(float(self._probe @ self._probe))
                self.probes += 1
        lin, ang = self._filters
        # Expected |F½ pose12 noise|² of the estimate (a rotation error δω is √2|δω| in R).
        flin, fang = self._pose_weights()
        floor = self.discrepancy**2 * (flin * lin.P[0, 0] + fang * ang.P[0, 0])
        rhs = e - A @ offset
        krylov = Krylov()
        y, _ = cgls(A, rhs, self.sweeps, floor, self.max_step, rest=rest, keep=krylov)
        yy = float(y @ y)
        if self.uncertainty_damping > 0.0 and yy > 0.0:
            # Damped by the filters' variance of the pose change per unit step along the step
            # the model proposes: where G is uncertain for what it takes, the step is short.
            # The same CGLS, shifted, on the Krylov space the first solve built.
            shift = self.uncertainty_damping * self._spread2(sw * y) / yy
            if shift > 0.0:
                y, _ = cgls_shifted(A, rhs, krylov, self.sweeps, floor, self.max_step, shift, rest)
        if self.step_caution > 0.0:
            # The filters' std of the step's pose change (|F½ ·|, as the floor), against the
            # residual the step is to remove: a step whose outcome the model cannot predict
            # better than that error is shortened until it can.
            spread2 = self._spread2(sw * y)
            limit = self.step_caution * math.sqrt(float(rhs @ rhs) + rest)
            if spread2 > limit * limit:
                y *= limit / math.sqrt(spread2)
        y += offset
        q_new = q + sw * y
        if self._probe is not None and not np.all(np.isfinite(q_new)):
            self._probe = None
        self._prev = (q.copy(), np.array(measured, dtype=float, copy=True))
        self._commanded = q_new
        return StepResult(
            q_new,
            {
                "probe": probe_amp,
                "filter_gain": trust,
                "correction_norm": math.sqrt(sum(float(np.sum(f.G * f.G)) for f in self._filters)),
            },
        )


class CompiledSecantSolver(SecantSolver):
    """:class:`SecantSolver` whose every step is the compiled twin, in any lane.

    The same parameters and numbers (to the rounding tests/test_kernels_secant.py bounds);
    each step runs :func:`fpik_pin.kernels.secant.step` on the arrays the driver hands over,
    so plants the compiled lane does not take (real or dropping sensors: the generic lane) get
    the twin's speed too. Not in the registry: ``SecantSolver`` is the readable reference (the
    compiled lane, noisy model plants included, already runs the twin).
    """

    #: The kernel's state up to the probe directions (drawn at reset, never changed; the
    #: scratch after them is not carried) and the probe count.
    run_state: ClassVar[tuple[str, ...]] = ("_carried", "probes")

    def _reset_state(self, robot: Robot, q0: np.ndarray) -> None:
        super()._reset_state(robot, q0)
        par, st = self._compiled_par, self._compiled_state
        self._carried = st[: kernel.state_fields(robot.nq)["dirs"]]  # a view: restored in place
        self._workspace = kernel.workspace(robot.nq, par.size, st.size)
        self._diag = np.zeros(len(kernel.DIAG_KEYS))

    def step(
        self, robot: Robot, q: np.ndarray, measured: np.ndarray, target: np.ndarray
    ) -> StepResult:
        """See :meth:`Solver.step`; the arithmetic is the compiled kernel's."""
        q, measured, target = step_arrays(q, measured, target, self.nq)
        J, Rj, pj, offset = robot.world_jacobians(q)
        q_new, d = np.empty(q.size), self._diag
        kernel.step(
            q, measured, target, J, Rj, pj, offset, self._compiled_par, self._compiled_state,
            q_new, d, self._workspace,
        )  # fmt: skip
        self.probes += int(d[0] > 0.0)
        return StepResult(q_new, dict(zip(kernel.DIAG_KEYS, d.tolist(), strict=True)))


__all__ = [
    "PROBE_BLOCK",
    "PROBE_FLOOR",
    "STEP_CAUTION",
    "UNCERTAINTY_DAMPING",
    "CompiledSecantSolver",
    "SecantSolver",
    "cgls",
    "probe_reach",
]
