"""``fpik demo``: the paper arms' poses at a few configurations (a quick smoke check)."""

from __future__ import annotations

import argparse

import numpy as np

from fpik_pin.cli._options import nonnegative_int
from fpik_pin.paper_arms import paper_arm

ORDER = 90


def register(sub: argparse._SubParsersAction) -> None:
    """Adds the ``demo`` subcommand."""
    p = sub.add_parser("demo", help="print the paper arms' tool poses at a few configurations")
    p.add_argument(
        "--seed",
        type=nonnegative_int,
        default=0,
        help="random configurations' seed >= 0 (default 0)",
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Prints nominal vs exact tool positions at q = 0 and at 3 random q."""
    nominal, exact = paper_arm("nominal"), paper_arm("exact")
    rng = np.random.default_rng(args.seed)
    configs = [nominal.neutral()] + [nominal.random_configuration(rng) * 0.5 for _ in range(3)]
    print("tool position [m]: nominal model vs exact arm")
    for q in configs:
        xn, xe = nominal.pose12(q), exact.pose12(q)
        print(
            f"  q = {np.array2string(q, precision=2, suppress_small=True)}\n"
            f"    nominal {np.array2string(xn[9:], precision=4)}  exact "
            f"{np.array2string(xe[9:], precision=4)}  |Δp| = {np.linalg.norm(xn[9:] - xe[9:]):.4f}"
        )
    return 0
