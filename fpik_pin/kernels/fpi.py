"""The paper's FPI step compiled: the twin of :func:`fpik_pin.solvers.fpi.reference_step`.

Per iteration, once Pinocchio has run ``computeJointJacobians`` on the nominal model: the
frame's placement from its parent joint's, the linear rows of the frame Jacobian, the
projections J̆ᵀ F x without forming the 12×n pose Jacobian, the counter-rotation N and the
abstract rotation as rank-2 updates (no (n+1)×(n+1) matrix), the tanh limiter, and the
diagnostics. Layout and helpers: :mod:`fpik_pin.kernels.common`.

Arrays (n joints): ``par`` (:func:`pack_params`) the constants; ``st`` (:func:`state_size`)
``[has_prev, norm_seen, q_prev (n), f_prev (12)]`` then scratch.
"""

from __future__ import annotations

import math

import numpy as np

from fpik_pin.kernels.common import (
    DEGENERATE_NORM,
    T_DIAG,
    T_NDIAG,
    T_OFF,
    T_PAR,
    T_Q,
    T_QN,
    T_ST,
    T_TARGETS,
    T_XM,
    between,
    dot,
    dot2,
    frame_pose,
    frame_rows,
    jit,
    load_one_run,
    one_run_table,
    project,
    project2,
    rodrigues,
    store_one_run,
)
from fpik_pin.kernels.rows import rows

#: Offsets in ``par``.
PAR_CR, PAR_LIM, PAR_AORTB, PAR_RA, PAR_LAMBDA, PAR_EPS, PAR_QPP, PAR_F = range(8)
#: Counter-rotation, limiter and A⊥B codes stored in ``par``.
CR_CODES = {"joint": 0, "task": 1, "off": 2}
LIM_CODES = {"step": 0, "position": 1, "off": 2}
AORTB_CODES = {"orthogonal": 0, "listing": 1}
#: The kernel's diagnostics, in order; the driver's ``step_norm`` follows them.
DIAG_KEYS = ("n_angle", "abstract_angle", "radius", "overflow")
#: The paper's radius, the floor of ``R_a="auto"``, and the auto radius' margin.
AUTO_RADIUS_FLOOR = 100.0
AUTO_RADIUS_MARGIN = 2.0


def pack_params(
    *,
    counter_rotation: str,
    limiter: str,
    aortb: str,
    R_a: float | None,
    lambda_a: float,
    eps_a: float,
    q_pp_max: float,
    F: np.ndarray,
    W: np.ndarray,
) -> np.ndarray:
    """The solver's constants as one float array (``R_a=None`` means ``"auto"``)."""
    head = [
        CR_CODES[counter_rotation],
        LIM_CODES[limiter],
        AORTB_CODES[aortb],
        -1.0 if R_a is None else float(R_a),
        lambda_a,
        eps_a,
        q_pp_max,
    ]
    return np.concatenate([np.array(head, dtype=float), F, W]).astype(float)


def state_size(n: int) -> int:
    """Length of the ``st`` array for n joints (state, then scratch)."""
    return 14 + n + 8 * (n + 1) + 5 * 12 + 3 * n + 2 * max(12, n)


