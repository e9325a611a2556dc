"""The secant solver's step compiled: twin of :meth:`fpik_pin.solvers.secant.SecantSolver.step`.

The same arithmetic as the reference, written out on offsets into the run's row: the two Kalman
filters of the tangent-space model error (prediction along the joint step, the Joseph-form
update, each a rank-1 product and one scalar division), the model's pose and 6×n Jacobian
(SO(3)'s exponential and left Jacobian in closed form, :mod:`fpik_pin.kernels.so3`), its 12×n
weighted pose12 form, the CGLS sweeps with the discrepancy stop and the trust radius, the
cautious shortening of the step, and the null-space probes (the filters are
:mod:`fpik_pin.kernels.kalman`, the sweeps :mod:`fpik_pin.kernels.cgls`). The probe directions
are the reference's: a block of :data:`~fpik_pin.solvers.secant.PROBE_BLOCK` vectors drawn from
the seeded generator at reset (held in the state), used in turn by a counter. Like the
reference, nothing here inverts, factorizes or decomposes a matrix (no LAPACK call; a test reads
the compiled code for numba's LAPACK wrappers).

The angular rows of the nominal frame Jacobian are Pinocchio's (``data.J``), where the reference
derives them from the pose12 Jacobian; the products sum in loop order, where numpy's BLAS may
not: the two agree to rounding, not bit for bit.

``par``: :func:`fpik_pin.kernels.task.pack` (no head numbers), then :data:`EXTRA` constants
(the ``X_*`` indices) and the nominal joint limits (lower n, upper n). ``st``: :data:`HEAD`
flags and counters (the ``S_*`` indices), q_prev (n), f_prev (12), the target (12), the
commanded q (n), the probe (n, joint space), the previous probe direction (n), the two
filters (:func:`filter_size` each: started, θ 3×(n+1), P (n+1)²), the probe directions
(PROBE_BLOCK × n), then scratch. Diagnostics: :data:`DIAG_KEYS`.
"""

from __future__ import annotations

import math

import numpy as np

from fpik_pin.kernels.cgls import cgls, cgls_shifted, krylov_size, matvec
from fpik_pin.kernels.common import (
    T_DIAG,
    T_NDIAG,
    T_OFF,
    T_ST,
    dot,
    inline,
    jit,
    load_one_run,
    one_run_table,
    run_offsets,
    store_one_run,
)
from fpik_pin.kernels.kalman import predict as filter_predict
from fpik_pin.kernels.kalman import update as filter_update
from fpik_pin.kernels.kalman import variance
from fpik_pin.kernels.pose_rows import task_system
from fpik_pin.kernels.rows import rows
from fpik_pin.kernels.so3 import exp_and_left_jacobian, vee_log
from fpik_pin.kernels.task import HEAD as PAR_HEAD
from fpik_pin.kernels.task import frame, offsets

DIAG_KEYS: tuple[str, ...] = ("probe", "filter_gain", "correction_norm")

#: The constants after the packed weights, by index.
X_SWEEPS, X_PROBE_AT, X_NEED, X_SNR, X_PMIN, X_PMAX, X_DISC2, X_RADIUS, X_RAW = range(9)
X_PRIOR_L, X_NOISE_L, X_DRIFT_L, X_PRIOR_A, X_NOISE_A, X_DRIFT_A, X_FLIN, X_FANG = range(9, 17)
X_RTOL, X_BLOCK, X_CAUTION, X_DAMPING, X_ATOL, X_ROWS6 = range(17, 23)
EXTRA = 23
#: The constants' names (:func:`pack`'s keys), in ``par`` order.
CONSTANTS = (
    "sweeps", "probe_at", "need", "snr", "pmin", "pmax", "disc2", "radius", "raw", "prior_l",
    "noise_l", "drift_l", "prior_a", "noise_a", "drift_a", "flin", "fang", "rtol", "block",
    "caution", "damping", "atol", "rows6",
)  # fmt: skip
#: The state's head, by index.
S_PREV, S_TARGET, S_ITER, S_COMMANDED, S_PROBE, S_LASTDIR, S_DRAWN = range(7)
HEAD = 7


def par_offset(n: int) -> int:
    """Where the constants after the packed weights start in ``par``."""
    return PAR_HEAD + 24 + 2 * n


def filter_size(n: int) -> int:
    """One filter's length in ``st``: started, θ (3×(n+1)), P ((n+1)²)."""
    return 1 + 3 * (n + 1) + (n + 1) * (n + 1)


