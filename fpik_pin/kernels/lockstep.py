"""The compiled iteration of a lockstep group: measure, the solver's kernel, commit.

Every compiled solver kernel has one entry in :data:`KERNELS` and one branch in
:func:`lockstep_step`. The branch is written out, not passed in as a function: numba caches a
function that calls fixed kernels, while one that takes a kernel as an argument (or closes
over it) is compiled anew in every process (about 2 s) and dispatched slowly.
"""

from __future__ import annotations

import numba
import numpy as np

from fpik_pin.kernels import broyden, dls, fpi, fpi_krylov, jt, pinv, secant, svd
from fpik_pin.kernels.commit import OK, commit_rule
from fpik_pin.kernels.common import (
    T_CLAMP,
    T_DIAG,
    T_J,
    T_LIMITS,
    T_N,
    T_NDIAG,
    T_PIN_Q,
    T_PJ,
    T_PPIN_Q,
    T_Q,
    T_QN,
    T_RJ,
    T_TARGETS,
    T_TURNS,
    T_XM,
    TAB_WIDTH,
    _as_int_pointer,
    _as_pointer,
    inline,
    jit,
    pose_errors,
)
from fpik_pin.kernels.measure import measure
from fpik_pin.kernels.rows import rows
from fpik_pin.kernels.turning import commit_row, store_configurations

#: The compiled kernels, by the number the lockstep loop knows them by.
KERNELS = (
    fpi.core, jt.core, pinv.core, dls.core, svd.core, fpi_krylov.core, broyden.core, secant.core,
)  # fmt: skip


def kernel_id(core) -> int:
    """The number of a registered kernel.

    Raises:
        KeyError: ``core`` is not in :data:`KERNELS`.
    """
    for index, known in enumerate(KERNELS):
        if known is core:
            return index
    raise KeyError(f"kernel {core!r} is not registered in fpik_pin.kernels.lockstep.KERNELS")


@inline
def advance(tab, W, b, i, k, kernel):
    """Run b's kernel (numbered ``kernel``) and the commit rule; returns the rule's code.

    The step's norm goes to the last diagnostics column; a run whose proposal fails the rule
    stops with its code in ``W[b, 1]``. A committed q goes on to the Pinocchio configurations
    of the run's models with continuous joints (:mod:`fpik_pin.kernels.turning`), whose rule
    the commit then is when the table names turning joints (``T_TURNS``).
    """
    n = tab[b, T_N]
    J6w = numba.farray(_as_pointer(tab[b, T_J]), (6, n))
    Rj = numba.farray(_as_pointer(tab[b, T_RJ]), (3, 3))
    pj = numba.carray(_as_pointer(tab[b, T_PJ]), (3,))
    w = rows(W)  # the kernels index the workspace without numba's negative-index test
    if kernel == 0:
        fpi.core(w, b, tab, J6w, Rj, pj, k, i)
    elif kernel == 1:
        jt.core(w, b, tab, J6w, Rj, pj, k, i)
    elif kernel == 2:
        pinv.core(w, b, tab, J6w, Rj, pj, k, i)
    elif kernel == 3:
        dls.core(w, b, tab, J6w, Rj, pj, k, i)
    elif kernel == 4:
        svd.core(w, b, tab, J6w, Rj, pj, k, i)
    elif kernel == 5:
        fpi_krylov.core(w, b, tab, J6w, Rj, pj, k, i)
    elif kernel == 6:
        broyden.core(w, b, tab, J6w, Rj, pj, k, i)
    elif kernel == 7:
        secant.core(w, b, tab, J6w, Rj, pj, k, i)
    row = W[b]
    o_qn = tab[b, T_QN]
    if tab[b, T_TURNS] == 0:
        code, norm = commit_rule(
            row, o_qn, row, tab[b, T_Q], row, tab[b, T_LIMITS], n, tab[b, T_CLAMP] != 0,
            row, o_qn,
        )  # fmt: skip
    else:  # continuous joints: the rule on angles less whole turns (kernels.turning)
        code, norm = commit_row(tab, W, b)
    W[b, tab[b, T_DIAG] + tab[b, T_NDIAG] * (i + 1) - 1] = norm
    if code == OK:
        o_q = tab[b, T_Q]
        for j in range(n):
            W[b, o_q + j] = W[b, o_qn + j]
        if tab[b, T_PIN_Q] != 0 or tab[b, T_PPIN_Q] != 0:  # continuous joints
            store_configurations(tab, W, b)
    else:
        W[b, 0] = 0.0
        W[b, 1] = code
    return code


