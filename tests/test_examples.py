"""Every script in examples/ runs (quickly) and prints what it promises: CI runs them all."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: Each script with short arguments, and a phrase its output must contain.
RUNS = {
    "online_loop.py": (["--seconds", "0.4", "--rate", "200"], "achieved rate"),
    "mocap_plant.py": ([], "true"),
    "own_urdf_arm.py": ([], "limits respected: True"),
    "monte_carlo_twins.py": (["--twins", "2", "--workers", "1"], "all ok: True"),
    "calibrate_then_track.py": (["--poses", "30", "--ticks", "200"], "loop stopped at reading"),
}


def test_every_example_is_listed():
    assert {p.name for p in EXAMPLES.glob("*.py")} == set(RUNS)


@pytest.mark.parametrize("name", sorted(RUNS))
def test_example_runs(name, tmp_path):
    args, phrase = RUNS[name]
    root = str(EXAMPLES.parent)
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    p = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True,
                       text=True, cwd=tmp_path, env=env, timeout=300)  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert phrase in p.stdout, p.stdout
