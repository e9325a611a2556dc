"""``calibrate``: from measured poses to identified corrections, checked and explained.

1. The structural base parameters (:mod:`.selection`): the regressor on a rich reference set
   of random poses (seeded, independent of the data) is reduced by pivoted QR. What
   drops out is redundant for any poses: 4n + 6 remain for a revolute chain with full poses,
   4n + 3 with positions only.
2. The data's own regressor, restricted to those, is reduced the same way: what drops out now
   is identifiable in principle but not excited by these data.
3. Levenberg-Marquardt (:mod:`.identification`) over what remains, from the nominal model;
   under a robust ``loss``, reweighted until the weights settle (:mod:`.robust`).
4. Both selections are repeated at the estimate (the regressor depends on the parameters:
   e.g. a tool point that lies on the last joint's axis in the nominal model but not in the
   real arm); when they change, the fit is repeated from the estimate, at most
   :data:`MAX_ROUNDS` fits in all. A selection that returns to columns already fitted (it
   alternates between nearly equal columns) keeps the last fit, and the result is always the
   last fit with the selection it was made on.
"""

from __future__ import annotations

import inspect
import math
import time
import warnings
from collections.abc import Iterable
from dataclasses import asdict
from typing import Any

import numpy as np

from fpik_pin import checks
from fpik_pin.calibration.data import (
    check_follows_arm,
    check_samples,
    limits_note,
    load_pairs,
    split_holdout,
)
from fpik_pin.calibration.identification import (
    STOPS,
    Samples,
    regressor,
    residuals_and_jacobian,
)
from fpik_pin.calibration.parameters import DEFAULT_GROUPS, Parameterization, check_prior
from fpik_pin.calibration.plausible import (
    MAX_CORRECTION,
    check_change,
    check_max_correction,
    check_near,
    model_change,
)
from fpik_pin.calibration.reduction import RANK_TOL, condition_number
from fpik_pin.calibration.result import CalibrationParameter, CalibrationResult, Residuals
from fpik_pin.calibration.robust import (
    CHI2_999,
    CHI2_MEDIAN,
    DOWN_WEIGHT,
    check_loss,
    outlier_bound,
    robust_fit,
    sample_noise,
)
from fpik_pin.calibration.selection import reference_samples, select
from fpik_pin.exceptions import ParameterError
from fpik_pin.pose import orientation_error
from fpik_pin.robot import Robot
from fpik_pin.tracking import TrackResult

#: Condition number of the identified columns above which the result warns.
COND_WARN = 1e6
#: An identified parameter whose standard deviation moves the tool at random poses by more
#: than this many position noise stds is reported as poorly determined.
POOR_EFFECT = 10.0
#: A fit whose robust residual scale (from the median sample, ≈ 1 when the noise stds given
#: are right, whatever a few outliers do) exceeds this is named in a warning: the noise is
#: larger than stated, or the model cannot explain the data.
MISFIT_SCALE = 3.0
#: Selection rounds at most (selection at the nominal model, then at each estimate).
MAX_ROUNDS = 3
#: At most this many Levenberg-Marquardt steps per round (max_iter).
MAX_LM_STEPS = 10**6
#: The smallest rank_tol: near machine epsilon rounding errors count as rank (at 1e-14 the
#: panda's position data gained a 32nd base parameter, at 1e-16 its 34 pose ones became 47).
RANK_TOL_MIN = 1e-12


class CalibrationWarning(UserWarning):
    """Data that identify the model poorly (conditioning, unexcited parameters)."""


def _residuals(param: Parameterization, x: np.ndarray, data: Samples) -> Residuals:
    R, pos = param.predict(x, data.q)
    perr = np.linalg.norm(data.p - pos, axis=1)
    if data.measure == "position":
        return Residuals(perr, np.full(len(perr), math.nan))
    model = np.concatenate((R.reshape(-1, 9), pos), axis=1)
    meas = np.concatenate((data.R.reshape(-1, 9), data.p), axis=1)
    return Residuals(perr, orientation_error(model, meas))


