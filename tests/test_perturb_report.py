"""What an exact twin changed (perturb_report): the table and the JSON form."""

from __future__ import annotations

import pytest

import fpik_pin as fp
from fpik_pin.perturb import perturb_urdf_string


@pytest.fixture(scope="module")
def panda():
    return fp.Robot.from_example_robot_data("panda")


def test_report_formats_and_serializes(panda, rng):
    _, report = perturb_urdf_string(panda.urdf_xml, rng, frame=panda.frame)
    text = report.format()
    assert "panda_joint1" in text and "panda_hand_joint" in text
    d = report.to_dict()
    assert d["frame"] == "panda_hand" and len(d["joints"]) == 7
