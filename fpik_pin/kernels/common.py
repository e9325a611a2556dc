"""The compiled lane's shared pieces: the run-row layout, numba's settings, the helpers.

A run of the compiled lane lives in one row ``W[b]`` of a float array and one row ``tab[b]``
of an int64 table: the table holds n, the offsets of the row's fields (:data:`FIELDS`, sized by
:func:`layout`) and the raw addresses of the Pinocchio arrays the kernels read in place (the
nominal model's joint Jacobians and the frame's parent-joint placement, the plant's parent-joint
placement, a noisy plant's noise drawn ahead). ``W[b, 0]`` is 1 while the run is live, ``W[b, 1]`` the code it stopped with.

A solver's kernel ("core") has the signature ``core(W, b, tab, J6w, Rj, pj, k, i)``: iteration
i at grid point k of run b. It reads q, the measured pose, target k, the frame offset, its
constants and its state at the row's offsets, and writes its proposal to ``qn`` and its
diagnostics to row i of ``diag`` (all columns but the last, which is the driver's step norm).
Judging and committing the proposal is the driver's: :func:`fpik_pin.kernels.commit.commit_rule`,
the one definition of the order "finite, then divergence, then clamp", used by both lanes. The
lockstep loop that calls the kernels is :mod:`fpik_pin.kernels.lockstep`.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from fpik_pin.rotations import DEGENERATE_NORM

#: The fields of a run's row of ``W``, after the header [active, stop code].
FIELDS = (
    "q", "qn", "offset", "plant_offset", "par", "st", "xm", "targets", "q_rec", "m_rec", "diag",
    "limits",
)  # fmt: skip
#: Columns of ``tab``: n, the offsets of FIELDS, the Pinocchio addresses (data.J (6, n), the
#: nominal frame parent joint's rotation and position, the plant's), clamp (1/0), diag width,
#: the address of the plant's noise draws (0: a noise-free plant; see kernels.measure) and
#: their rows (readings); for models with continuous joints (0: none, Pinocchio reads q
#: itself; see kernels.turning) the nominal model's and the plant's Pinocchio configuration
#: (address, size) and map (address), and the map of the joints the commit turns (0: none).
T_N = 0
T_Q, T_QN, T_OFF, T_POFF, T_PAR, T_ST, T_XM, T_TARGETS, T_QREC, T_MREC, T_DIAG, T_LIMITS = range(
    1, 13
)
T_J, T_RJ, T_PJ, T_PRJ, T_PPJ = range(13, 18)
T_CLAMP = 18
T_NDIAG = 19
T_NOISE = 20
T_NOISE_ROWS = 21
T_PIN_Q, T_PIN_NQ, T_PIN_MAP, T_PPIN_Q, T_PPIN_NQ, T_PPIN_MAP = range(22, 28)
T_TURNS = 28
TAB_WIDTH = 29


def layout(
    n: int, grid_points: int, iterations: int, par_size: int, state_size: int, n_diag: int
) -> tuple[dict[str, int], int]:
    """Where each field of a run lives in its row of ``W``, and the row's length.

    Args:
        n: Joints.
        grid_points: K, the run's targets.
        iterations: The run's iterations in all (rows of its diagnostics).
        par_size: Length of the solver's constants.
        state_size: Length of the solver's state and scratch.
        n_diag: Diagnostics per iteration, the driver's step norm included.
    """
    sizes = {
        "q": n,
        "qn": n,
        "offset": 12,
        "plant_offset": 12,
        "par": par_size,
        "st": state_size,
        "xm": 12,
        "targets": 12 * grid_points,
        "q_rec": n * grid_points,
        "m_rec": 12 * grid_points,
        "diag": n_diag * iterations,
        "limits": 2 * n,
    }
    offsets, at = {}, 2
    for name in FIELDS:
        offsets[name] = at
        at += sizes[name]
    return offsets, at


jit = numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
# Helpers are inlined in numba's IR. They work on offsets into row b of w, never on slices:
# a slice is a new array whose reference count numba updates atomically, and in the kernels'
# inner loops that cost more than the arithmetic.
inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")


@inline
def run_offsets(t, b, k):
    """(n, o_q, o_qn, o_xm, o_xt, o_par) of run b at grid point k: where a kernel reads."""
    return t[b, T_N], t[b, T_Q], t[b, T_QN], t[b, T_XM], t[b, T_TARGETS] + 12 * k, t[b, T_PAR]


@inline
def dot(w, b, i, j, m):
    """The dot product of w[b, i:i+m] and w[b, j:j+m], summed in index order."""
    s = 0.0
    for x in range(m):
        s += w[b, i + x] * w[b, j + x]
    return s


@inline
def dot2(w, b, i, j, k, l, m):
    """Two dot products in one loop: independent sums overlap, each keeps dot()'s order."""
    s = t = 0.0
    for x in range(m):
        s += w[b, i + x] * w[b, j + x]
        t += w[b, k + x] * w[b, l + x]
    return s, t