def state_size(n: int, block: int, sweeps: int) -> int:
    """Length of ``st`` for n joints, ``block`` probe directions and ``sweeps`` CGLS sweeps."""
    return HEAD + 4 * n + 24 + 2 * filter_size(n) + block * n + scratch_size(n, sweeps)


def scratch_size(n: int, sweeps: int) -> int:
    """The kernel's scratch for n joints: its vectors, then the first CGLS's Krylov space."""
    return 29 * n + 72 + 45 + 2 * (n + 1) + 2 * (n + 1) + krylov_size(n, sweeps)


@inline
def _spread2(w, b, o_fl, o_fa, o_sw, o_y, o_jd, n, flin, fang):
    """The filters' variance of the pose change of the joint step W½ y (``_spread2``).

    o_jd receives the joint step.
    """
    for j in range(n):
        w[b, o_jd + j] = w[b, o_sw + j] * w[b, o_y + j]
    return flin * variance(w, b, o_fl, o_jd, n) + fang * variance(w, b, o_fa, o_jd, n)


@jit
def core(w, b, t, J6w, Rj, pj, k, i):
    """Iteration i of run b at grid point k (see :mod:`fpik_pin.kernels.common`)."""
    n, o_q, o_qn, o_xm, o_xt, o_p = run_offsets(t, b, k)
    o_sf, o_sw, o_F, _ = offsets(w, b, t, n)
    m = n + 1
    o_c = o_p + PAR_HEAD + 24 + 2 * n
    o_lo = o_c + EXTRA
    o_hi = o_lo + n
    block = int(w[b, o_c + X_BLOCK])
    o_st = t[b, T_ST]
    o_qp = o_st + HEAD
    o_fp = o_qp + n
    o_tg = o_fp + 12
    o_cm = o_tg + 12
    o_pr = o_cm + n
    o_ld = o_pr + n
    o_fl = o_ld + n
    o_fa = o_fl + 1 + 3 * m + m * m
    o_dir = o_fa + 1 + 3 * m + m * m
    o_xn = o_dir + block * n
    o_lin = o_xn + 12
    o_est = o_lin + 3 * n
    o_J6 = o_est + 12
    o_A = o_J6 + 6 * n
    o_e = o_A + 12 * n
    o_off = o_e + 12
    o_y = o_off + n
    o_r = o_y + n
    o_s = o_r + 12
    o_pp = o_s + n
    o_Ap = o_pp + n
    o_u = o_Ap + 12
    o_v = o_u + n
    o_dq = o_v + n
    o_k = o_dq + n
    o_AP = o_k + m
    o_Pd = o_AP + 2 * m
    o_rhs = o_Pd + m
    o_jd = o_rhs + 12
    o_Q = o_jd + n  # 3×3 each: Q, K, K², E, J_l
    o_K = o_Q + 9
    o_K2 = o_K + 9
    o_E = o_K2 + 9
    o_Jl = o_E + 9
    o_kr = o_Jl + 9  # the first CGLS's Krylov space, for the shifted one
    frame(J6w, Rj, pj, w, b, t[b, T_OFF], o_xn, o_lin, n)
    realized = w[b, o_st + S_COMMANDED] != 0.0
    if realized:
        for j in range(n):
            if w[b, o_q + j] != w[b, o_cm + j]:
                realized = False
    # Learning: the measured model error at q (a dropped reading is not filtered twice).
    trust = 0.0
    learn = True
    if w[b, o_st + S_PREV] != 0.0:
        same = True
        for j in range(n):
            d = w[b, o_q + j] - w[b, o_qp + j]
            w[b, o_dq + j] = d
            if d != 0.0:
                same = False
        if same:
            for x in range(12):
                if w[b, o_xm + x] != w[b, o_fp + x]:
                    same = False
        if same:
            learn = False
        else:
            filter_predict(w, b, o_fl, o_dq, n, w[b, o_c + X_PRIOR_L], w[b, o_c + X_DRIFT_L], o_Pd)
            filter_predict(w, b, o_fa, o_dq, n, w[b, o_c + X_PRIOR_A], w[b, o_c + X_DRIFT_A], o_Pd)
    if learn:
        trust = filter_update(
            w, b, o_fl, w[b, o_xm + 9] - w[b, o_xn + 9], w[b, o_xm + 10] - w[b, o_xn + 10],
            w[b, o_xm + 11] - w[b, o_xn + 11], w[b, o_c + X_NOISE_L], n, o_k, o_AP,
        )  # fmt: skip
        # Q = R_m R_nᵀ.
        for r in range(3):
            for c in range(3):
                s = 0.0
                for x in range(3):
                    s += w[b, o_xm + 3 * r + x] * w[b, o_xn + 3 * c + x]
                w[b, o_Q + 3 * r + c] = s
        z0, z1, z2 = vee_log(
            w[b, o_Q], w[b, o_Q + 1], w[b, o_Q + 2], w[b, o_Q + 3], w[b, o_Q + 4],
            w[b, o_Q + 5], w[b, o_Q + 6], w[b, o_Q + 7], w[b, o_Q + 8],
        )  # fmt: skip
        filter_update(w, b, o_fa, z0, z1, z2, w[b, o_c + X_NOISE_A], n, o_k, o_AP)
    # The target: a change restarts the iteration count.
    changed = w[b, o_st + S_TARGET] == 0.0
    if not changed:
        for x in range(12):
            if w[b, o_xt + x] != w[b, o_tg + x]:
                changed = True
    if changed:
        for x in range(12):
            w[b, o_tg + x] = w[b, o_xt + x]
        w[b, o_st + S_TARGET] = 1.0
        w[b, o_st + S_ITER] = 0.0
    else:
        w[b, o_st + S_ITER] += 1.0
    # The model: E = exp([e_ω]x), J_l(e_ω); R̂ = E R̆; J6 = [J̆_lin + G_lin; J_l G_ang + E ω̆].
    o_tha = o_fa + 1
    e0 = w[b, o_tha]
    e1 = w[b, o_tha + m]
    e2 = w[b, o_tha + 2 * m]
    exp_and_left_jacobian(w, b, e0, e1, e2, o_K, o_K2, o_E, o_Jl)
    for r in range(3):
        E0 = w[b, o_E + 3 * r]
        E1 = w[b, o_E + 3 * r + 1]
        E2 = w[b, o_E + 3 * r + 2]
        for c in range(3):
            w[b, o_est + 3 * r + c] = (
                E0 * w[b, o_xn + c] + E1 * w[b, o_xn + 3 + c] + E2 * w[b, o_xn + 6 + c]
            )
    o_thl = o_fl + 1
    for r in range(3):
        w[b, o_est + 9 + r] = w[b, o_xn + 9 + r] + w[b, o_thl + r * m]
    for j in range(n):
        for r in range(3):
            w[b, o_J6 + r * n + j] = w[b, o_lin + r * n + j] + w[b, o_thl + r * m + 1 + j]
        g0 = w[b, o_tha + 1 + j]
        g1 = w[b, o_tha + m + 1 + j]
        g2 = w[b, o_tha + 2 * m + 1 + j]
        a0 = J6w[3, j]
        a1 = J6w[4, j]
        a2 = J6w[5, j]
        for r in range(3):
            o_jr = o_Jl + 3 * r
            o_er = o_E + 3 * r
            w[b, o_J6 + (3 + r) * n + j] = (
                w[b, o_jr] * g0 + w[b, o_jr + 1] * g1 + w[b, o_jr + 2] * g2
            ) + (w[b, o_er] * a0 + w[b, o_er + 1] * a1 + w[b, o_er + 2] * a2)
    o_pose = o_xm if w[b, o_c + X_RAW] != 0.0 else o_est
    # e = F½ (x^N - pose) ≈ A y: 6 rows where F's rotation weights are one number.
    rows6 = w[b, o_c + X_ROWS6] != 0.0
    rows = 6 if rows6 else 12
    rest = task_system(w, b, o_A, o_e, o_J6, o_pose, o_xt, o_sf, o_sw, n, rows6, w[b, o_F])
    sweeps = int(w[b, o_c + X_SWEEPS])
    rtol = w[b, o_c + X_RTOL]
    atol = w[b, o_c + X_ATOL]
    for j in range(n):
        w[b, o_off + j] = 0.0
    probe_amp = 0.0
    if w[b, o_st + S_PROBE] != 0.0:
        if realized:  # take the probe back
            pp = 0.0
            for j in range(n):
                w[b, o_off + j] = -w[b, o_pr + j] / w[b, o_sw + j]
                pp += w[b, o_pr + j] * w[b, o_pr + j]
            probe_amp = -math.sqrt(pp)
        w[b, o_st + S_PROBE] = 0.0
    elif w[b, o_st + S_ITER] == w[b, o_c + X_PROBE_AT] and n > 6:
        # A null direction of the model: the next seeded vector, minus its row-space part.
        at = int(w[b, o_st + S_DRAWN]) % block
        w[b, o_st + S_DRAWN] += 1.0
        for j in range(n):
            w[b, o_u + j] = w[b, o_dir + at * n + j]
        if w[b, o_st + S_LASTDIR] != 0.0:
            c = dot(w, b, o_u, o_ld, n)
            for j in range(n):
                w[b, o_u + j] -= c * w[b, o_ld + j]
        nu = math.sqrt(dot(w, b, o_u, o_u, n))
        for j in range(n):
            w[b, o_u + j] /= nu
        matvec(w, b, o_A, o_u, o_rhs, rows, n)
        cgls(
            w, b, o_A, o_rhs, rows, n, 2 * sweeps, 0.0, math.inf, rtol, atol, o_y, o_r, o_s, o_pp,
            o_Ap, 0.0, 0.0, -1,
        )  # fmt: skip
        vv = 0.0
        for j in range(n):
            v = w[b, o_u + j] - w[b, o_y + j]
            w[b, o_v + j] = v
            vv += v * v
        nv = math.sqrt(vv)
        if nv >= 1e-3:
            for j in range(n):
                w[b, o_v + j] /= nv
            # G's uncertainty along the joint direction W½ v.
            jj = 0.0
            for j in range(n):
                w[b, o_jd + j] = w[b, o_sw + j] * w[b, o_v + j]
                jj += w[b, o_jd + j] * w[b, o_jd + j]
            spread = math.sqrt(max(variance(w, b, o_fl, o_jd, n), 0.0))
            # X_NEED: the threshold on G's uncertainty, absolute (the reference's max of the
            # prior's fraction and the probe_floor multiple of probe_reach).
            if spread > w[b, o_c + X_NEED] * math.sqrt(jj):
                amp = w[b, o_c + X_SNR] * math.sqrt(2.0) * w[b, o_c + X_NOISE_L] / spread
                amp = min(max(amp, w[b, o_c + X_PMIN]), w[b, o_c + X_PMAX])
                inside = True
                for j in range(n):
                    qp = w[b, o_q + j] + amp * w[b, o_jd + j]
                    if qp < w[b, o_lo + j] or qp > w[b, o_hi + j]:
                        inside = False
                if inside:
                    pp = 0.0
                    for j in range(n):
                        w[b, o_ld + j] = w[b, o_v + j]
                        off = amp * w[b, o_v + j]
                        w[b, o_off + j] = off
                        pr = w[b, o_sw + j] * off
                        w[b, o_pr + j] = pr
                        pp += pr * pr
                    w[b, o_st + S_LASTDIR] = 1.0
                    w[b, o_st + S_PROBE] = 1.0
                    probe_amp = math.sqrt(pp)
    # e = F½ (x^N - pose); the step from the offset: y = offset + cgls(A, e - A offset).
    matvec(w, b, o_A, o_off, o_Ap, rows, n)
    for x in range(rows):
        w[b, o_rhs + x] = w[b, o_e + x] - w[b, o_Ap + x]
    Pl = w[b, o_fl + 1 + 3 * m]
    Pa = w[b, o_fa + 1 + 3 * m]
    flin = w[b, o_c + X_FLIN]
    fang = w[b, o_c + X_FANG]
    floor = w[b, o_c + X_DISC2] * (flin * Pl + fang * Pa)
    radius = w[b, o_c + X_RADIUS]
    damping = w[b, o_c + X_DAMPING]
    cgls(
        w, b, o_A, o_rhs, rows, n, sweeps, floor, radius, rtol, atol, o_y, o_r, o_s, o_pp, o_Ap,
        0.0, rest, o_kr if damping > 0.0 else -1,
    )  # fmt: skip
    if damping > 0.0:
        # Damped by the filters' variance per unit step along the model's step (the reference).
        yy = dot(w, b, o_y, o_y, n)
        if yy > 0.0:
            shift = damping * _spread2(w, b, o_fl, o_fa, o_sw, o_y, o_jd, n, flin, fang) / yy
            if shift > 0.0:
                cgls_shifted(
                    w, b, o_A, o_rhs, rows, n, sweeps, floor, radius, rtol, atol, o_y, o_r,
                    o_s, o_pp, o_Ap, shift, rest, o_kr,
                )  # fmt: skip
    caution = w[b, o_c + X_CAUTION]
    if caution > 0.0:
        # The step's predicted-change std against the residual (the reference's rule).
        spread2 = _spread2(w, b, o_fl, o_fa, o_sw, o_y, o_jd, n, flin, fang)
        limit = caution * math.sqrt(dot(w, b, o_rhs, o_rhs, rows) + rest)
        if spread2 > limit * limit:
            shorten = limit / math.sqrt(spread2)
            for j in range(n):
                w[b, o_y + j] *= shorten
    finite = True
    for j in range(n):
        qn = w[b, o_q + j] + w[b, o_sw + j] * (w[b, o_off + j] + w[b, o_y + j])
        if not math.isfinite(qn):
            finite = False
        w[b, o_qn + j] = qn
        w[b, o_cm + j] = qn
        w[b, o_qp + j] = w[b, o_q + j]
    if not finite:
        w[b, o_st + S_PROBE] = 0.0
    for x in range(12):
        w[b, o_fp + x] = w[b, o_xm + x]
    w[b, o_st + S_PREV] = 1.0
    w[b, o_st + S_COMMANDED] = 1.0
    corr = 0.0
    for r in range(3):
        for j in range(n):
            gl = w[b, o_thl + r * m + 1 + j]
            ga = w[b, o_tha + r * m + 1 + j]
            corr += gl * gl + ga * ga
    o_d = t[b, T_DIAG] + t[b, T_NDIAG] * i
    w[b, o_d] = probe_amp
    w[b, o_d + 1] = trust
    w[b, o_d + 2] = math.sqrt(corr)


