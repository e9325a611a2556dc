"""``fpik calibrate``'s report: the summary lines, warnings, failures and the parameter table."""

from __future__ import annotations

from typing import Any

from fpik_pin.cli._options import info


def print_summary(args: Any, result: Any, summary: dict[str, Any]) -> None:
    """Prints the summary (``info`` lines) and, unless quiet, the parameter table."""
    b, a = summary["before"], summary["after"]
    info(
        args,
        f"calibrated {summary['robot']} from {summary['samples']} {summary['measure']} samples: "
        f"{result.rank} of {result.structural_rank} base parameters identified "
        f"({summary['parameters']} asked), condition {result.condition:.3g}, predicted "
        f"position error at random poses {result.predicted_error:.3g} m, "
        f"{result.iterations} LM steps ({_stop_text(result)}), {result.wall_time:.2f} s",
    )
    rotation = (
        "orientation not measured (position data)"
        if summary["measure"] == "position"
        else f"orientation RMS {b['orientation_rms']:.3g} rad -> {a['orientation_rms']:.3g} rad"
    )
    info(
        args,
        f"  residual position RMS {b['position_rms']:.3g} m -> {a['position_rms']:.3g} m, "
        + rotation,
    )
    if result.change is not None:
        info(args, f"  the calibration changes the model's predictions by {result.change.text()}")
    if "holdout_after" in summary:
        hb, ha, kept = summary["holdout_before"], summary["holdout_after"], summary["holdout_kept"]
        info(
            args,
            f"  hold-out ({summary['holdout_samples']} samples) position RMS "
            f"{hb['position_rms']:.3g} m -> {ha['position_rms']:.3g} m",
        )
        if kept["rejected"]:
            info(
                args,
                f"    without the {len(kept['rejected'])} the {result.loss} loss rejects "
                f"(samples {', '.join(map(str, kept['rejected']))}): "
                f"{kept['position_rms']:.3g} m over {kept['samples']}",
            )
        elif kept["outliers"]:
            info(
                args,
                f"    {len(kept['outliers'])} held-out sample(s) beyond the outlier bound "
                f"(samples {', '.join(map(str, kept['outliers']))}); a robust --loss leaves "
                "them out of the hold-out check",
            )
    if "against_exact" in summary:
        t = summary["against_exact"]
        info(
            args,
            f"  against the exact arm at {t['poses']} random q: position RMS "
            f"{t['position_rms']:.3g} m (max {t['position_max']:.3g}), orientation RMS "
            f"{t['orientation_rms']:.3g} rad",
        )
    if "base_frame" in summary:
        shown = ",".join(f"{v:.17g}" for v in summary["base_frame"])
        info(
            args,
            f"  base registration (not in the URDF; for a --plant sensor): fpik track "
            f"--base-frame {shown}",
        )
    for note in result.warnings:
        info(args, f"  warning: {note}")
    if summary["frame"] != result.robot_info["frame"]:
        info(
            args,
            f'  no fixed joint carries frame "{result.robot_info["frame"]}": the tool correction '
            f'is the new frame "{summary["frame"]}" of the corrected URDF (fpik track --urdf '
            f"{summary.get('output', 'CALIBRATED.urdf')} --frame {summary['frame']})",
        )
    if "output" in summary:
        info(args, f"wrote {summary['output']}")
    tip = summary.get("default_frame", summary["frame"])
    if tip != summary["frame"]:
        loads = f'loads with frame "{tip}" by default' if tip else "needs a frame to load"
        info(
            args,
            f"note: {summary['output']} {loads}; give --frame {summary['frame']} (frame= in "
            "Python) for the calibrated frame",
        )
    if not getattr(args, "quiet", False) and not args.json:
        print(result.table())


def _stop_text(result) -> str:
    """E.g. ``converged: stopped by step`` or ``NOT converged: stopped by damping``."""
    return f"{'converged' if result.converged else 'NOT converged'}: stopped by {result.stop}"


__all__ = ["print_summary"]