@jit
def core(w, b, t, J6w, Rj, pj, k, i):
    """Iteration i of run b at grid point k (see :mod:`fpik_pin.kernels.common`)."""
    n = t[b, 0]
    o_q = t[b, T_Q]
    o_qn = t[b, T_QN]
    o_xm = t[b, T_XM]
    o_xt = t[b, T_TARGETS] + 12 * k
    o_p = t[b, T_PAR]
    o_st = t[b, T_ST]
    o_d = t[b, T_DIAG] + t[b, T_NDIAG] * i
    o_F = o_p + PAR_F
    o_W = o_F + 12
    cr = int(w[b, o_p + PAR_CR])
    n1 = n + 1
    o_qp = o_st + 2
    o_fp = o_st + 2 + n
    o = o_st + 14 + n
    o_A = o
    o_B = o + n1
    o_C = o + 2 * n1
    o_Ao = o + 3 * n1
    o_ea = o + 4 * n1
    o_eb = o + 5 * n1
    o_gx = o + 6 * n1
    o_un = o + 7 * n1
    o2 = o + 8 * n1
    o_xn = o2
    o_12a = o2 + 12
    o_12b = o2 + 24
    o_g12 = o2 + 36
    o_lin = o2 + 60
    o_na = o_lin + 3 * n  # N's plane (12-dim in task space, n-dim in joint space)
    o_nb = o_na + max(12, n)
    frame_pose(Rj, pj, w, b, t[b, T_OFF], o_xn)
    frame_rows(J6w, w, b, o_xn, o_lin, n)
    n_angle = 0.0
    if cr != 2 and w[b, o_st] != 0.0:
        for x in range(12):
            w[b, o_12a + x] = w[b, o_xm + x] - w[b, o_fp + x]  # Δf
        if cr == 0:
            project(J6w, w, b, o_lin, o_xn, o_F, o_12a, o_un, n)  # u = J̆ᵀ F Δf
            for j in range(n):
                w[b, o_gx + j] = w[b, o_q + j] - w[b, o_qp + j]  # v = Δq
            n_angle = between(w, b, o_un, o_gx, n, o_na, o_nb)
        else:
            w0 = w1 = w2 = 0.0
            l0 = l1 = l2 = 0.0
            for j in range(n):
                dq = w[b, o_q + j] - w[b, o_qp + j]
                w0 += J6w[3, j] * dq
                w1 += J6w[4, j] * dq
                w2 += J6w[5, j] * dq
                l0 += w[b, o_lin + j] * dq
                l1 += w[b, o_lin + n + j] * dq
                l2 += w[b, o_lin + 2 * n + j] * dq
            for c in range(3):  # vec_rowmajor([w]x Rn)
                r0 = w[b, o_xn + c]
                r1 = w[b, o_xn + 3 + c]
                r2 = w[b, o_xn + 6 + c]
                w[b, o_12b + c] = -w2 * r1 + w1 * r2
                w[b, o_12b + 3 + c] = w2 * r0 - w0 * r2
                w[b, o_12b + 6 + c] = -w1 * r0 + w0 * r1
            w[b, o_12b + 9] = l0
            w[b, o_12b + 10] = l1
            w[b, o_12b + 11] = l2
            n_angle = between(w, b, o_12a, o_12b, 12, o_na, o_nb)  # Δf onto J̆ Δq
    # realized into B, desired into A
    if n_angle != 0.0:
        s = math.sin(n_angle)
        c1 = 1.0 - math.cos(n_angle)
        if cr == 1:
            rodrigues(w, b, o_na, o_nb, s, c1, o_xm, o_12a, o_g12, 12)
            rodrigues(w, b, o_na, o_nb, s, c1, o_xt, o_12b, o_g12, 12)
            project2(J6w, w, b, o_lin, o_xn, o_F, o_12a, o_B, o_12b, o_A, n)
        else:
            project2(J6w, w, b, o_lin, o_xn, o_F, o_xm, o_B, o_xt, o_A, n)
            rodrigues(w, b, o_na, o_nb, s, c1, o_B, o_B, o_gx, n)
            rodrigues(w, b, o_na, o_nb, s, c1, o_A, o_A, o_gx, n)
    else:
        project2(J6w, w, b, o_lin, o_xn, o_F, o_xm, o_B, o_xt, o_A, n)
    for j in range(n):
        w[b, o_B + j] = w[b, o_W + j] * w[b, o_B + j]
        w[b, o_A + j] = w[b, o_W + j] * w[b, o_A + j]
        w[b, o_C + j] = w[b, o_q + j]
    sa, sb = dot2(w, b, o_A, o_A, o_B, o_B, n)
    sc = dot(w, b, o_C, o_C, n)
    if w[b, o_p + PAR_RA] > 0:
        R = w[b, o_p + PAR_RA]
    else:
        largest = max(math.sqrt(sb), math.sqrt(sa), math.sqrt(sc))
        w[b, o_st + 1] = max(w[b, o_st + 1], largest)
        R = max(AUTO_RADIUS_FLOOR, AUTO_RADIUS_MARGIN * w[b, o_st + 1])
    R2 = R * R
    w[b, o_A + n] = math.sqrt(abs(R2 - sa))
    w[b, o_B + n] = math.sqrt(abs(R2 - sb))
    w[b, o_C + n] = math.sqrt(abs(R2 - sc))
    overflow = sa > R2 or sb > R2 or sc > R2
    if int(w[b, o_p + PAR_AORTB]) == 0:
        ba, bb = dot2(w, b, o_B, o_A, o_B, o_B, n1)
        coef = ba / bb
    else:
        coef = dot(w, b, o_B, o_B, n1) / R2
    for j in range(n1):
        w[b, o_Ao + j] = w[b, o_A + j] - coef * w[b, o_B + j]
    norm = math.sqrt(dot(w, b, o_Ao, o_Ao, n1))
    eps = w[b, o_p + PAR_EPS]
    angle = 0.0
    if norm + eps > DEGENERATE_NORM:
        angle = w[b, o_p + PAR_LAMBDA] * math.asin(min(1.0, norm / R))
        if angle != 0.0:
            for j in range(n1):
                w[b, o_ea + j] = w[b, o_Ao + j] / (eps + norm)
                w[b, o_eb + j] = w[b, o_B + j] / R
            s = math.sin(angle)
            c1 = 1.0 - math.cos(angle)
            rodrigues(w, b, o_ea, o_eb, s, c1, o_C, o_C, o_gx, n1)
    m = w[b, o_p + PAR_QPP]
    lim = int(w[b, o_p + PAR_LIM])
    for j in range(n):
        qj = w[b, o_q + j]
        if lim == 0:
            v = qj + m * np.tanh((w[b, o_C + j] - qj) / m)
        elif lim == 1:
            v = m * np.tanh(w[b, o_C + j] / m)
        else:
            v = w[b, o_C + j]
        w[b, o_qn + j] = v
    w[b, o_st] = 1.0
    for j in range(n):
        w[b, o_qp + j] = w[b, o_q + j]
    for x in range(12):
        w[b, o_fp + x] = w[b, o_xm + x]
    w[b, o_d] = n_angle
    w[b, o_d + 1] = angle
    w[b, o_d + 2] = R
    w[b, o_d + 3] = 1.0 if overflow else 0.0


