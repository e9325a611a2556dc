"""The FPI iteration's arithmetic as one kernel call: compiled with numba when it is installed.

One call of :func:`fpi_step` is everything :class:`~fpik_pin.solvers.FPISolver` computes per
iteration once Pinocchio has run ``computeJointJacobians`` on the nominal model: the frame's
placement from its parent joint's, the frame Jacobian in LOCAL_WORLD_ALIGNED from the joint
Jacobians, the projections J̆ᵀ F x without forming the 12×n pose Jacobian, the
counter-rotation N and the abstract rotation as rank-2 updates (no (n+1)×(n+1) matrix), the
tanh limiter, and the step's diagnostics. The caller owns every array.

Two implementations of the same arithmetic:

* ``fpi_step_numba``: the compiled kernel (scalar loops, numba) behind a Python entry point
  with the fallback's contract; it copies its arguments into a one-run workspace
  (:func:`step_workspace`, allocated per call unless the caller passes one). ``None`` when
  numba is missing.
* ``fpi_step_numpy``: the pure-numpy fallback.

:func:`fpi_step` is the numba one when available (and not disabled by the environment
variable ``FPIK_PIN_NUMBA=0``), else the fallback. They agree to rounding (~1e-15); each is
deterministic.

``fused_step`` / ``fused_record`` (compiled; ``fused_step_numpy`` / ``fused_record_numpy``
without numba) drive whole tracking runs, one or many in lockstep
(:func:`fpik_pin.tracking.track`, :func:`fpik_pin.batch.track_batch`): one call makes one
iteration of every run, reading each run's Pinocchio results through the raw addresses of
their arrays, and keeping everything else of the run in one row of a float array
(:func:`fused_layout`); nothing is allocated per iteration. Two array arguments keep numba's
per-call dispatch small.

Array layouts (n = number of joints):

* ``par`` (float64, ``PAR_F + 12 + n``): the solver's constants, see :func:`pack_params`,
* ``st`` (float64, :func:`state_size`): ``[has_prev, norm_seen, q_prev (n), f_prev (12)]``
  then scratch space,
* ``d`` (float64, 5): the step's ``DIAG_KEYS``.
"""

from __future__ import annotations

import functools
import math
import os

import numpy as np

#: Below this norm a vector has no direction (same as :data:`fpik_pin.rotations.DEGENERATE_NORM`).
DEGENERATE_NORM = 1e-14
#: Offsets in ``par``.
PAR_CR, PAR_LIM, PAR_AORTB, PAR_RA, PAR_LAMBDA, PAR_EPS, PAR_QPP, PAR_DIV, PAR_F = range(9)
#: Counter-rotation, limiter and A⊥B codes stored in ``par``.
CR_CODES = {"joint": 0, "task": 1, "off": 2}
LIM_CODES = {"step": 0, "position": 1, "off": 2}
AORTB_CODES = {"orthogonal": 0, "listing": 1}
#: Columns of ``diag``, in the order the tracking driver reports them.
DIAG_KEYS = ("n_angle", "abstract_angle", "radius", "overflow", "step_norm")
#: Return codes of a step.
OK, NON_FINITE, DIVERGED = 0, 1, 2
#: The paper's radius, the floor of ``R_a="auto"`` (see :mod:`fpik_pin.solvers.fpi`).
AUTO_RADIUS_FLOOR = 100.0
AUTO_RADIUS_MARGIN = 2.0
#: A fused run's row of ``W`` starts with [active (1/0), stop code]; then the fields below.
FUSED_FIELDS = (
    "q", "qn", "offset", "plant_offset", "par", "st", "xm", "targets", "q_rec", "m_rec", "diag",
    "limits",
)  # fmt: skip
#: Columns of a fused run's row of ``tab`` (int64): n, the offsets of FUSED_FIELDS in its row
#: of ``W``, then the addresses of the nominal model's data.J (6, n) and the rotation and
#: position of the frame's parent joint, in the nominal model's data and in the plant's (all
#: Eigen column-major), then 1 to clamp the step into the joint limits (lower, upper at
#: "limits"), else 0.
T_N = 0
T_Q, T_QN, T_OFF, T_POFF, T_PAR, T_ST, T_XM, T_TARGETS, T_QREC, T_MREC, T_DIAG, T_LIMITS = range(
    1, 13
)
T_J, T_RJ, T_PJ, T_PRJ, T_PPJ = range(13, 18)
T_CLAMP = 18
TAB_WIDTH = 19