def state_fields(n: int) -> dict[str, int]:
    """Where the state's fields start in ``st`` (the layout of the module docstring)."""
    names = ("q_prev", "f_prev", "target", "commanded", "probe", "last_dir", "lin", "ang", "dirs")
    sizes = (n, 12, 12, n, n, n, filter_size(n), filter_size(n))
    at, out = HEAD, {}
    for name, size in zip(names, (*sizes, 0), strict=True):
        out[name] = at
        at += size
    return out


def initial_state(
    n: int, priors: tuple[float, float], directions: np.ndarray, sweeps: int
) -> np.ndarray:
    """A run's fresh ``st``: nothing learned, G's covariances prior² I, the probe directions."""
    block = directions.shape[0]
    st = np.zeros(state_size(n, block, sweeps))
    m = n + 1
    fields = state_fields(n)
    for name, prior in zip(("lin", "ang"), priors, strict=True):
        o_P = fields[name] + 1 + 3 * m
        P = st[o_P : o_P + m * m].reshape(m, m)
        P[1:, 1:] = np.eye(n) * prior**2
    st[fields["dirs"] : fields["dirs"] + block * n] = directions.reshape(-1)
    return st


def pack(weights: np.ndarray, constants: dict[str, float], lower, upper) -> np.ndarray:
    """``par``: the packed weights, the constants by their ``X_*`` names, the limits."""
    extra = np.array([float(constants[key]) for key in CONSTANTS])
    return np.concatenate([weights, extra, lower, upper]).astype(float)


