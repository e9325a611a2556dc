"""The FPI iteration's arithmetic as one kernel call: compiled with numba when it is installed.

One call of :func:`fpi_step` is everything :class:`~fpik_pin.solvers.FPISolver` computes per
iteration once Pinocchio has filled its data: the frame Jacobian in LOCAL_WORLD_ALIGNED from
the joint Jacobians, the projections J̆ᵀ F x without forming the 12×n pose Jacobian, the
counter-rotation N and the abstract rotation as rank-2 updates (no (n+1)×(n+1) matrix), the
tanh limiter, and the step's diagnostics. The caller owns every array (no allocation per
iteration with numba).

Two implementations of the same arithmetic:

* ``fpi_step_numba``: scalar loops, compiled by numba (``None`` when numba is missing),
* ``fpi_step_numpy``: the pure-numpy fallback.

:func:`fpi_step` is the numba one when available (and not disabled by the environment
variable ``FPIK_PIN_NUMBA=0``), else the fallback. They agree to rounding (~1e-15); each is
deterministic. ``fpi_batch_numba`` runs one iteration of many independent runs in one call
(used by :func:`fpik_pin.batch.track_batch`): it reads each run's Pinocchio data through the
raw addresses of its arrays and gives bit-identical results to ``fpi_step_numba`` per run.

Array layouts (n = number of joints):

* ``par`` (float64, ``PAR_F + 12 + n``): the solver's constants, see :func:`pack_params`,
* ``st`` (float64, :func:`state_size`): ``[has_prev, norm_seen, q_prev (n), f_prev (12)]``
  then scratch space,
* ``diag`` (float64, (iterations, 5)): row ``i`` gets ``DIAG_KEYS`` of iteration ``i``.
"""

from __future__ import annotations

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
    return 14 + n + 8 * (n + 1) + 5 * 12 + 2 * max(12, n)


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