def pack_params(
    *,
    counter_rotation: str,
    limiter: str,
    aortb: str,
    R_a: float | None,
    lambda_a: float,
    eps_a: float,
    q_pp_max: float,
    diverged_q: float,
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
        diverged_q,
    ]
    return np.concatenate([np.array(head, dtype=float), F, W]).astype(float)


def state_size(n: int) -> int:
    """Length of the ``st`` array for n joints (state, then scratch)."""
    return 14 + n + 8 * (n + 1) + 5 * 12 + 3 * n + 2 * max(12, n)


def fused_layout(n: int, grid_points: int, iterations: int) -> tuple[dict[str, int], int]:
    """Where each field of a fused run lives in its row of ``W``, and the row's length.

    Args:
        n: Joints.
        grid_points: K, the targets of the run (pose12 rows).
        iterations: The run's iterations in all (rows of its diagnostics).
    """
    sizes = {
        "q": n,
        "qn": n,
        "offset": 12,
        "plant_offset": 12,
        "par": PAR_F + 12 + n,
        "st": state_size(n),
        "xm": 12,
        "targets": 12 * grid_points,
        "q_rec": n * grid_points,
        "m_rec": 12 * grid_points,
        "diag": len(DIAG_KEYS) * iterations,
        "limits": 2 * n,
    }
    offsets, at = {}, 2
    for name in FUSED_FIELDS:
        offsets[name] = at
        at += sizes[name]
    return offsets, at


def _numpy_frame(Rj, pj, off):
    """The frame's rotation and position from its parent joint's placement (numpy)."""
    return Rj @ off[:9].reshape(3, 3), pj + Rj @ off[9:]


def _numpy_frame_rows(J6w, pn):
    """(angular rows, linear rows of the frame Jacobian in LOCAL_WORLD_ALIGNED) (numpy)."""
    skew = np.array([[0.0, -pn[2], pn[1]], [pn[2], 0.0, -pn[0]], [-pn[1], pn[0], 0.0]])
    return J6w[3:], J6w[:3] - skew @ J6w[3:]


def _numpy_project(ang, lin, Rn, F, x):
    """J̆ᵀ F x for a pose12 x, without forming the 12×n pose Jacobian (numpy)."""
    P = (F[:9] * x[:9]).reshape(3, 3) @ Rn.T
    a = np.array([P[2, 1] - P[1, 2], P[0, 2] - P[2, 0], P[1, 0] - P[0, 1]])
    return a @ ang + (F[9:] * x[9:]) @ lin


def _numpy_between(u, v):
    nu = math.sqrt(float(u @ u))
    nv = math.sqrt(float(v @ v))
    if nu < DEGENERATE_NORM or nv < DEGENERATE_NORM:
        return None
    e_b = u / nu
    c = float(e_b @ v)
    v_perp = v - c * e_b
    n_perp = math.sqrt(float(v_perp @ v_perp))
    if n_perp <= DEGENERATE_NORM * nv:
        return None
    return v_perp / n_perp, e_b, math.atan2(n_perp, c)


def _numpy_rodrigues(e_a, e_b, angle, x):
    gx = e_a * float(e_b @ x) - e_b * float(e_a @ x)
    g2x = e_a * float(e_b @ gx) - e_b * float(e_a @ gx)
    return x + math.sin(angle) * gx + (1.0 - math.cos(angle)) * g2x


