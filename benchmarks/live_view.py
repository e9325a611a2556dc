"""The live view's cost to the loop it watches: the same runs with and without it.

Three loops on ur5 (the DLS, a 5 cm circle on a perturbed twin, the paper's schedule: 1001 grid
points, 10 511 iterations), each timed by its own clock (the loop only; the drawing process
and its server start before and end after), by the wall clock and by this process's CPU
time (the producer's own cost: update, pickling, the hand-off; not the drawing process's):

* ``track``: `fpik track` without and with ``--view`` (``fp.track(..., view=None)`` vs a
  :class:`fpik_pin.viz.stream.LiveView`);
* ``online``: a ``fp.Tracker`` loop (step, sensor, observe) without and with ``view=``.

Each repeat is a pair of samples (without, with) back to back, in alternating order; the table
gives the medians, their ratio and the median of the pairs' ratios (with / without), the goal
being <= 1.10 (issue 16). The drawing
process runs on the same machine: on a shared 2-core box it competes for the cores.

    python benchmarks/live_view.py [--repeats 30] [--out benchmarks/LIVE_VIEW.md]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

import fpik_pin as fp
from fpik_pin.perturb import perturbed_twin
from fpik_pin.trajectories import home_configuration, load
from fpik_pin.viz.stream import LiveView

ROBOT, SPEC = "ur5", "circle:0.05:yz"
#: Runs per `track` sample and targets per `online` sample (samples of ~0.2-1 s).
TRACK_RUNS, ONLINE_TARGETS = 5, 100


def _setup():
    nominal = fp.load_robot(ROBOT)
    twin, _ = perturbed_twin(nominal, np.random.default_rng(0))
    q0 = home_configuration(nominal)
    return nominal, twin, q0, load(SPEC, nominal, q0).poses


def track_loop(nominal, twin, q0, targets, view) -> tuple[float, float]:
    """``TRACK_RUNS`` ``fp.track`` runs: (wall, this process's CPU) time [s]."""
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(TRACK_RUNS):
        fp.track(nominal, fp.ModelPlant(twin), targets, q0, fp.DampedLeastSquaresSolver(),
                 view=view)  # fmt: skip
    return time.perf_counter() - wall, time.process_time() - cpu


def online_loop(nominal, twin, q0, targets, view) -> tuple[float, float]:
    """A Tracker loop, 10 steps at each of ``ONLINE_TARGETS`` targets: (wall, CPU) [s]."""
    sensor = fp.ModelPlant(twin)
    tracker = fp.Tracker(nominal, fp.DampedLeastSquaresSolver(), view=view)
    q = q0.copy()
    tracker.reset(q, sensor.measure(q))
    wall, cpu = time.perf_counter(), time.process_time()
    for target in targets[:ONLINE_TARGETS]:
        for _ in range(10):
            q = tracker.step(target)
            tracker.observe(sensor.measure(q))
    return time.perf_counter() - wall, time.process_time() - cpu


LOOPS = {"track": track_loop, "online": online_loop}


def measure(repeats: int) -> tuple[dict[str, dict[str, list]], int, int]:
    """({loop: {"without": (wall, cpu) pairs, "with": ...}} [s], frames sent, dropped).

    Each repeat runs a pair (without, with) back to back, the order alternating, so that a
    pair sees the same load; the ratio of each pair is kept.
    """
    nominal, twin, q0, targets = _setup()
    times = {name: {"without": [], "with": []} for name in LOOPS}
    with LiveView(nominal, twin) as view:
        for loop in LOOPS.values():  # warm-up: compilation, caches, the viewer's first frame
            loop(nominal, twin, q0, targets[:20], None)
            loop(nominal, twin, q0, targets[:20], view)
        for r in range(repeats):
            for name, loop in LOOPS.items():
                order = ("without", "with") if r % 2 == 0 else ("with", "without")
                for cond in order:
                    t = loop(nominal, twin, q0, targets, view if cond == "with" else None)
                    times[name][cond].append(t)
        frames, dropped = view.frames, view.dropped_frames
    return times, frames, dropped


def table(times: dict, frames: int, dropped: int, repeats: int, load: tuple) -> str:
    end = os.getloadavg()
    lines = [
        f"Live view overhead: {ROBOT}, dls, {SPEC} on a perturbed twin; {repeats} pairs "
        f"(without, with) back to back in alternating order; load average "
        f"{load[0]:.1f} at the start, {end[0]:.1f} at the end; {frames} frames sent, "
        f"{dropped} dropped. `track`: {TRACK_RUNS} `fp.track` runs (1001 grid points, 10 511 "
        f"iterations each); `online`: a `fp.Tracker` loop of "
        f"{10 * ONLINE_TARGETS} steps.",
        "",
        "| loop | clock | without [s] (median) | with [s] (median) | ratio of medians | "
        "median of pair ratios (25-75 %) |",
        "|---|---|---|---|---|---|",
    ]
    for name in LOOPS:
        a, b = np.array(times[name]["without"]), np.array(times[name]["with"])
        for c, clock in enumerate(("wall", "CPU")):
            pairs = b[:, c] / a[:, c]
            q25, q50, q75 = np.percentile(pairs, [25, 50, 75])
            lines.append(
                f"| {name} | {clock} | {np.median(a[:, c]):.3f} | {np.median(b[:, c]):.3f} | "
                f"{np.median(b[:, c]) / np.median(a[:, c]):.3f} | {q50:.3f} ({q25:.3f}-{q75:.3f}) |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30, help="pairs per loop (default 30)")
    parser.add_argument("--out", help="also write the table to this file")
    args = parser.parse_args()
    load = os.getloadavg()
    text = table(*measure(args.repeats), args.repeats, load)
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