def fpi_step_numpy(q, fR, fp, tR, tp, J6w, Rn, pn, par, st, qn, diag, i):
    """One FPI iteration (pure numpy); see the module docstring for the arrays.

    Args:
        q: Current joint position, shape (n,).
        fR: Measured rotation, shape (3, 3).
        fp: Measured position [m], shape (3,).
        tR: Target rotation, shape (3, 3).
        tp: Target position [m], shape (3,).
        J6w: The nominal model's joint Jacobians in the world frame (Pinocchio's ``data.J``
            after ``computeJointJacobians``), shape (6, n).
        Rn: Nominal frame rotation at q, shape (3, 3).
        pn: Nominal frame position at q [m], shape (3,).
        par: Constants (:func:`pack_params`).
        st: State and scratch, updated in place.
        qn: Output: the next q, shape (n,).
        diag: Diagnostics; row ``i`` is written.
        i: The iteration's row of ``diag``.

    Returns:
        ``OK``, ``NON_FINITE`` or ``DIVERGED`` (|q| beyond ``par[PAR_DIV]``).
    """
    n = q.size
    F = par[PAR_F : PAR_F + 12]
    W = par[PAR_F + 12 : PAR_F + 12 + n]
    cr = int(par[PAR_CR])
    measured = np.concatenate((fR.reshape(9), fp))
    target = np.concatenate((tR.reshape(9), tp))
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
    st[0] = 1.0
    st[2 : 2 + n] = q
    st[2 + n : 14 + n] = measured
    diag[i, 0] = 0.0 if rot is None else rot[2]
    diag[i, 1] = angle
    diag[i, 2] = R
    diag[i, 3] = 1.0 if overflow else 0.0
    d = qn - q
    diag[i, 4] = math.sqrt(float(d @ d))
    big = float(np.abs(qn).max())
    if not math.isfinite(big):
        return NON_FINITE
    if big > par[PAR_DIV]:
        return DIVERGED
    return OK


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
fpi_batch_numba = None
if numba is not None:
    jit = numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")

    @jit
    def dot(a, b, m):
        s = 0.0
        for j in range(m):
            s += a[j] * b[j]
        return s

    @jit
    def project(J6w, Rn, pn, F, x, out, n):
        # P = (F∘X) Rnᵀ; (J12ᵀ F x)_i = ω_i · axial(P) + (v_i - pn × ω_i) · (F∘x_p).
        P00 = P01 = P02 = P10 = P11 = P12 = P20 = P21 = P22 = 0.0
        for c in range(3):
            m0 = F[c] * x[c]
            m1 = F[3 + c] * x[3 + c]
            m2 = F[6 + c] * x[6 + c]
            P00 += m0 * Rn[0, c]
            P01 += m0 * Rn[1, c]
            P02 += m0 * Rn[2, c]
            P10 += m1 * Rn[0, c]
            P11 += m1 * Rn[1, c]
            P12 += m1 * Rn[2, c]
            P20 += m2 * Rn[0, c]
            P21 += m2 * Rn[1, c]
            P22 += m2 * Rn[2, c]
        a0 = P21 - P12
        a1 = P02 - P20
        a2 = P10 - P01
        y0 = F[9] * x[9]
        y1 = F[10] * x[10]
        y2 = F[11] * x[11]
        for i in range(n):
            w0 = J6w[3, i]
            w1 = J6w[4, i]
            w2 = J6w[5, i]
            l0 = J6w[0, i] - (pn[1] * w2 - pn[2] * w1)
            l1 = J6w[1, i] - (pn[2] * w0 - pn[0] * w2)
            l2 = J6w[2, i] - (pn[0] * w1 - pn[1] * w0)
            out[i] = (w0 * a0 + w1 * a1 + w2 * a2) + (l0 * y0 + l1 * y1 + l2 * y2)

    @jit
    def between(u, v, m, e_a, e_b):
        nu = math.sqrt(dot(u, u, m))
        nv = math.sqrt(dot(v, v, m))
        if nu < DEGENERATE_NORM or nv < DEGENERATE_NORM:
            return 0.0
        for j in range(m):
            e_b[j] = u[j] / nu
        c = dot(e_b, v, m)
        for j in range(m):
            e_a[j] = v[j] - c * e_b[j]
        n_perp = math.sqrt(dot(e_a, e_a, m))
        if n_perp <= DEGENERATE_NORM * nv:
            return 0.0
        for j in range(m):
            e_a[j] = e_a[j] / n_perp
        return math.atan2(n_perp, c)

    @jit
    def rodrigues(e_a, e_b, angle, x, out, gx, m):
        # out = x + sin ξ G x + (1 - cos ξ) G² x, G = e_a e_bᵀ - e_b e_aᵀ; out may alias x.
        ax = dot(e_a, x, m)
        bx = dot(e_b, x, m)
        for j in range(m):
            gx[j] = e_a[j] * bx - e_b[j] * ax
        bg = dot(e_b, gx, m)
        ag = dot(e_a, gx, m)
        s = math.sin(angle)
        c1 = 1.0 - math.cos(angle)
        for j in range(m):
            out[j] = x[j] + s * gx[j] + c1 * (e_a[j] * bg - e_b[j] * ag)

    @jit
    def core(q, fR, fp, tR, tp, J6w, Rn, pn, par, st, qn, diag, i):
        n = q.size
        F = par[PAR_F : PAR_F + 12]
        W = par[PAR_F + 12 : PAR_F + 12 + n]
        cr = int(par[PAR_CR])
        n1 = n + 1
        q_prev = st[2 : 2 + n]
        f_prev = st[2 + n : 14 + n]
        o = 14 + n
        A = st[o : o + n1]
        B = st[o + n1 : o + 2 * n1]
        C = st[o + 2 * n1 : o + 3 * n1]
        Ao = st[o + 3 * n1 : o + 4 * n1]
        ea = st[o + 4 * n1 : o + 5 * n1]
        eb = st[o + 5 * n1 : o + 6 * n1]
        gx = st[o + 6 * n1 : o + 7 * n1]
        un = st[o + 7 * n1 : o + 8 * n1]
        o2 = o + 8 * n1
        xm = st[o2 : o2 + 12]
        xt = st[o2 + 12 : o2 + 24]
        w12a = st[o2 + 24 : o2 + 36]
        w12b = st[o2 + 36 : o2 + 48]
        g12 = st[o2 + 48 : o2 + 60]
        o3 = o2 + 60
        L = max(12, n)
        na = st[o3 : o3 + L]  # N's plane (12-dim in task space, n-dim in joint space)
        nb = st[o3 + L : o3 + 2 * L]
        for r in range(3):
            for c in range(3):
                xm[3 * r + c] = fR[r, c]
                xt[3 * r + c] = tR[r, c]
            xm[9 + r] = fp[r]
            xt[9 + r] = tp[r]
        n_angle = 0.0
        if cr != 2 and st[0] != 0.0:
            if cr == 0:
                for k in range(12):
                    w12a[k] = xm[k] - f_prev[k]
                project(J6w, Rn, pn, F, w12a, un, n)  # u = J̆ᵀ F Δf
                for j in range(n):
                    gx[j] = q[j] - q_prev[j]  # v = Δq
                n_angle = between(un, gx, n, na, nb)
            else:
                for k in range(12):
                    w12a[k] = xm[k] - f_prev[k]  # u = Δf
                w0 = w1 = w2 = 0.0
                l0 = l1 = l2 = 0.0
                for j in range(n):
                    dq = q[j] - q_prev[j]
                    ww0 = J6w[3, j]
                    ww1 = J6w[4, j]
                    ww2 = J6w[5, j]
                    w0 += ww0 * dq
                    w1 += ww1 * dq
                    w2 += ww2 * dq
                    l0 += (J6w[0, j] - (pn[1] * ww2 - pn[2] * ww1)) * dq
                    l1 += (J6w[1, j] - (pn[2] * ww0 - pn[0] * ww2)) * dq
                    l2 += (J6w[2, j] - (pn[0] * ww1 - pn[1] * ww0)) * dq
                for c in range(3):  # vec_rowmajor([w]x Rn)
                    w12b[c] = -w2 * Rn[1, c] + w1 * Rn[2, c]
                    w12b[3 + c] = w2 * Rn[0, c] - w0 * Rn[2, c]
                    w12b[6 + c] = -w1 * Rn[0, c] + w0 * Rn[1, c]
                w12b[9] = l0
                w12b[10] = l1
                w12b[11] = l2
                n_angle = between(w12a, w12b, 12, na, nb)
        # realized (into A's slot B), desired (into A)
        if n_angle != 0.0 and cr == 1:
            rodrigues(na, nb, n_angle, xm, w12a, g12, 12)
            project(J6w, Rn, pn, F, w12a, B, n)
            rodrigues(na, nb, n_angle, xt, w12a, g12, 12)
            project(J6w, Rn, pn, F, w12a, A, n)
        else:
            project(J6w, Rn, pn, F, xm, B, n)
            project(J6w, Rn, pn, F, xt, A, n)
            if n_angle != 0.0:
                rodrigues(na, nb, n_angle, B, B, gx, n)
                rodrigues(na, nb, n_angle, A, A, gx, n)
        for j in range(n):
            B[j] = W[j] * B[j]
            A[j] = W[j] * A[j]
            C[j] = q[j]
        sa = dot(A, A, n)
        sb = dot(B, B, n)
        sc = dot(C, C, n)
        if par[PAR_RA] > 0:
            R = par[PAR_RA]
        else:
            largest = max(math.sqrt(sb), math.sqrt(sa), math.sqrt(sc))
            st[1] = max(st[1], largest)
            R = max(AUTO_RADIUS_FLOOR, AUTO_RADIUS_MARGIN * st[1])
        R2 = R * R
        A[n] = math.sqrt(abs(R2 - sa))
        B[n] = math.sqrt(abs(R2 - sb))
        C[n] = math.sqrt(abs(R2 - sc))
        overflow = sa > R2 or sb > R2 or sc > R2
        if int(par[PAR_AORTB]) == 0:
            coef = dot(B, A, n1) / dot(B, B, n1)
        else:
            coef = dot(B, B, n1) / R2
        for j in range(n1):
            Ao[j] = A[j] - coef * B[j]
        norm = math.sqrt(dot(Ao, Ao, n1))
        eps = par[PAR_EPS]
        angle = 0.0
        if norm + eps > DEGENERATE_NORM:
            angle = par[PAR_LAMBDA] * math.asin(min(1.0, norm / R))
            if angle != 0.0:
                for j in range(n1):
                    ea[j] = Ao[j] / (eps + norm)
                    eb[j] = B[j] / R
                rodrigues(ea, eb, angle, C, C, gx, n1)
        m = par[PAR_QPP]
        lim = int(par[PAR_LIM])
        step2 = 0.0
        finite = True
        big = 0.0
        for j in range(n):
            if lim == 0:
                v = q[j] + m * np.tanh((C[j] - q[j]) / m)
            elif lim == 1:
                v = m * np.tanh(C[j] / m)
            else:
                v = C[j]
            qn[j] = v
            d = v - q[j]
            step2 += d * d
            if not math.isfinite(v):
                finite = False
            elif abs(v) > big:
                big = abs(v)
        st[0] = 1.0
        for j in range(n):
            q_prev[j] = q[j]
        for k in range(12):
            f_prev[k] = xm[k]
        diag[i, 0] = n_angle
        diag[i, 1] = angle
        diag[i, 2] = R
        diag[i, 3] = 1.0 if overflow else 0.0
        diag[i, 4] = math.sqrt(step2)
        if not finite:
            return NON_FINITE
        if big > par[PAR_DIV]:
            return DIVERGED
        return OK

    @intrinsic
    def _as_pointer(typingctx, address):
        sig = types.CPointer(types.float64)(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], ir.PointerType(ir.DoubleType()))

        return sig, codegen

    @jit
    def batch(addr, Q, QN, tR, tp, par, ST, DIAG, i, active, codes):
        # addr[b]: addresses of the nominal data.J (6, n), Rn, pn and the measured R, p,
        # all column-major (Eigen) memory that Pinocchio updates in place.
        n = Q.shape[1]
        for b in range(Q.shape[0]):
            if not active[b]:
                continue
            J6w = numba.farray(_as_pointer(addr[b, 0]), (6, n))
            Rn = numba.farray(_as_pointer(addr[b, 1]), (3, 3))
            pn = numba.carray(_as_pointer(addr[b, 2]), (3,))
            fR = numba.farray(_as_pointer(addr[b, 3]), (3, 3))
            fp = numba.carray(_as_pointer(addr[b, 4]), (3,))
            code = core(Q[b], fR, fp, tR[b], tp[b], J6w, Rn, pn, par[b], ST[b], QN[b], DIAG[b], i)
            codes[b] = code
            if code == OK:
                for j in range(n):
                    Q[b, j] = QN[b, j]

    fpi_step_numba = core
    fpi_batch_numba = batch

#: The kernel in use: numba's when available, else numpy's.
fpi_step = fpi_step_numba if fpi_step_numba is not None else fpi_step_numpy
#: "numba" or "numpy".
BACKEND = "numba" if fpi_step_numba is not None else "numpy"

__all__ = [
    "BACKEND",
    "DIAG_KEYS",
    "fpi_batch_numba",
    "fpi_step",
    "fpi_step_numba",
    "fpi_step_numpy",
    "pack_params",
    "state_size",
]
