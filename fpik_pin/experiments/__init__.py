"""Scripted experiments: the paper's Section 4 (S1-S5), the singularity studies, comparisons.

* :mod:`~fpik_pin.experiments.scenarios`: S1-S5 as data (motion laws, F, W, figure numbers).
* :mod:`~fpik_pin.experiments.singularity`: the singular configuration and the paths through it.
* :mod:`~fpik_pin.experiments.pathdiag`, :mod:`~fpik_pin.experiments.study`: diagnostics
  along a path, jump causes, the per-study analysis and verdict.
* :mod:`~fpik_pin.experiments.criteria`: every verdict's criterion, in one place.
* :mod:`~fpik_pin.experiments.runs`: rival solvers and the (parallel) runner.
* :mod:`~fpik_pin.experiments.claims`: the claims of Section 4 checked against the runs;
  :mod:`~fpik_pin.experiments.report`: the report's tables and text.
* :mod:`~fpik_pin.experiments.paper`: ``reproduce_paper`` (``fpik paper``);
  :mod:`~fpik_pin.experiments.paper_figures`: the figures it draws;
  :mod:`~fpik_pin.experiments.sections`: its per-section wall and CPU times.
* :mod:`~fpik_pin.experiments.machine`: the machine line of report and benchmark headers.
* :mod:`~fpik_pin.experiments.noise`, :mod:`~fpik_pin.experiments.reliability`: the
  sensor-noise studies.
* ``calibration_*``: the calibration study (``fpik calibrate --study``) and its bounds.
"""

from fpik_pin.experiments.paper import PaperOutputs, reproduce_paper
from fpik_pin.experiments.runs import RIVALS, SINGULAR, RunSpec, run_all, run_one
from fpik_pin.experiments.scenarios import SCENARIOS, Scenario, scenario

__all__ = [
    "RIVALS",
    "SCENARIOS",
    "SINGULAR",
    "PaperOutputs",
    "RunSpec",
    "Scenario",
    "reproduce_paper",
    "run_all",
    "run_one",
    "scenario",
]