def fpi_step_numpy(q, xm, xt, J6w, Rj, pj, off, par, st, qn, d, workspace=None, limits=None):
    """One FPI iteration (pure numpy); see the module docstring for the arrays.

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
        st: State and scratch, updated in place.
        qn: Output: the next q, shape (n,).
        d: Output: the step's diagnostics ``DIAG_KEYS``, shape (5,).
        workspace: Scratch for the compiled version (:func:`step_workspace`); unused here.
        limits: (lower, upper) to clamp the next q into, after the finite and divergence
            checks (the fused loop's ``joint_limits="clamp"``); None: no clamping.

    Returns:
        ``OK``, ``NON_FINITE`` or ``DIVERGED`` (|q| beyond ``par[PAR_DIV]``).
    """
    n = q.size
    F = par[PAR_F : PAR_F + 12]
    W = par[PAR_F + 12 : PAR_F + 12 + n]
    cr = int(par[PAR_CR])
    measured = np.asarray(xm, dtype=float)
    target = np.asarray(xt, dtype=float)
    Rn, pn = _numpy_frame(Rj, pj, off)
    ang, lin = _numpy_frame_rows(J6w, pn)
    rot = None
    if cr != CR_CODES["off"] and st[0] != 0.0:
        dq = q - st[2 : 2 + n]
        df = measured - st[2 + n : 14 + n]
        if cr == CR_CODES["joint"]:
            rot = _numpy_between(_numpy_project(ang, lin, Rn, F, df), dq)
        else:
            w = ang @ dq
            S = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
            Jdq = np.concatenate(((S @ Rn).reshape(9), lin @ dq))
            rot = _numpy_between(df, Jdq)
    proj = []
    for pose in (measured, target):
        if rot is not None and cr == CR_CODES["task"]:
            pose = _numpy_rodrigues(*rot, pose)
        v = _numpy_project(ang, lin, Rn, F, pose)
        if rot is not None and cr == CR_CODES["joint"]:
            v = _numpy_rodrigues(*rot, v)
        proj.append(W * v)
    realized, desired = proj
    if par[PAR_RA] > 0:
        R = float(par[PAR_RA])
    else:
        largest = max(math.sqrt(float(v @ v)) for v in (realized, desired, q))
        st[1] = max(st[1], largest)
        R = max(AUTO_RADIUS_FLOOR, AUTO_RADIUS_MARGIN * st[1])
    R2 = R * R
    aug = []
    overflow = False
    for v in (desired, realized, q):
        sq = float(v @ v)
        a = np.empty(n + 1)
        a[:n] = v
        a[n] = math.sqrt(abs(R2 - sq))
        aug.append(a)
        overflow = overflow or sq > R2
    A, B, C = aug
    if int(par[PAR_AORTB]) == AORTB_CODES["orthogonal"]:
        AortB = A - (float(B @ A) / float(B @ B)) * B
    else:
        AortB = A - (float(B @ B) / R2) * B
    norm = math.sqrt(float(AortB @ AortB))
    eps = float(par[PAR_EPS])
    angle = 0.0
    transformed = C
    if norm + eps > DEGENERATE_NORM:
        angle = float(par[PAR_LAMBDA]) * math.asin(min(1.0, norm / R))
        if angle != 0.0:
            transformed = _numpy_rodrigues(AortB / (eps + norm), B / R, angle, C)
    proposed = transformed[:n]
    m = float(par[PAR_QPP])
    lim = int(par[PAR_LIM])
    if lim == LIM_CODES["step"]:
        qn[:] = q + m * np.tanh((proposed - q) / m)
    elif lim == LIM_CODES["position"]:
        qn[:] = m * np.tanh(proposed / m)
    else:
        qn[:] = proposed
    ok = np.isfinite(qn)
    finite = bool(ok.all())
    big = float(np.abs(qn[ok]).max(initial=0.0))  # divergence: judged on the proposal
    if limits is not None:
        np.clip(qn, limits[0], limits[1], out=qn, where=ok)
    st[0] = 1.0
    st[2 : 2 + n] = q
    st[2 + n : 14 + n] = measured
    d[0] = 0.0 if rot is None else rot[2]
    d[1] = angle
    d[2] = R
    d[3] = 1.0 if overflow else 0.0
    step = qn - q
    d[4] = math.sqrt(float(step @ step))
    if not finite:
        return NON_FINITE
    if big > par[PAR_DIV]:
        return DIVERGED
    return OK