@inline
def frame_pose(Rj, pj, w, b, o_off, o_xn):
    """Frame pose: xn = pose12 of (Rj, pj) ∘ off: the frame's placement from its parent joint's."""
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
    """The linear rows of the frame Jacobian in LOCAL_WORLD_ALIGNED, v_i - p × ω_i.

    Row r of the 3×n block goes to o_lin + r n; the angular rows are J6w[3:].
    """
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
    """P = (F∘X) Rnᵀ; (J12ᵀ F x)_i = ω_i · axial(P) + lin_i · (F∘x_p)."""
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
    """Projection: out = J12ᵀ F x for a pose12 x, without forming the 12×n pose Jacobian."""
    a0, a1, a2, y0, y1, y2 = task_factors(w, b, o_xn, o_F, o_x)
    for i in range(n):
        w[b, o_out + i] = (J6w[3, i] * a0 + J6w[4, i] * a1 + J6w[5, i] * a2) + (
            w[b, o_lin + i] * y0 + w[b, o_lin + n + i] * y1 + w[b, o_lin + 2 * n + i] * y2
        )


@inline
def project2(J6w, w, b, o_lin, o_xn, o_F, o_x, o_out, o_x2, o_out2, n):
    """project() of two poses in one pass over the joints."""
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
    """The plane rotation turning u's direction toward v's: e_a, e_b and the angle.

    The twin of :meth:`fpik_pin.rotations.PlaneRotation.between`; angle 0 is the identity.
    """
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
    # The second Gram-Schmidt pass, as in PlaneRotation.between: for nearly (anti)parallel u
    # and v one pass leaves a component along e_b that makes the rotation non-orthogonal.
    c2 = dot(w, b, o_eb, o_ea, m)
    for j in range(m):
        w[b, o_ea + j] = w[b, o_ea + j] - c2 * w[b, o_eb + j]
    n_perp = math.sqrt(dot(w, b, o_ea, o_ea, m))
    if n_perp <= DEGENERATE_NORM * nv:
        return 0.0
    for j in range(m):
        w[b, o_ea + j] = w[b, o_ea + j] / n_perp
    return math.atan2(n_perp, c)


@inline
def rodrigues(w, b, o_ea, o_eb, s, c1, o_x, o_out, o_gx, m):
    """Rotation applied: out = x + s G x + c1 G² x (out may be x).

    G = e_a e_bᵀ - e_b e_aᵀ, s = sin ξ, c1 = 1 - cos ξ. G² is expanded in general form: the
    listing's e_a, e_b need not be orthonormal.
    """
    ax, bx = dot2(w, b, o_ea, o_x, o_eb, o_x, m)
    for j in range(m):
        w[b, o_gx + j] = w[b, o_ea + j] * bx - w[b, o_eb + j] * ax
    bg, ag = dot2(w, b, o_eb, o_gx, o_ea, o_gx, m)
    for j in range(m):
        w[b, o_out + j] = (
            w[b, o_x + j] + s * w[b, o_gx + j] + c1 * (w[b, o_ea + j] * bg - w[b, o_eb + j] * ag)
        )


@inline
def pose_errors(w, b, o_a, o_b):
    """Position [m] and geodesic orientation [rad] errors between pose12 a and b.

    As :func:`fpik_pin.pose.position_error` and :func:`fpik_pin.pose.orientation_error`:
    the angle of M = R_aᵀ R_b is atan2(|vee(M - Mᵀ)| / 2, (tr M - 1) / 2).
    """
    d2 = 0.0
    for x in range(9, 12):
        d = w[b, o_a + x] - w[b, o_b + x]
        d2 += d * d
    M00 = M01 = M02 = M10 = M11 = M12 = M20 = M21 = M22 = 0.0
    for k in range(3):
        a0 = w[b, o_a + 3 * k]
        a1 = w[b, o_a + 3 * k + 1]
        a2 = w[b, o_a + 3 * k + 2]
        b0 = w[b, o_b + 3 * k]
        b1 = w[b, o_b + 3 * k + 1]
        b2 = w[b, o_b + 3 * k + 2]
        M00 += a0 * b0
        M01 += a0 * b1
        M02 += a0 * b2
        M10 += a1 * b0
        M11 += a1 * b1
        M12 += a1 * b2
        M20 += a2 * b0
        M21 += a2 * b1
        M22 += a2 * b2
    s0 = M21 - M12
    s1 = M02 - M20
    s2 = M10 - M01
    sine = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2) / 2.0
    return math.sqrt(d2), math.atan2(sine, (M00 + M11 + M22 - 1.0) / 2.0)


