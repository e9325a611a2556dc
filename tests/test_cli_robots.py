"""``fpik robots``: the arms --robot accepts."""

from __future__ import annotations

import json

from tests.helpers import run_cli


def test_robots_lists_the_arms_with_dof_and_frame(capsys):
    code, out, _ = run_cli(["robots", "--json"], capsys)
    assert code == 0
    listing = json.loads(out)
    arms = {r["name"]: r for r in listing["robots"]}
    assert arms["panda"]["dof"] == 7 and arms["panda"]["frame"] == "panda_hand"
    assert arms["ur5"]["dof"] == 6 and arms["ur5"]["frame"] == "tool0"
    assert arms["kinova"]["dof"] == 6
    assert arms["paper"]["dof"] == 8 and arms["paper"]["frame"] == "tool"
    assert listing["unavailable"] == []
    code, out, _ = run_cli(["robots"], capsys)
    assert code == 0 and "panda_hand" in out and "dof" in out
