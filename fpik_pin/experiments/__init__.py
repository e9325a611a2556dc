"""Scripted experiments: the paper's Section 4 (S1-S5), the singularity study, comparisons.

* :mod:`~fpik_pin.experiments.scenarios`: S1-S5 as data (motion laws, F, W, figure numbers).
* :mod:`~fpik_pin.experiments.singularity`: the singular configuration and the path through it.
* :mod:`~fpik_pin.experiments.runs`: rival solvers and the (parallel) runner.
* :mod:`~fpik_pin.experiments.report`: tables and claim verdicts.
* :mod:`~fpik_pin.experiments.paper`: ``reproduce_paper`` (``fpik paper``).
* :mod:`~fpik_pin.experiments.reliability`: the sensor-noise study.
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