def fused_step_numpy(tab, W, i, k, views):
    """``fused_step`` without numba: the same loop over runs, with :func:`fpi_step_numpy`.

    ``views[b]`` holds run b's Pinocchio arrays that ``tab`` addresses (data.J, the nominal
    and the plant's parent-joint rotation and position), since numpy reads no raw address.
    """
    stopped = 0
    for b, (J, Rj, pj, plant_R, plant_p) in enumerate(views):
        t, w = tab[b], W[b]
        if w[0] == 0.0:
            continue
        _numpy_measure(t, w, plant_R, plant_p, t[T_XM])
        n, o_xt, o_d = t[T_N], t[T_TARGETS] + 12 * k, t[T_DIAG] + len(DIAG_KEYS) * i
        q, qn = w[t[T_Q] : t[T_Q] + n], w[t[T_QN] : t[T_QN] + n]
        o_lim = t[T_LIMITS]
        limits = (w[o_lim : o_lim + n], w[o_lim + n : o_lim + 2 * n]) if t[T_CLAMP] else None
        code = fpi_step_numpy(
            q, w[t[T_XM] : t[T_XM] + 12], w[o_xt : o_xt + 12], J, Rj, pj,
            w[t[T_OFF] : t[T_OFF] + 12], w[t[T_PAR] : t[T_ST]], w[t[T_ST] : t[T_XM]], qn,
            w[o_d : o_d + len(DIAG_KEYS)], limits=limits,
        )  # fmt: skip
        if code == OK:
            q[:] = qn
        else:
            w[0], w[1] = 0.0, code
            stopped += 1
    return stopped


def fused_record_numpy(tab, W, k, views):
    """``fused_record`` without numba (see :func:`fused_step_numpy`)."""
    for b, (_, _, _, plant_R, plant_p) in enumerate(views):
        t, w = tab[b], W[b]
        if w[0] == 0.0:
            continue
        n = t[T_N]
        w[t[T_QREC] + n * k : t[T_QREC] + n * (k + 1)] = w[t[T_Q] : t[T_Q] + n]
        _numpy_measure(t, w, plant_R, plant_p, t[T_MREC] + 12 * k)


def _numpy_measure(t, w, plant_R, plant_p, o):
    R, p = _numpy_frame(plant_R, plant_p, w[t[T_POFF] : t[T_POFF] + 12])
    w[o : o + 9] = R.reshape(9)
    w[o + 9 : o + 12] = p


def _numba_wanted() -> bool:
    return os.environ.get("FPIK_PIN_NUMBA", "1") != "0"


try:
    if not _numba_wanted():
        raise ImportError("disabled by FPIK_PIN_NUMBA=0")
    import numba
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic
except ImportError:  # numba is an optional extra
    numba = None