@jit
def _step_arrays(q, xm, xt, J6w, Rj, pj, off, par, st, qn, d, w, t, zero):
    # step()'s arguments copied into a one-run workspace (w, t), one core() call.
    load_one_run(q, xm, xt, off, par, st, w, t)
    # zero is a run-time 0: with literal zeros numba would compile core a second time.
    core(rows(w), zero, t, J6w, Rj, pj, zero, zero)
    store_one_run(st, qn, d, w, t)


def workspace(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A one-run, one-iteration workspace for :func:`step` with n joints: (row, table)."""
    t, width = one_run_table(n, PAR_F + 12 + n, state_size(n), len(DIAG_KEYS) + 1)
    return np.zeros((1, width)), t


def step(q, xm, xt, J6w, Rj, pj, off, par, st, qn, d, ws) -> None:
    """One FPI step on plain arrays: the proposal into qn, the diagnostics into d.

    Args:
        q: Current joint position, shape (n,).
        xm: The measured pose f(q), pose12 (12,).
        xt: The target pose, pose12 (12,).
        J6w: The nominal model's joint Jacobians in the world frame (Pinocchio's ``data.J``
            after ``computeJointJacobians``), shape (6, n).
        Rj: Rotation of the frame's parent joint at q (nominal model), shape (3, 3).
        pj: Position of the frame's parent joint at q [m], shape (3,).
        off: The frame's fixed placement in its parent joint, pose12 (12,).
        par: Constants (:func:`pack_params`).
        st: State and scratch (:func:`state_size`), updated in place.
        qn: Output: the proposed next q, shape (n,) (not yet judged or clamped).
        d: Output: :data:`DIAG_KEYS`, shape (4,).
        ws: A workspace from :func:`workspace`, used by one caller at a time.
    """
    _step_arrays(q, xm, xt, J6w, Rj, pj, off, par, st, qn, d, ws[0], ws[1], 0)
