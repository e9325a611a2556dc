"""Every criterion behind a verdict or a jump's cause in the report, in one place.

Chosen from the claims' wording and the mechanisms they name, before looking at the numbers;
the report quotes each next to the verdict it decides. Changing one changes the report, never
the runs.

Verdict outcomes are distinct: a claim can be confirmed, partly confirmed, not confirmed, or
hold trivially (true on every possible run, so our runs cannot test it).
"""

from __future__ import annotations

CONFIRMED = "confirmed"
PARTLY = "partly confirmed"
NOT_CONFIRMED = "not confirmed"
TRIVIAL = "holds trivially"
OUTCOMES = (CONFIRMED, PARTLY, NOT_CONFIRMED, TRIVIAL)

# --- claims of Section 4 -------------------------------------------------------------------
#: "The initial error relaxes": the final error is below this fraction of the initial one.
RELAX_FRACTION = 0.1
#: "q7, q8 blocked": their excursion is below this fraction of the unweighted run's.
BLOCKED_FRACTION = 0.1
#: "Tracking stays good": RMS position error at most this factor above the unweighted run's.
GOOD_TRACKING_FACTOR = 2.0
#: "Precision degrades": an RMS error at least this factor above the reference run's. The same
#: factor as GOOD_TRACKING_FACTOR: a change S3 still calls "good" cannot count as degraded.
DEGRADE_FACTOR = GOOD_TRACKING_FACTOR
#: "The orientation error is small": RMS below this [rad] (0.57°).
SMALL_ORIENTATION = 1e-2
#: "min Re λ ≈ 0": |min Re λ| below this fraction of max Re λ.
ZERO_EIG_FRACTION = 1e-10
#: Rank of a pose Jacobian (the 6-dim tangent space of SE(3)): J̆ᵀJ (n × n) has at least
#: n - TASK_RANK zero eigenvalues on every path, so "min Re λ ≈ 0" holds trivially for n > 6.
TASK_RANK = 6

# --- jumps along a solver's own path (the singularity studies) --------------------------------
#: A jump: a grid step whose largest joint change exceeds this factor times the generating
#: path's largest step (consecutive such steps are one jump).
JUMP_FACTOR = 10.0
#: Grid points before a jump whose diagnostics decide its cause (the approach).
JUMP_WINDOW = 10
#: Singular pose: σ6 of the exact arm's or of the solver's model's frame Jacobian below this
#: [m/rad] somewhere in the approach (1e-4 of the paper arm's ~10 m scale).
SIGMA_SINGULAR = 1e-3
#: Model-mismatch fold: the smallest real part of the eigenvalues of J J̆⁺ at or below this in
#: the approach (the measured-feedback iteration e ← (I - J J̆⁺) e is then locally repelling;
#: it happens where det(J J̆ᵀ) = 0). Applies to solvers that step with the nominal model.
FOLD_EIG = 0.0
#: Wind-up: after the jump a joint is farther than this from q0 [rad] (one full turn).
WINDUP_TRAVEL = 6.283185307179586
#: Branch switch: after the jump the position error is at most this factor above its value
#: before (the solver landed on another configuration of the same target's self-motion).
BRANCH_ERROR_FACTOR = 10.0
#: Causes, in the order they are tested: the first that applies is the cause.
SINGULAR_POSE = "singular pose"
FOLD = "model-mismatch fold"
WIND_UP = "wind-up"
BRANCH_SWITCH = "branch switch"
UNCLASSIFIED = "unclassified"
CAUSES = (SINGULAR_POSE, FOLD, WIND_UP, BRANCH_SWITCH, UNCLASSIFIED)


def cause_rules() -> list[tuple[str, str]]:
    """(cause, rule) pairs in the order they are tested, for the report."""
    return [
        (
            SINGULAR_POSE,
            f"min σ6 of J or of the solver's model on its path < {SIGMA_SINGULAR:g} within the "
            f"{JUMP_WINDOW} grid points before the jump",
        ),
        (
            FOLD,
            f"the solver steps with J̆ and min Re λ(J J̆⁺) ≤ {FOLD_EIG:g} on its path within the "
            f"{JUMP_WINDOW} grid points before the jump (det(J J̆ᵀ) crosses 0)",
        ),
        (WIND_UP, f"a joint ends the jump more than {WINDUP_TRAVEL:.3g} rad from q0"),
        (
            BRANCH_SWITCH,
            f"none of the above, and the position error after the jump is at most "
            f"{BRANCH_ERROR_FACTOR:g}× its value before",
        ),
        (UNCLASSIFIED, "none of the above"),
    ]


# --- the criterion of each claim, as the report prints it -----------------------------------
#: Inversion-based solvers of the singularity claim (DLS-adaptive is the paper's "complementary
#: trick", so it is reported but not part of the claim).
INVERSION_BASED = ("pinv", "dls", "svd", "fpi-krylov")

CLAIM_CRITERIA: dict[str, str] = {
    "S1-relax": f"confirmed if the final position error is below {RELAX_FRACTION:g}× the error "
    "after the 60 iterations at s = 0; partly if it is only lower; else not confirmed",
    "S1-orientation": f"'small': orientation RMS below {SMALL_ORIENTATION:g} rad",
    "S2-orientation": f"'degrades': orientation RMS at least {DEGRADE_FACTOR:g}× S1's (the factor "
    "S3 still calls good tracking)",
    "S3-block": f"'blocked': q7/q8 excursion below {BLOCKED_FRACTION:g}× S1's; 'good': position "
    f"RMS at most {GOOD_TRACKING_FACTOR:g}× S1's; partly if only one holds",
    "S5-degrade": f"'degrades': position RMS at least {DEGRADE_FACTOR:g}× S4's while the q7/q8 "
    "excursion is smaller",
    "S5-eigen": "stable: status ok, finite q, final error below the initial; '≈ 0': |min Re λ| < "
    f"{ZERO_EIG_FRACTION:g}× min of max Re λ; holds trivially when n > {TASK_RANK} (J̆ᵀJ has "
    f"rank ≤ {TASK_RANK}, so min Re λ = 0 on every path) and the run is stable",
    "singularity": "each jump classified by the cause rules; confirmed if every one of "
    f"{', '.join(INVERSION_BASED)} has a jump caused by a {SINGULAR_POSE} and the FPI has no "
    "jump; partly if only some have; not confirmed if none has (no jump, or jumps of other "
    "causes) or the FPI jumps",
}


__all__ = [
    "BLOCKED_FRACTION",
    "BRANCH_ERROR_FACTOR",
    "BRANCH_SWITCH",
    "CAUSES",
    "CLAIM_CRITERIA",
    "CONFIRMED",
    "DEGRADE_FACTOR",
    "FOLD",
    "FOLD_EIG",
    "GOOD_TRACKING_FACTOR",
    "INVERSION_BASED",
    "JUMP_FACTOR",
    "JUMP_WINDOW",
    "NOT_CONFIRMED",
    "OUTCOMES",
    "PARTLY",
    "RELAX_FRACTION",
    "SIGMA_SINGULAR",
    "SINGULAR_POSE",
    "SMALL_ORIENTATION",
    "TASK_RANK",
    "TRIVIAL",
    "UNCLASSIFIED",
    "WINDUP_TRAVEL",
    "WIND_UP",
    "ZERO_EIG_FRACTION",
    "cause_rules",
]