@jit
def lockstep_step(tab, W, i, k, kernel):
    """Iteration i (at grid point k) of every live run of a group; returns how many stopped.

    Measures each live run's plant (from the Pinocchio data its ``forwardKinematics``
    filled; reading i, as the reading at q0 is 0), then :func:`advance`.
    """
    stopped = 0
    for b in range(W.shape[0]):
        if W[b, 0] == 0.0:
            continue
        measure(tab, b, W, tab[b, T_XM], i)
        if advance(tab, W, b, i, k, kernel) != OK:
            stopped += 1
    return stopped


#: A lane's context (int64, :data:`CTX_SIZE`): the addresses and rows of its table and
#: workspace, the workspace's width, its kernel's number, the next iteration and grid point.
CTX_TAB, CTX_W, CTX_RUNS, CTX_WIDTH, CTX_KERNEL, CTX_I, CTX_K = range(7)
CTX_SIZE = 7


def context(tab: np.ndarray, W: np.ndarray, kernel: int) -> np.ndarray:
    """The context of :func:`lockstep_next` for a group's table and workspace.

    The caller keeps ``tab`` and ``W`` alive: the context holds only their addresses.
    """
    if not (tab.flags.c_contiguous and tab.dtype == np.int64 and tab.shape[1] == TAB_WIDTH):
        raise RuntimeError(f"a lockstep table must be C-ordered int64 of width {TAB_WIDTH}")
    if not (W.flags.c_contiguous and W.dtype == np.float64 and len(W) == len(tab)):
        raise RuntimeError("a lockstep workspace must be C-ordered float64, a row per run")
    ctx = np.zeros(CTX_SIZE, dtype=np.int64)
    ctx[CTX_TAB], ctx[CTX_W] = tab.ctypes.data, W.ctypes.data
    ctx[CTX_RUNS], ctx[CTX_WIDTH], ctx[CTX_KERNEL] = W.shape[0], W.shape[1], kernel
    return ctx


@jit
def lockstep_next(ctx):
    """:func:`lockstep_step` at the context's iteration and grid point; returns how many stopped.

    When none stopped the context's iteration counts on, so a caller's loop passes one small
    array and no integers (each argument costs numba's dispatch some 40 ns).
    """
    B = ctx[CTX_RUNS]
    tab = numba.carray(_as_int_pointer(ctx[CTX_TAB]), (B, TAB_WIDTH))
    W = numba.carray(_as_pointer(ctx[CTX_W]), (B, ctx[CTX_WIDTH]))
    i = ctx[CTX_I]
    stopped = lockstep_step(tab, W, i, ctx[CTX_K], ctx[CTX_KERNEL])
    if stopped == 0:
        ctx[CTX_I] = i + 1
    return stopped


#: What :func:`point_step` returns besides a stop (the commit rule's code, negated).
STEPPED, REACHED, STALLED = 0, 1, 2
#: A point-IK start makes progress when its error falls below (1 - this) × its best so far.
STALL_GAIN = 0.01


@jit
def point_step(tab, W, i, kernel, tol_p, tol_o, probe):
    """Point IK's iteration i of the one run of ``W`` (a noise-free plant): measure, test, step.

    Returns :data:`REACHED` when the measured pose is within tol_p [m] and tol_o [rad] of the
    target (nothing stepped), :data:`STALLED` when ``probe = [patience, best, since]`` says
    the error has not improved by :data:`STALL_GAIN` in ``patience`` iterations (patience 0:
    never), minus the commit rule's code when the step was refused, else :data:`STEPPED`.
    The error for stalls is max(position / tol_p, orientation / tol_o).
    """
    measure(tab, 0, W, tab[0, T_XM], 0)
    ep, eo = pose_errors(W, 0, tab[0, T_TARGETS], tab[0, T_XM])
    if ep <= tol_p and eo <= tol_o:
        return REACHED
    if probe[0] > 0:
        e = max(ep / tol_p, eo / tol_o)
        if e < probe[1] * (1.0 - STALL_GAIN):
            probe[1] = e
            probe[2] = i
        elif i - probe[2] >= probe[0]:
            return STALLED
    code = advance(tab, W, 0, i, 0, kernel)
    return STEPPED if code == OK else -code


@jit
def point_errors(tab, W):
    """The one run's measured pose at its q (into its xm) and its errors to the target."""
    measure(tab, 0, W, tab[0, T_XM], 0)
    return pose_errors(W, 0, tab[0, T_TARGETS], tab[0, T_XM])