fpi_step_numba = None
fused_step = None
fused_record = None
if numba is not None:
    jit = numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
    # Helpers are inlined in numba's IR. Everything works on offsets into the run's row b of
    # the workspace w, never on slices: a slice is a new array whose reference count numba
    # updates atomically, and that cost more than the arithmetic.
    inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")

    @inline
    def dot(w, b, i, j, m):
        s = 0.0
        for x in range(m):
            s += w[b, i + x] * w[b, j + x]
        return s

    @inline
    def dot2(w, b, i, j, k, l, m):
        # Two dot products in one loop: independent sums overlap, each keeps dot()'s order.
        s = t = 0.0
        for x in range(m):
            s += w[b, i + x] * w[b, j + x]
            t += w[b, k + x] * w[b, l + x]
        return s, t

    @inline
    def frame_pose(Rj, pj, w, b, o_off, o_xn):
        # xn = pose12 of (Rj, pj) ∘ off: the frame's placement from its parent joint's.
        for r in range(3):
            a0 = Rj[r, 0]
            a1 = Rj[r, 1]
            a2 = Rj[r, 2]
            for c in range(3):
                w[b, o_xn + 3 * r + c] = (
                    a0 * w[b, o_off + c] + a1 * w[b, o_off + 3 + c] + a2 * w[b, o_off + 6 + c]
                )
            w[b, o_xn + 9 + r] = pj[r] + (
                a0 * w[b, o_off + 9] + a1 * w[b, o_off + 10] + a2 * w[b, o_off + 11]
            )

    @inline
    def frame_rows(J6w, w, b, o_xn, o_lin, n):
        # The linear rows of the frame Jacobian in LOCAL_WORLD_ALIGNED, v_i - p × ω_i, once
        # per iteration (row r of the 3×n block at o_lin + r n).
        p0 = w[b, o_xn + 9]
        p1 = w[b, o_xn + 10]
        p2 = w[b, o_xn + 11]
        for i in range(n):
            w0 = J6w[3, i]
            w1 = J6w[4, i]
            w2 = J6w[5, i]
            w[b, o_lin + i] = J6w[0, i] - (p1 * w2 - p2 * w1)
            w[b, o_lin + n + i] = J6w[1, i] - (p2 * w0 - p0 * w2)
            w[b, o_lin + 2 * n + i] = J6w[2, i] - (p0 * w1 - p1 * w0)

    @inline
    def task_factors(w, b, o_xn, o_F, o_x):
        # P = (F∘X) Rnᵀ; (J12ᵀ F x)_i = ω_i · axial(P) + lin_i · (F∘x_p).
        P00 = P01 = P02 = P10 = P11 = P12 = P20 = P21 = P22 = 0.0
        for c in range(3):
            m0 = w[b, o_F + c] * w[b, o_x + c]
            m1 = w[b, o_F + 3 + c] * w[b, o_x + 3 + c]
            m2 = w[b, o_F + 6 + c] * w[b, o_x + 6 + c]
            r0 = w[b, o_xn + c]
            r1 = w[b, o_xn + 3 + c]
            r2 = w[b, o_xn + 6 + c]
            P00 += m0 * r0
            P01 += m0 * r1
            P02 += m0 * r2
            P10 += m1 * r0
            P11 += m1 * r1
            P12 += m1 * r2
            P20 += m2 * r0
            P21 += m2 * r1
            P22 += m2 * r2
        return (
            P21 - P12,
            P02 - P20,
            P10 - P01,
            w[b, o_F + 9] * w[b, o_x + 9],
            w[b, o_F + 10] * w[b, o_x + 10],
            w[b, o_F + 11] * w[b, o_x + 11],
        )

    @inline
    def project(J6w, w, b, o_lin, o_xn, o_F, o_x, o_out, n):
        a0, a1, a2, y0, y1, y2 = task_factors(w, b, o_xn, o_F, o_x)
        for i in range(n):
            w[b, o_out + i] = (J6w[3, i] * a0 + J6w[4, i] * a1 + J6w[5, i] * a2) + (
                w[b, o_lin + i] * y0 + w[b, o_lin + n + i] * y1 + w[b, o_lin + 2 * n + i] * y2
            )

    @inline
    def project2(J6w, w, b, o_lin, o_xn, o_F, o_x, o_out, o_x2, o_out2, n):
        # project() of two poses in one pass over the joints.
        a0, a1, a2, y0, y1, y2 = task_factors(w, b, o_xn, o_F, o_x)
        c0, c1, c2, z0, z1, z2 = task_factors(w, b, o_xn, o_F, o_x2)
        for i in range(n):
            w0 = J6w[3, i]
            w1 = J6w[4, i]
            w2 = J6w[5, i]
            l0 = w[b, o_lin + i]
            l1 = w[b, o_lin + n + i]
            l2 = w[b, o_lin + 2 * n + i]
            w[b, o_out + i] = (w0 * a0 + w1 * a1 + w2 * a2) + (l0 * y0 + l1 * y1 + l2 * y2)
            w[b, o_out2 + i] = (w0 * c0 + w1 * c1 + w2 * c2) + (l0 * z0 + l1 * z1 + l2 * z2)

    @inline
    def between(w, b, o_u, o_v, m, o_ea, o_eb):
        # The plane rotation taking u's direction to v's: e_a, e_b and the angle (0: none).
        uu, vv = dot2(w, b, o_u, o_u, o_v, o_v, m)
        nu = math.sqrt(uu)
        nv = math.sqrt(vv)
        if nu < DEGENERATE_NORM or nv < DEGENERATE_NORM:
            return 0.0
        for j in range(m):
            w[b, o_eb + j] = w[b, o_u + j] / nu
        c = dot(w, b, o_eb, o_v, m)
        for j in range(m):
            w[b, o_ea + j] = w[b, o_v + j] - c * w[b, o_eb + j]
        n_perp = math.sqrt(dot(w, b, o_ea, o_ea, m))
        if n_perp <= DEGENERATE_NORM * nv:
            return 0.0
        for j in range(m):
            w[b, o_ea + j] = w[b, o_ea + j] / n_perp
        return math.atan2(n_perp, c)

    @inline
    def rodrigues(w, b, o_ea, o_eb, s, c1, o_x, o_out, o_gx, m):
        # out = x + s G x + c1 G² x, G = e_a e_bᵀ - e_b e_aᵀ, s = sin ξ, c1 = 1 - cos ξ;
        # out may be x.
        ax, bx = dot2(w, b, o_ea, o_x, o_eb, o_x, m)
        for j in range(m):
            w[b, o_gx + j] = w[b, o_ea + j] * bx - w[b, o_eb + j] * ax
        bg, ag = dot2(w, b, o_eb, o_gx, o_ea, o_gx, m)
        for j in range(m):
            w[b, o_out + j] = (
                w[b, o_x + j]
                + s * w[b, o_gx + j]
                + c1 * (w[b, o_ea + j] * bg - w[b, o_eb + j] * ag)
            )

    @jit
    def core(w, b, t, J6w, Rj, pj, k, i):
        # Iteration i of run b at grid point k: reads q, the measured pose, target k, the
        # frame offset, par and st at the offsets in t[b]; writes qn, st and diag row i.
        n = t[b, T_N]
        o_q = t[b, T_Q]
        o_qn = t[b, T_QN]
        o_xm = t[b, T_XM]
        o_xt = t[b, T_TARGETS] + 12 * k
        o_p = t[b, T_PAR]
        o_st = t[b, T_ST]
        o_d = t[b, T_DIAG] + len(DIAG_KEYS) * i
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
        clamp = t[b, T_CLAMP] != 0
        o_lo = t[b, T_LIMITS]
        step2 = 0.0
        finite = True
        big = 0.0
        for j in range(n):
            qj = w[b, o_q + j]
            if lim == 0:
                v = qj + m * np.tanh((w[b, o_C + j] - qj) / m)
            elif lim == 1:
                v = m * np.tanh(w[b, o_C + j] / m)
            else:
                v = w[b, o_C + j]
            if not math.isfinite(v):
                finite = False
            else:
                big = max(big, abs(v))  # divergence is judged on the proposal, unclamped
                if clamp:  # the driver's joint_limits="clamp", in the same order as there
                    v = min(max(v, w[b, o_lo + j]), w[b, o_lo + n + j])
            w[b, o_qn + j] = v
            dj = v - qj
            step2 += dj * dj
        w[b, o_st] = 1.0
        for j in range(n):
            w[b, o_qp + j] = w[b, o_q + j]
        for x in range(12):
            w[b, o_fp + x] = w[b, o_xm + x]
        w[b, o_d] = n_angle
        w[b, o_d + 1] = angle
        w[b, o_d + 2] = R
        w[b, o_d + 3] = 1.0 if overflow else 0.0
        w[b, o_d + 4] = math.sqrt(step2)
        if not finite:
            return NON_FINITE
        if big > w[b, o_p + PAR_DIV]:
            return DIVERGED
        return OK

    @jit
    def _step_arrays(q, xm, xt, J6w, Rj, pj, off, par, st, qn, d, w, t, zero):
        # fpi_step's arguments copied into a one-run workspace (w, t), one core() call.
        for x in range(q.size):
            w[0, t[0, T_Q] + x] = q[x]
        for x in range(12):
            w[0, t[0, T_XM] + x] = xm[x]
            w[0, t[0, T_TARGETS] + x] = xt[x]
            w[0, t[0, T_OFF] + x] = off[x]
        for x in range(par.size):
            w[0, t[0, T_PAR] + x] = par[x]
        for x in range(st.size):
            w[0, t[0, T_ST] + x] = st[x]
        # zero is a run-time 0: with literal zeros numba would compile core a second time.
        code = core(w, zero, t, J6w, Rj, pj, zero, zero)
        for x in range(st.size):
            st[x] = w[0, t[0, T_ST] + x]
        for x in range(q.size):
            qn[x] = w[0, t[0, T_QN] + x]
        for x in range(d.size):
            d[x] = w[0, t[0, T_DIAG] + x]
        return code

    @intrinsic
    def _as_pointer(typingctx, address):
        sig = types.CPointer(types.float64)(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], ir.PointerType(ir.DoubleType()))

        return sig, codegen

    @inline
    def measure(tab, b, W, o):
        # The plant's frame pose12 at W[b, o]: its parent joint's placement, which the plant's
        # forwardKinematics wrote into Pinocchio's memory, composed with the frame offset.
        Rj = numba.farray(_as_pointer(tab[b, T_PRJ]), (3, 3))
        pj = numba.carray(_as_pointer(tab[b, T_PPJ]), (3,))
        frame_pose(Rj, pj, W, b, tab[b, T_POFF], o)

    @jit
    def _fused_step(tab, W, i, k):
        # Iteration i (at grid point k) of every active run; returns how many stopped.
        stopped = 0
        for b in range(W.shape[0]):
            if W[b, 0] == 0.0:
                continue
            n = tab[b, T_N]
            measure(tab, b, W, tab[b, T_XM])
            J6w = numba.farray(_as_pointer(tab[b, T_J]), (6, n))
            Rj = numba.farray(_as_pointer(tab[b, T_RJ]), (3, 3))
            pj = numba.carray(_as_pointer(tab[b, T_PJ]), (3,))
            code = core(W, b, tab, J6w, Rj, pj, k, i)
            if code == OK:
                o_q = tab[b, T_Q]
                o_qn = tab[b, T_QN]
                for j in range(n):
                    W[b, o_q + j] = W[b, o_qn + j]
            else:
                W[b, 0] = 0.0
                W[b, 1] = code
                stopped += 1
        return stopped

    @jit
    def _fused_record(tab, W, k):
        # Grid point k's joint position and measured pose of every active run.
        for b in range(W.shape[0]):
            if W[b, 0] == 0.0:
                continue
            n = tab[b, T_N]
            at = tab[b, T_QREC] + n * k
            for j in range(n):
                W[b, at + j] = W[b, tab[b, T_Q] + j]
            measure(tab, b, W, tab[b, T_MREC] + 12 * k)

    def _fpi_step_numba(q, xm, xt, J6w, Rj, pj, off, par, st, qn, d, workspace=None, limits=None):
        """:func:`fpi_step_numpy`'s contract, computed by the compiled kernel."""
        w, t = workspace if workspace is not None else step_workspace(q.size)
        if limits is not None:
            n = q.size
            t = t.copy()  # the shared table says "no clamping"
            t[0, T_CLAMP] = 1
            w[0, t[0, T_LIMITS] : t[0, T_LIMITS] + n] = limits[0]
            w[0, t[0, T_LIMITS] + n : t[0, T_LIMITS] + 2 * n] = limits[1]
        return _step_arrays(q, xm, xt, J6w, Rj, pj, off, par, st, qn, d, w, t, 0)

    fpi_step_numba = _fpi_step_numba
    fused_step = _fused_step
    fused_record = _fused_record


