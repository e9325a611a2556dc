"""``fpik demo``: the paper arms' poses at a few configurations (a quick smoke check)."""

from __future__ import annotations

import argparse
import json

import numpy as np

from fpik_pin.cli import EXIT_OK, add_common, say
from fpik_pin.cli._options import jsonable, nonnegative_int
from fpik_pin.paper_arms import paper_arm

ORDER = 90


def register(sub: argparse._SubParsersAction) -> None:
    """Adds the ``demo`` subcommand."""
    p = sub.add_parser(
        "demo",
        help="print the paper arms' tool poses at a few configurations",
        description="Print the tool position [m] of the paper's nominal and exact 8-DoF arms "
        "at q = 0 and three random configurations, and how far apart they are: a quick check "
        "that the installation works.",
    )
    p.add_argument(
        "--seed",
        type=nonnegative_int,
        default=0,
        help="random configurations' seed >= 0 (default 0)",
    )
    p.add_argument("--json", action="store_true", help="print the configurations as JSON")
    add_common(p)
    p.set_defaults(handler=run)


def configurations(seed: int) -> list[dict]:
    """The configurations q = 0 and 3 random q, each with the nominal and exact tool positions [m] and |Δp| [m]."""
    nominal, exact = paper_arm("nominal"), paper_arm("exact")
    rng = np.random.default_rng(seed)
    qs = [nominal.neutral()] + [nominal.random_configuration(rng) * 0.5 for _ in range(3)]
    rows = []
    for q in qs:
        pn, pe = nominal.pose12(q)[9:], exact.pose12(q)[9:]
        rows.append({"q": q, "nominal": pn, "exact": pe, "distance": np.linalg.norm(pn - pe)})
    return rows


def run(args: argparse.Namespace) -> int:
    """Prints nominal vs exact tool positions at q = 0 and at 3 random q."""
    rows = configurations(args.seed)
    if args.json:
        print(json.dumps(jsonable({"seed": args.seed, "configurations": rows}), indent=2))
        return EXIT_OK
    say(args, "tool position [m]: nominal model vs exact arm")
    for r in rows:
        say(
            args,
            f"  q = {np.array2string(r['q'], precision=2, suppress_small=True)}\n"
            f"    nominal {np.array2string(r['nominal'], precision=4)}  exact "
            f"{np.array2string(r['exact'], precision=4)}  |Δp| = {r['distance']:.4f}",
        )
    return EXIT_OK