@jit
def _step_arrays(q, xm, xt, J6w, Rj, pj, off, par, st, qn, d, w, t, zero):
    # step()'s arguments copied into a one-run workspace (w, t), one core() call.
    load_one_run(q, xm, xt, off, par, st, w, t)
    # zero is a run-time 0: with literal zeros numba would compile core a second time.
    core(rows(w), zero, t, J6w, Rj, pj, zero, zero)
    store_one_run(st, qn, d, w, t)


def workspace(n: int, par_size: int, st_size: int) -> tuple[np.ndarray, np.ndarray]:
    """A one-run, one-iteration workspace for :func:`step`: (row, table)."""
    t, width = one_run_table(n, par_size, st_size, len(DIAG_KEYS) + 1)
    return np.zeros((1, width)), t


def step(q, xm, xt, J6w, Rj, pj, off, par, st, qn, d, ws) -> None:
    """One step on plain arrays, for any reading (noisy, repeated): qn, d written; st updated.

    The arguments are :func:`fpik_pin.kernels.fpi.step`'s (``par`` and ``st`` this kernel's,
    from :meth:`~fpik_pin.solvers.secant.SecantSolver.compiled_step`); ``d`` holds
    :data:`DIAG_KEYS`. The compiled lane runs :func:`core` itself; this is how the tests
    drive the twin with readings a noise-free model plant never gives.
    """
    _step_arrays(q, xm, xt, J6w, Rj, pj, off, par, st, qn, d, ws[0], ws[1], 0)