def step_workspace(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A one-run, one-iteration workspace for n joints: (float row, its table).

    ``fpi_step_numba`` writes its inputs into it; one workspace serves one caller at a time.
    """
    w = np.zeros((1, _one_run_layout(n)[1]))
    return w, _one_run_layout(n)[0]


@functools.cache
def _one_run_layout(n: int) -> tuple[np.ndarray, int]:
    # The table is only read, so one per n is shared.
    at, width = fused_layout(n, 1, 1)
    t = np.zeros((1, TAB_WIDTH), dtype=np.int64)
    t[0, T_N] = n
    t[0, T_Q : T_Q + len(FUSED_FIELDS)] = [at[name] for name in FUSED_FIELDS]
    return t, width


#: The kernel in use: numba's when available, else numpy's.
fpi_step = fpi_step_numba if fpi_step_numba is not None else fpi_step_numpy
#: "numba" or "numpy".
BACKEND = "numba" if fpi_step_numba is not None else "numpy"

__all__ = [
    "BACKEND",
    "DIAG_KEYS",
    "fpi_step",
    "fpi_step_numba",
    "fpi_step_numpy",
    "fused_layout",
    "fused_record",
    "fused_record_numpy",
    "fused_step",
    "fused_step_numpy",
    "pack_params",
    "state_size",
    "step_workspace",
]
