"""``fpik track``'s verdict on a run: metrics.json's numbers, pass or fail, and what to try."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from fpik_pin.cli import say
from fpik_pin.metrics import DROPPED_WARN
from fpik_pin.robot import Robot
from fpik_pin.robot.reach import reach


def rotation_weighted(F: Any) -> bool:
    """Whether the task weights F (1 or 12 values, None: the default 1) weight any rotation."""
    if F is None:
        return True
    F = np.atleast_1d(np.asarray(F, dtype=float))
    return bool(np.any(F[:9] > 0)) if F.size == 12 else bool(F[0] > 0)


def run_metrics(result, args, tol_position: float, solver_F: Any = None) -> dict[str, Any]:
    """The per-run numbers of metrics.json, with pass/fail and where it failed."""
    from fpik_pin.metrics import summary

    K = len(result.s)
    skip = args.first_points if K > args.first_points else 0
    m = summary(result, skip=skip)
    pe, oe = result.position_error[skip:], result.orientation_error[skip:]
    s = result.s[skip:]
    judged = rotation_weighted(solver_F)  # a position-only task is judged on its position
    bad = (pe > tol_position) | ((oe > args.tol_orientation) & judged)
    out: dict[str, Any] = {
        **m,
        "warmup_points": skip,
        "tol_position": tol_position,
        "tol_orientation": args.tol_orientation,
        "orientation_judged": judged,
        "points_over_tolerance": int(bad.sum()),
        "first_over_tolerance_s": float(s[bad][0]) if bad.any() else None,
        "position_max_s": float(s[int(np.argmax(pe))]) if pe.size else None,
        "orientation_max_s": float(s[int(np.argmax(oe))]) if oe.size else None,
        "passed": bool(result.ok and not bad.any() and K > 0),
    }
    steps = result.joint_steps[skip:]
    out["peak_joint_step_s"] = float(s[int(np.argmax(steps))]) if steps.size else None
    out["warnings"] = list(result.warnings)
    return out


def failure_line(result, m: dict[str, Any]) -> str:
    """Where and by how much a run missed its tolerance (or why it stopped), in one line."""
    if not result.ok:
        return (
            f"run stopped early: {result.status} (s = {result.s[-1] if len(result.s) else 0:g}"
            "); outputs written for the points tracked"
        )
    parts = [
        f"trajectory not tracked: {m['points_over_tolerance']} of "
        f"{m['grid_points'] - m['warmup_points']} grid points over tolerance, first at "
        f"s = {m['first_over_tolerance_s']:g}"
    ]
    if m["position_max"] > m["tol_position"]:
        parts.append(
            f"max position error {m['position_max']:.4g} m at s = "
            f"{m['position_max_s']:g} (tolerance {m['tol_position']:.3g} m)"
        )
    if m["orientation_judged"] and m["orientation_max"] > m["tol_orientation"]:
        parts.append(
            f"max orientation error {m['orientation_max']:.4g} rad at s = "
            f"{m['orientation_max_s']:g} (tolerance {m['tol_orientation']:.3g} rad)"
        )
    return "; ".join(parts)


#: Above this fraction of the worst point's error out of the nominal Jacobian's range, no
#: joint motion reduces it: the path leaves what the arm reaches, and iterations do not help.
UNREACHABLE_FRACTION = 0.9


def unreachable_fraction(nominal: Robot, result, judged: bool, skip: int) -> tuple[float, float]:
    """(fraction, s) at the worst grid point: how much of its error no joint can reduce.

    The part of the task's error (the 12 pose12 entries, or the position alone when the
    rotation is not judged) outside the range of the nominal Jacobian at that q, over the
    whole error: near 1 where the path leaves the arm's reach (an out-of-plane path for a
    planar arm, a target beyond the reach), near 0 where the solver only lags.
    """
    pe = result.position_error[skip:]
    if not pe.size or not np.all(np.isfinite(result.q)):
        return 0.0, math.nan
    k = skip + int(np.argmax(pe))
    rows = slice(0, 12) if judged else slice(9, 12)
    e = (result.targets[k] - result.measured[k])[rows]
    J = nominal.jacobian12(result.q[k])[rows]
    norm = float(np.linalg.norm(e))
    if not norm > 0:
        return 0.0, float(result.s[k])
    reducible = J @ np.linalg.lstsq(J, e, rcond=None)[0]
    return float(np.linalg.norm(e - reducible) / norm), float(result.s[k])


#: Relative margin of the reach bound: a target at the arm's full stretch is not beyond it.
REACH_MARGIN = 1e-6


def beyond_reach(nominal: Robot, result) -> tuple[float, float, float] | None:
    """The farthest target when it lies beyond the arm's reach from its first joint, else None.

    Returns:
        (its distance [m], its s, the reach [m]: :func:`fpik_pin.robot.reach.reach`) or None.
    """
    bound = reach(nominal)
    if not len(result.targets) or not math.isfinite(bound):
        return None
    origin = nominal.joint_positions(nominal.neutral())[0]
    distance = np.linalg.norm(result.targets[:, 9:12] - origin, axis=1)
    k = int(np.argmax(distance))
    beyond = distance[k] > bound * (1 + REACH_MARGIN)  # at full stretch: rounding, not beyond
    return (float(distance[k]), float(result.s[k]), bound) if beyond else None


def remedy(args, nominal: Robot, result, m: dict[str, Any]) -> str:
    """The likely fix of a run that missed its tolerance, from what the run shows."""
    if result.status.startswith("plant fault"):  # the sensor stopped the run, not the solver
        if "marker offset" in result.status:
            return (
                "likely remedy: no --marker for a position-only sensor; give the nominal model "
                "a frame at the marker (a fixed joint in the URDF) and name it with --frame"
            )
        if "position-only" in result.status:
            return (
                "likely remedy: a position-only task, --F 0,0,0,0,0,0,0,0,0,1,1,1 (the plant "
                "gave readings of 3 values)"
            )
        return (
            "likely remedy: the plant's measure(q): it must return a pose12 (12 values) or a "
            "position (3), or raise fpik_pin.MeasurementError for a lost reading (counted, "
            "and the run goes on)"
        )
    if result.status.startswith("watchdog") and "lost in a row" in result.status:
        return "likely remedy: a sensor that delivers its readings, or a larger --max-lost"
    if result.status.startswith("watchdog"):  # the error bound: the loop left the path
        return (
            "likely remedy: the sensor's registration and the model (--base-frame, --marker, "
            "the URDF: a joint turning against its command diverges), or an error bound above "
            "the start's error and the lag (--max-position-error, --max-orientation-error)"
        )
    if not result.ok:
        return (
            "likely remedy: a smaller step (--solver dls, or a smaller --gain / --lambda-a) "
            "or a start away from singularities (--q0)"
        )
    hints = []
    if result.measurements and result.dropped > DROPPED_WARN * result.measurements:
        # The run held its last good state: no tolerance or iteration count helps.
        hints.append(
            f"a sensor that delivers its readings ({result.dropped} of {result.measurements} "
            "were lost)"
        )
    if args.solver in ("fpi", "jt"):
        hints.append(
            f"--solver dls: {args.solver} is a first-order method (the paper's λ_a = 5e-4 is "
            "tuned to its 15 m arm; --lambda-a auto scales it to this one) and lags the target"
        )
    noise = max(args.noise_position, 0.0)
    if noise and m["position_rms"] < 3 * noise + m["tol_position"]:
        hints.append(f"a --tol-position above the sensor noise ({noise:g} m std)")
    if getattr(args, "plant", None) is not None:
        hints.append(
            "--tol-position / --tol-orientation above your sensor's noise (the errors judged "
            "are the measured ones, noise included)"
        )
    if any("left its limits" in w or "clamp" in w for w in result.warnings):
        hints.append("a trajectory within the joint limits")
    held = [
        name
        for j, name in enumerate(nominal.joint_names)
        if len(result.q)
        and nominal.lower[j] < nominal.upper[j]
        and np.any(np.isclose(result.q[:, j, None], [nominal.lower[j], nominal.upper[j]]))
    ]
    if args.joint_limits == "clamp" and held:
        hints.append(
            f"a trajectory or --q0 that keeps {', '.join(held)} off its limit (clamped there)"
        )
    skip = m.get("warmup_points", 0)
    fraction, at = unreachable_fraction(nominal, result, m.get("orientation_judged", True), skip)
    far = beyond_reach(nominal, result)
    if far is not None:
        distance, at, bound = far
        hints.insert(
            0,
            f"a path within the arm's reach: the target at s = {at:.4g} is {distance:.3g} m "
            f"from its first joint, and {nominal.name} reaches at most {bound:.3g} m",
        )
    elif fraction > UNREACHABLE_FRACTION:
        judged = m.get("orientation_judged", True)
        hints.insert(
            0,
            f"a path the arm can reach: at s = {at:.4g}, {100 * fraction:.0f} % of the "
            f"{'pose' if judged else 'position'} error is in a direction no joint moves the "
            "tool (out of reach, or out of a planar arm's plane"
            + ("; --F 0,0,0,0,0,0,0,0,0,1,1,1 asks for the position only)" if judged else ")"),
        )
    elif not hints or args.solver not in ("fpi", "jt"):
        hints.append(f"more iterations per point (--iters, now {args.iters})")
    return "likely remedy: " + "; or ".join(hints)


def print_summary(args, m: dict[str, Any], out: Path) -> None:
    """The human summary of a run's metrics (not with --quiet or --json)."""
    if not m["grid_points"]:  # stopped at the first grid point: no errors to summarize
        say(args, f"  status {m['status']}: no grid point tracked\n  outputs in {out}")
        return
    say(
        args,
        f"  status {m['status']}: {m['grid_points']} points, {m['measurements']} measurements "
        f"({m['dropped']} dropped), {m['wall_time']:.2f} s\n"
        f"  after the first {m['warmup_points']} points: position error rms "
        f"{m['position_rms']:.3g} m, max {m['position_max']:.3g} m (s = {m['position_max_s']:g}); "
        f"orientation error rms {m['orientation_rms']:.3g} rad, max {m['orientation_max']:.3g} "
        f"rad; peak joint step {m['peak_joint_step']:.3g} rad (or m)\n"
        + true_line(m)
        + f"  outputs in {out}",
    )


def true_line(m: dict[str, Any]) -> str:
    """The true errors (a simulated plant knows them) beside the measured ones."""
    if m.get("true_position_rms") is None or not np.isfinite(m["true_position_rms"]):
        return ""
    return (
        f"  true error (the arm itself, not its noisy reading): position rms "
        f"{m['true_position_rms']:.3g} m, max {m['true_position_max']:.3g} m; orientation rms "
        f"{m['true_orientation_rms']:.3g} rad\n"
    )


__all__ = ["failure_line", "print_summary", "remedy", "rotation_weighted", "run_metrics"]