def calibrate(
    robot: Robot,
    q: Any,
    measured: Any,
    *,
    measure: str | None = None,
    params: Iterable[str] | str = DEFAULT_GROUPS,
    sigma_position: float = 1e-4,
    sigma_rotation: float = 1e-4,
    holdout: float = 0.0,
    rng: np.random.Generator | None = None,
    rank_tol: float = RANK_TOL,
    max_iter: int = 100,
    max_correction: tuple[float, ...] | None = MAX_CORRECTION,
    prior: tuple[float, float] | None = None,
    loss: str = "linear",
) -> CalibrationResult:
    """Identifies kinematic corrections of ``robot`` from measured poses.

    Args:
        robot: The nominal model.
        q: Joint coordinates of the samples, (N, nq) [rad or m].
        measured: What the sensor measured there: (N, 12) pose12 rows or (N, 3) positions
            [m], in the sensor's frame (the robot's base frame unless ``base`` is asked for).
        measure: ``"pose"`` or ``"position"`` (default from the columns; pose rows may be
            used as positions only).
        params: Parameter groups, names or a comma string: ``placements`` (each joint's
            placement, 6 per joint), ``offsets`` (joint zero offsets), ``tool`` (the
            end-effector frame, 6), ``base`` (registration of the sensor's frame, 6).
        sigma_position: Position noise std [m], in [1e-15, 1000]: weighs position residuals.
        sigma_rotation: Rotation noise std [rad], in [1e-15, π]: weighs orientation
            residuals.
        holdout: Fraction of the samples kept out of the fit and used to validate it.
        rng: Chooses the held-out samples (default: seed 0).
        rank_tol: Relative tolerance of the base-parameter selection, in [1e-12, 1].
        max_iter: Levenberg-Marquardt steps per round.
        max_correction: (shift, turn, size), (shift, turn) (the default size) or None (no
            bound): the corrected model's predictions at random poses may differ from the
            nominal's by at most shift x the arm's reach (RMS position) and, with poses, turn
            [rad] (RMS orientation), and the arm's size (the spread of its tool positions) may
            grow or shrink by a factor 1 + size at most; the base registration is left out.
            More means data of another arm, frame, units or joint order; the default
            (:data:`~fpik_pin.calibration.plausible.MAX_CORRECTION`, (0.5, 1.0, 0.2)) leaves
            a factor 2 to model errors as large as the paper's nominal arm's
            (:mod:`~fpik_pin.calibration.plausible`).
        prior: None (default), or (shift, turn): a Gaussian prior centred on the nominal
            model, every correction parameter in m with std ``shift`` [m], every one in rad
            with std ``turn`` [rad] (the base registration free): the fit is the most probable
            model, which keeps parameters the data hardly determine near nominal instead of
            letting noise set them. Their table rows name it (``prior``); the stds are then
            the posterior ones.
        loss: ``linear`` (default: least squares), or a robust loss that down-weighs samples
            beyond the outlier bound: ``huber``, ``soft_l1``, ``cauchy`` or ``trim`` (left
            out); see :mod:`~fpik_pin.calibration.robust`. The result records it and each
            fitted sample's weight; its stds are then those of the weighted fit.

    Returns:
        The result (its ``warnings`` are also issued as :class:`CalibrationWarning`).

    Raises:
        ConfigurationError / PoseError: Malformed q or measurements, or data that do not
            belong to this robot (positions farther from its predictions than its reach,
            corrections beyond ``max_correction``).
        ParameterError: Unknown groups, bad noise levels or holdout, or too few samples for
            the parameters asked.
    """
    t0 = time.perf_counter()
    checks.robot("robot", robot)
    rank_tol = checks.real("rank_tol", rank_tol, least=RANK_TOL_MIN, most=1)
    max_iter = checks.whole("max_iter", max_iter, 1, MAX_LM_STEPS)
    max_correction = check_max_correction(max_correction)
    prior = check_prior(prior)
    loss = check_loss(loss)
    if rng is not None:
        checks.generator("rng", rng)
    samples = check_samples(
        robot,
        q,
        measured,
        measure=measure,
        sigma_position=sigma_position,
        sigma_rotation=sigma_rotation,
    )
    param = Parameterization(robot, params)
    weights = param.prior_weights(prior)
    rng = rng if rng is not None else np.random.default_rng(0)
    train_idx, hold_idx = split_holdout(len(samples.q), holdout, rng)
    data = samples.subset(train_idx)
    rows = data.rows
    x = np.zeros(len(param))
    before = _residuals(param, x, data)
    if "base" not in param.groups:
        check_near(robot, float(np.median(before.position)))
    check_follows_arm(robot, param.predict(x, data.q)[1], data)
    ref = reference_samples(robot, data, max(2 * math.ceil(len(param) / rows) + 10, 30))
    base, chosen, reasons = select(param, x, data, ref, rank_tol)
    if len(data.q) * rows < len(base):
        need = math.ceil(len(base) / rows)
        raise ParameterError(
            f"too few poses: {len(data.q)} fitted samples give {len(data.q) * rows} equations "
            f"for {len(base)} base parameters; at least {need} {data.measure} samples are needed"
        )
    iterations, stop, sample_w = 0, "nothing", None
    tried = [set(chosen)]
    for round_ in range(MAX_ROUNDS):
        fit, sample_w = robust_fit(
            param, x, data, chosen, loss=loss, max_iter=max_iter, prior=weights, start=sample_w
        )
        x, iterations, stop = fit.x, iterations + fit.iterations, fit.stop
        if round_ == MAX_ROUNDS - 1:
            break  # the result is a fit on the selection it reports, never a zeroed one
        # At the estimate, and with the weights the fit ended with (robust loss).
        new_base, new_chosen, new_reasons = select(param, x, data, ref, rank_tol, sample_w)
        if new_chosen == chosen and new_base == base:
            reasons = new_reasons
            break
        if set(new_chosen) != set(chosen) and set(new_chosen) in tried:
            # The selection alternates between columns that are nearly one direction at the
            # estimates (e.g. two tool components that move a point close to the last joint's
            # axis alike): switching back would only undo this fit. The same columns in
            # another pivoting order are fitted again: a fresh start refines a converged fit.
            break
        tried.append(set(new_chosen))
        base, chosen, reasons = new_base, new_chosen, new_reasons
        dropped = [j for j in range(len(param)) if j not in chosen]
        x[dropped] = 0.0
    # What the fit changed, at random poses and without the base registration.
    unregistered = np.where([spec.group == "base" for spec in param.specs], 0.0, x)
    R_nom, p_nom = param.predict(np.zeros(len(param)), ref.q)
    R_cal, p_cal = param.predict(unregistered, ref.q)
    pose = data.measure == "pose"
    change = model_change(robot, (R_nom, p_nom), (R_cal if pose else None, p_cal))
    check_change(robot, change, max_correction)
    after = _residuals(param, x, data)
    r, J = residuals_and_jacobian(param, x, data)
    per_sample = (r**2).sum(axis=1)
    if sample_w is None:
        ssr, equations = float(r.reshape(-1) @ r.reshape(-1)), r.size
    else:
        # The weighted fit's covariance; its scale from the influences ψ_i = w_i r_i (bounded
        # or zero for outliers) over the equations the weights leave (robust.py).
        ssr, equations = float(sample_w**2 @ per_sample), float(sample_w.sum()) * rows
        J = J * np.sqrt(sample_w)[:, None, None]
    Js = J.reshape(r.size, -1)[:, chosen]
    dof = equations - len(chosen)
    scale = math.sqrt(ssr / dof) if dof > 0 else math.nan
    std = np.full(len(param), math.nan)
    effect = np.full(len(param), math.nan)
    predicted = math.nan
    if chosen and dof > 0:
        # With a prior, the posterior covariance: its rows join the data's.
        Jc = Js if weights is None else np.vstack((Js, np.diag(weights[chosen])))
        _, s, Vt = np.linalg.svd(Jc, full_matrices=False)
        # The covariance is W Wᵀ: squares of W's products are never negative (the covariance
        # formed and sandwiched rounded below zero for nearly dependent columns).
        W = scale * (Vt.T / s)
        std[chosen] = np.sqrt(np.sum(W**2, axis=1))
        # What the uncertainty means at random poses: the tool position's std there [m].
        Jp = regressor(param, x, ref)[:, :3][:, :, chosen] * data.sigma_position
        predicted = math.sqrt(float(np.mean(np.sum((Jp @ W) ** 2, axis=(1, 2)))))
        effect[chosen] = std[chosen] * np.sqrt(np.mean((Jp**2).sum(axis=1), axis=0))
    cond = condition_number(Js)
    noise = sample_noise(per_sample, rows)
    outliers = per_sample > outlier_bound(per_sample, rows)
    sample_w = np.ones(len(data.q)) if sample_w is None else sample_w
    names = param.names
    table = [
        CalibrationParameter(
            name=spec.name,
            group=spec.group,
            unit=spec.unit,
            value=float(x[j]),
            std=float(std[j]),
            effect=float(effect[j]),
            identified=j in chosen,
            prior=float(1.0 / weights[j]) if weights is not None and weights[j] > 0 else math.nan,
            reason="" if j in chosen else reasons.get(j, ("redundant", []))[0],
            redundant_with=[names[k] for k in reasons.get(j, ("", []))[1]]
            if j not in chosen
            else [],
        )
        for j, spec in enumerate(param.specs)
    ]
    notes = [note for note in (limits_note(robot, samples.q),) if note]
    unexcited = [p.name for p in table if p.reason == "not excited"]
    if unexcited:
        notes.append(
            f"the data identify {len(chosen)} of the {len(base)} base parameters; not excited "
            f"(identifiable from other poses): {', '.join(unexcited)}"
        )
    poor = [p for p in table if p.identified and p.effect > POOR_EFFECT * data.sigma_position]
    if poor:
        poor.sort(key=lambda p: -p.effect)
        listed = ", ".join(f"{p.name} (±{p.effect:.2g} m)" for p in poor[:8])
        more = f" and {len(poor) - 8} more" if len(poor) > 8 else ""
        notes.append(
            f"poorly determined by these data (their uncertainty alone moves the tool by more "
            f"than {POOR_EFFECT:g} x the position noise at random poses): {listed}{more}"
        )
    if cond > COND_WARN:
        notes.append(
            f"poorly conditioned data: condition number {cond:.3g} > {COND_WARN:g}; the "
            "identified values are sensitive to noise (use more varied poses, e.g. "
            "excitation_poses(..., method='d-optimal'))"
        )
    if not STOPS[stop][0]:
        what = "the robust fit" if stop == "reweighting" else "Levenberg-Marquardt"
        notes.append(
            f"{what} did not converge: it stopped by {stop!r} ({STOPS[stop][1]}); "
            "the identified values may not be a minimum of the fit"
        )
    if np.any(outliers):
        down = int(np.count_nonzero(sample_w < DOWN_WEIGHT))
        by = f" ({down} down-weighted by the {loss} loss)" if loss != "linear" else ""
        notes.append(f"{int(outliers.sum())} sample(s) flagged as outliers{by}")
    if noise > MISFIT_SCALE:
        notes.append(
            f"the fit leaves residuals of {noise:.3g} x the noise stds given (median sample; "
            f"position RMS {after.summary()['position_rms']:.3g} m): the noise is larger than "
            "stated, or the model cannot explain the data (errors no kinematic model "
            "expresses, such as compliance; data of another arm or in another joint order)"
        )
    for note in notes:
        warnings.warn(note, CalibrationWarning, stacklevel=2)
    hb = ha = None
    if len(hold_idx):
        held = samples.subset(hold_idx)
        hb, ha = _residuals(param, np.zeros(len(param)), held), _residuals(param, x, held)
    joints, tool, base_twist = param.corrections(x)
    return CalibrationResult(
        robot_info={
            "name": robot.name,
            "source": robot.source,
            "frame": robot.frame,
            "nq": robot.nq,
            "joint_names": list(robot.joint_names),
            "locked_joints": dict(robot.locked_joints),
        },
        groups=list(param.groups),
        measure=data.measure,
        sigma_position=data.sigma_position,
        sigma_rotation=data.sigma_rotation,
        parameters=table,
        joint_corrections=joints,
        tool_correction=tool,
        base_correction=base_twist,
        rank=len(chosen),
        structural_rank=len(base),
        n_parameters=len(param),
        condition=cond,
        residual_scale=scale,
        predicted_error=predicted,
        converged=STOPS[stop][0],
        stop=stop,
        iterations=iterations,
        before=before,
        after=after,
        outliers=outliers,
        loss=loss,
        weights=sample_w,
        max_correction=max_correction,
        prior=prior,
        holdout_before=hb,
        holdout_after=ha,
        train_index=train_idx,
        holdout_index=hold_idx,
        warnings=notes,
        wall_time=time.perf_counter() - t0,
        model_change=asdict(change),
        nominal_urdf=robot.urdf_xml,
        package_dirs=list(robot.package_dirs),
    )


