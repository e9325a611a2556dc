"""Compiled twins (numba) of the readable algorithms, and the compiled lane they run in.

* :mod:`~fpik_pin.kernels.common`: the run-row layout and the numba helpers every kernel
  shares.
* :mod:`~fpik_pin.kernels.commit`: the driver's rule for a proposal (finite, then divergence,
  then the joint-limit clamp).
* :mod:`~fpik_pin.kernels.lockstep`: the loop that calls a solver's kernel for every run of a
  group.
* :mod:`~fpik_pin.kernels.measure`: the plant's reading (its frame pose, then its noise).
* :mod:`~fpik_pin.kernels.turning`: continuous joints: q written as Pinocchio's configuration
  (cos, sin), the commit rule on angles less whole turns.
* :mod:`~fpik_pin.kernels.fpi`: the paper's FPI step, twin of
  :func:`fpik_pin.solvers.fpi.reference_step`.

A solver opts into the compiled lane through :meth:`fpik_pin.solvers.base.Solver.compiled_step`.
"""