@jit
def pose12_ok(x, tol):
    """Whether pose12 x (12,) passes :func:`fpik_pin.pose.check_pose12`'s test, fast.

    Finite, max |RᵀR - I| <= tol, det R > 0; a caller that gets False calls check_pose12
    for the error message.
    """
    for j in range(12):
        if not math.isfinite(x[j]):
            return False
    for i in range(3):
        for k in range(3):
            g = x[i] * x[k] + x[3 + i] * x[3 + k] + x[6 + i] * x[6 + k]
            if abs(g - (1.0 if i == k else 0.0)) > tol:
                return False
    det = (
        x[0] * (x[4] * x[8] - x[5] * x[7])
        - x[1] * (x[3] * x[8] - x[5] * x[6])
        + x[2] * (x[3] * x[7] - x[4] * x[6])
    )
    return det > 0.0


#: What :func:`wrap_turns` returns.
WRAP_INSIDE, WRAP_MOVED, WRAP_OUTSIDE = 0, 1, 2


@jit
def wrap_turns(q, lo, hi, turns, out):
    """Turns q's revolute joints (``turns`` 1) by whole turns to just above lo, into ``out``.

    Returns WRAP_INSIDE (out = q: nothing turned, within [lo, hi]), WRAP_MOVED (within
    after turning) or WRAP_OUTSIDE. The turns are ceil((lo - q) / 2π), as numpy computes them.
    """
    moved = False
    inside = True
    two_pi = 2.0 * math.pi
    for j in range(q.size):
        t = np.ceil((lo[j] - q[j]) / two_pi) if turns[j] else 0.0
        v = q[j] + two_pi * t
        out[j] = v
        moved = moved or t != 0.0
        inside = inside and lo[j] <= v <= hi[j]
    if not inside:
        return WRAP_OUTSIDE
    return WRAP_MOVED if moved else WRAP_INSIDE


@intrinsic
def _as_pointer(typingctx, address):
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.PointerType(ir.DoubleType()))

    return sig, codegen


@intrinsic
def _as_int_pointer(typingctx, address):
    sig = types.CPointer(types.int64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.PointerType(ir.IntType(64)))

    return sig, codegen


_DIRECT: dict = {}


def direct(dispatcher, *args):
    """The compiled function of ``dispatcher`` for these arguments' types, as a plain callable.

    Calling it skips numba's dispatch (typing every argument, picking the overload): about
    0.1 µs a call, which the compiled lane pays once per iteration. The caller must pass
    arguments of exactly these types; it is compiled (or loaded from the cache) on first use
    and kept (asking numba again costs some 50 µs).
    """
    key = (dispatcher, tuple(numba.typeof(a) for a in args))
    entry = _DIRECT.get(key)
    if entry is None:
        entry = _DIRECT[key] = dispatcher.compile(key[1])
    return entry


@inline
def load_one_run(q, xm, xt, off, par, st, w, t):
    """A solver's own step call: its arrays copied into a one-run workspace (w, t)."""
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


@inline
def store_one_run(st, qn, d, w, t):
    """The state, the proposal and the diagnostics copied back out of a one-run workspace."""
    for x in range(st.size):
        st[x] = w[0, t[0, T_ST] + x]
    for x in range(qn.size):
        qn[x] = w[0, t[0, T_QN] + x]
    for x in range(d.size):
        d[x] = w[0, t[0, T_DIAG] + x]


def one_run_table(n: int, par_size: int, state_size: int, n_diag: int) -> tuple[np.ndarray, int]:
    """The table of a one-run, one-iteration workspace (a solver's own step call), and width."""
    at, width = layout(n, 1, 1, par_size, state_size, n_diag)
    t = np.zeros((1, TAB_WIDTH), dtype=np.int64)
    t[0, T_N] = n
    t[0, T_Q : T_Q + len(FIELDS)] = [at[name] for name in FIELDS]
    t[0, T_NDIAG] = n_diag
    return t, width