def calibrate_results(
    robot: Robot,
    results: Iterable[str | TrackResult] | str | TrackResult,
    *,
    iterations: bool | None = None,
    **options: Any,
) -> CalibrationResult:
    """:func:`calibrate` from tracking results (objects or ``.npz`` files) or pose CSV files.

    Args:
        robot: The nominal model the runs used.
        results: One source or several.
        iterations: Use every iteration's pair (True), the grid points' (False), or the
            richer record available (None).
        **options: Passed to :func:`calibrate` (its keyword arguments).

    Raises:
        ParameterError: An option :func:`calibrate` does not take (the valid ones named),
            and everything :func:`calibrate` raises.
    """
    valid = [
        name
        for name, p in inspect.signature(calibrate).parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    ]
    unknown = [name for name in options if name not in valid]
    if unknown:
        s = "s" if len(unknown) > 1 else ""
        raise ParameterError(
            f"calibrate_results got unknown option{s} {', '.join(map(repr, unknown))}; "
            f"options: {', '.join(valid)}"
        )
    if isinstance(results, (str, TrackResult)) or not isinstance(results, Iterable):
        results = [results]
    q, measured = load_pairs(robot, results, iterations=iterations)
    return calibrate(robot, q, measured, **options)


__all__ = [
    "CHI2_999",
    "CHI2_MEDIAN",
    "COND_WARN",
    "CalibrationWarning",
    "calibrate",
    "calibrate_results",
]
