"""``fpik paper``: reproduce Section 4 of the paper and compare every solver."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from fpik_pin.cli import add_common, say
from fpik_pin.cli._options import bounded_int, jsonable, output_path

ORDER = 10


def register(sub: argparse._SubParsersAction) -> None:
    """Adds the ``paper`` subcommand."""
    p = sub.add_parser(
        "paper",
        help="reproduce the paper's Section 4 (Figs. 3-19), the comparison and the singularity study",
        description=(
            "Runs S1-S5 of Section 4 on the built-in 8-DoF arms with the paper's FPI "
            "(R_a = 100, lambda_a = 5e-4, 60 iterations at the first 10 grid points then 10) and "
            "with every rival solver, plus the singularity study; writes fig03..fig19 PNGs, "
            "results/*.npz, pages/*.html and report.md."
        ),
    )
    p.add_argument(
        "--out", type=output_path, required=True, help="output directory (created if missing)"
    )
    p.add_argument("--quick", action="store_true", help="short trajectories (smoke test)")
    p.add_argument(
        "--workers",
        type=bounded_int(1, 1024),
        default=None,
        help="processes (default: the machine's cores, at most 8)",
    )
    p.add_argument("--no-html", action="store_true", help="skip the standalone meshcat pages")
    p.add_argument(
        "--reuse",
        action="store_true",
        help="do not run: rebuild figures, pages and report from OUT/results/*.npz",
    )
    p.add_argument("--json", action="store_true", help="print what was written as JSON")
    add_common(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Runs the reproduction and prints where the outputs are."""
    from fpik_pin.exceptions import ParameterError
    from fpik_pin.experiments.paper import reproduce_paper

    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {args.workers}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {args.out!r} exists and is not a directory")
    outputs = reproduce_paper(
        args.out,
        quick=args.quick,
        progress=not args.quiet,
        workers=args.workers,
        html=not args.no_html,
        reuse=args.reuse,
        command="fpik " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        if sys.argv[1:2] == ["paper"]
        else "fpik paper",
    )
    if args.json:
        written = {k: getattr(outputs, k) for k in ("out", "report", "figures", "results", "pages")}
        written = {
            k: [str(p) for p in v] if isinstance(v, list) else str(v) for k, v in written.items()
        }
        print(json.dumps(jsonable({**written, "wall_time": outputs.wall_time}), indent=2))
        return 0
    say(args, f"report:  {outputs.report}")
    say(args, f"figures: {len(outputs.figures)} PNG files in {outputs.out}")
    say(args, f"results: {len(outputs.results)} runs in {outputs.out / 'results'}")
    if outputs.pages:
        say(
            args,
            f"pages:   {len(outputs.pages)} standalone meshcat pages in {outputs.out / 'pages'}",
        )
    say(args, f"done in {outputs.wall_time:.1f} s")
    if outputs.timings is not None:
        say(args, f"time:    {outputs.timings.line()}")
    return 0
