"""The live view's cost to the loop it watches: the same runs with and without it.

Loops on ur5 (the DLS, a 5 cm circle on a perturbed twin, the paper's schedule: 1001 grid
points, 10 511 iterations), each timed by its own clock (the loop only; the viewer is opened
before, as a controller opens it before its first command, and closed after), by the wall
clock and by this process's CPU time (the loop's own cost of the view: updates and the
hand-off; not the drawing process's):

* ``track``: `fpik track` without and with ``--view`` (``fp.track(..., view=None)`` vs a
  :class:`fpik_pin.viz.stream.LiveView`);
* ``online``: a ``fp.Tracker`` loop (step, sensor, observe) of 1000 steps (0.1 s) without
  and with ``view=``; ``online-long``: the same loop for 10 000 steps (the steady state).

Each repeat is a pair of samples (without, with) back to back, in alternating order; the table
gives the medians, their ratio and the median of the pairs' ratios (with / without), the goal
being <= 1.10 (issue 16). The drawing process runs on the same machine: on a shared 2-core box
it competes for the cores; its CPU time (and its meshcat server's) per second of watched loop
is reported, and so are the viewer's start-up and close times (outside the loops).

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
#: Runs per `track` sample, targets per `online` and `online-long` sample (10 steps each).
TRACK_RUNS, ONLINE_TARGETS, LONG_TARGETS = 5, 100, 1000
#: Viewers opened and closed to time the start-up.
STARTUPS = 3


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


def online_loop(nominal, twin, q0, targets, view, n=ONLINE_TARGETS) -> tuple[float, float]:
    """A Tracker loop, 10 steps at each of ``n`` targets: (wall, CPU) [s]."""
    sensor = fp.ModelPlant(twin)
    tracker = fp.Tracker(nominal, fp.DampedLeastSquaresSolver(), view=view)
    q = q0.copy()
    tracker.reset(q, sensor.measure(q))
    wall, cpu = time.perf_counter(), time.process_time()
    for target in targets[:n]:
        for _ in range(10):
            q = tracker.step(target)
            tracker.observe(sensor.measure(q))
    return time.perf_counter() - wall, time.process_time() - cpu


def long_loop(nominal, twin, q0, targets, view) -> tuple[float, float]:
    """:func:`online_loop` over ``LONG_TARGETS`` targets (the circle, repeated)."""
    many = np.concatenate([targets] * (-(-LONG_TARGETS // len(targets))))
    return online_loop(nominal, twin, q0, many, view, LONG_TARGETS)


LOOPS = {"track": track_loop, "online": online_loop, "online-long": long_loop}


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process and its children (Linux /proc; else NaN)."""
    try:
        pids = [pid]
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as f:
                pids += [int(c) for c in f.read().split()]
        total = 0.0
        for p in pids:
            with open(f"/proc/{p}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        return total
    except (OSError, ValueError, AttributeError):
        return float("nan")


def startup(nominal, twin) -> tuple[float, float]:
    """Median (open, close) times [s] of a viewer: until its scene is built, until it ended."""
    opened, closed = [], []
    for _ in range(STARTUPS):
        t0 = time.perf_counter()
        view = LiveView(nominal, twin)
        t1 = time.perf_counter()
        view.close()
        opened.append(t1 - t0)
        closed.append(time.perf_counter() - t1)
    return float(np.median(opened)), float(np.median(closed))


def measure(repeats: int) -> dict:
    """The samples and the viewer's counts.

    Returns:
        ``times`` ({loop: {"without": (wall, cpu) pairs, "with": ...}} [s]), ``frames``
        (drawn), ``lost`` (path points), ``drawing_cpu`` (the drawing process's and its
        server's CPU time per second of watched loop), ``startup`` ((open, close) [s]).

    Each repeat runs a pair (without, with) back to back, the order alternating, so that a
    pair sees the same load; the ratio of each pair is kept.
    """
    nominal, twin, q0, targets = _setup()
    times = {name: {"without": [], "with": []} for name in LOOPS}
    watched = drawing = 0.0
    with LiveView(nominal, twin) as view:
        for loop in LOOPS.values():  # warm-up: compilation, caches, the viewer's first frame
            loop(nominal, twin, q0, targets[:20], None)
            loop(nominal, twin, q0, targets[:20], view)
        for r in range(repeats):
            for name, loop in LOOPS.items():
                order = ("without", "with") if r % 2 == 0 else ("with", "without")
                for cond in order:
                    if cond == "with":
                        cpu0, wall0 = _cpu_seconds(view._proc.pid), time.perf_counter()
                    t = loop(nominal, twin, q0, targets, view if cond == "with" else None)
                    times[name][cond].append(t)
                    if cond == "with":
                        drawing += _cpu_seconds(view._proc.pid) - cpu0
                        watched += time.perf_counter() - wall0
        frames, lost = view.frames, view.lost_points
    return {"times": times, "frames": frames, "lost": lost, "drawing_cpu": drawing / watched,
            "startup": startup(nominal, twin)}  # fmt: skip


def table(m: dict, repeats: int, load: tuple) -> str:
    end = os.getloadavg()
    times = m["times"]
    lines = [
        f"Live view overhead: {ROBOT}, dls, {SPEC} on a perturbed twin; {repeats} pairs "
        f"(without, with) back to back in alternating order; load average "
        f"{load[0]:.1f} at the start, {end[0]:.1f} at the end; {m['frames']} frames drawn, "
        f"{m['lost']} path points lost. `track`: {TRACK_RUNS} `fp.track` runs (1001 grid "
        f"points, 10 511 iterations each); `online`: a `fp.Tracker` loop of "
        f"{10 * ONLINE_TARGETS} steps; `online-long`: {10 * LONG_TARGETS} steps. The drawing "
        f"process and its meshcat server used {m['drawing_cpu']:.3f} s of CPU per second of "
        f"watched loop. Opening the viewer (until its scene is built) took "
        f"{m['startup'][0]:.2f} s, closing it {m['startup'][1]:.2f} s (medians of "
        f"{STARTUPS}, outside the loops).",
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
    text = table(measure(args.repeats), args.repeats, load)
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
