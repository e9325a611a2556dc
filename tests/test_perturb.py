"""Exact twins: bounds of the changes, reproducibility, what is kept, errors."""

from __future__ import annotations

import io

import numpy as np
import pytest
import yourdfpy
from lxml import etree

import fpik_pin as fp
from fpik_pin.exceptions import FrameNotFoundError, ParameterError, URDFError
from fpik_pin.paper_arms import arm_urdf_string
from fpik_pin.perturb import (
    DEFAULTS,
    perturb_urdf_file,
    perturb_urdf_string,
    perturbed_twin,
)
from tests.helpers import FK_TOL

#: Slack on the reported bounds (floating point of arccos / norms).
BOUND_TOL = 1e-9
ZERO = {"axis_deg": 0.0, "offset_mm": 0.0, "length_pct": 0.0, "tool_mm": 0.0}


@pytest.fixture(scope="module")
def panda():
    return fp.Robot.from_example_robot_data("panda")


def _parse(xml: str) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(
        io.BytesIO(xml.encode()),
        build_scene_graph=False,
        load_meshes=False,
        filename_handler=lambda f: f,
    )


@pytest.mark.parametrize("name", ["paper", "panda", "ur5", "kinova"])
def test_zero_perturbation_keeps_the_kinematics(name, rng):
    robot = fp.paper_arm("nominal") if name == "paper" else fp.Robot.from_example_robot_data(name)
    xml, report = perturb_urdf_string(robot.urdf_xml, rng, frame=robot.frame, **ZERO)
    twin = fp.Robot.from_urdf_string(xml, frame=robot.frame)
    assert twin.joint_names == robot.joint_names
    for _ in range(5):
        q = robot.random_configuration(rng)
        np.testing.assert_allclose(twin.pose12(q), robot.pose12(q), atol=FK_TOL * 10, rtol=0)
    assert [j.name for j in report.joints] == robot.joint_names


def test_changes_stay_within_the_bounds_and_match_the_file(panda, rng):
    mags = {"axis_deg": 3.0, "offset_mm": 4.0, "length_pct": 7.0, "tool_mm": 8.0}
    xml, report = perturb_urdf_string(panda.urdf_xml, rng, frame=panda.frame, **mags)
    parsed = {j.name: j for j in _parse(xml).robot.joints}
    for change in report.joints:
        assert 0 <= change.tilt_deg <= mags["axis_deg"] + BOUND_TOL
        assert 0 <= change.shift_mm <= mags["offset_mm"] + BOUND_TOL
        assert abs(change.scale - 1) <= mags["length_pct"] / 100 + BOUND_TOL
        np.testing.assert_allclose(parsed[change.name].axis, change.axis_after, atol=1e-12)
        np.testing.assert_allclose(parsed[change.name].origin[:3, 3], change.xyz_after, atol=1e-12)
        axis_angle = np.degrees(
            np.arccos(np.clip(np.dot(change.axis_before, change.axis_after), -1, 1))
        )
        assert axis_angle == pytest.approx(change.tilt_deg, abs=1e-9)
    assert report.tool is not None and report.tool.joint == "panda_hand_joint"
    assert report.tool.shift_mm <= mags["tool_mm"] + BOUND_TOL
    moved = np.linalg.norm(np.subtract(report.tool.xyz_after, report.tool.xyz_before)) * 1e3
    assert moved == pytest.approx(report.tool.shift_mm)
    assert max(j.tilt_deg for j in report.joints) > 0.1 * mags["axis_deg"]


def test_twin_is_reproducible_from_the_seed(panda):
    a, _ = perturb_urdf_string(panda.urdf_xml, np.random.default_rng(5), frame=panda.frame)
    b, _ = perturb_urdf_string(panda.urdf_xml, np.random.default_rng(5), frame=panda.frame)
    c, _ = perturb_urdf_string(panda.urdf_xml, np.random.default_rng(6), frame=panda.frame)
    assert a == b
    assert a != c


def test_twin_moves_the_tool_by_a_realistic_amount(panda, rng):
    twin, report = perturbed_twin(panda, np.random.default_rng(0))
    assert report.params == DEFAULTS
    assert twin.joint_names == panda.joint_names and twin.frame == panda.frame
    d = [
        np.linalg.norm(panda.pose12(q)[9:] - twin.pose12(q)[9:])
        for q in (panda.random_configuration(rng) for _ in range(10))
    ]
    assert 1e-3 < np.mean(d) < 0.3  # mm to decimetres for a metre-scale arm


def test_meshes_inertias_mimic_and_transmissions_are_kept(rng):
    for name, extra in (("panda", "mimic"), ("ur5", "transmission")):
        robot = fp.Robot.from_example_robot_data(name)
        xml, _ = perturb_urdf_string(robot.urdf_xml, rng, frame=robot.frame)
        before = etree.fromstring(robot.urdf_xml.encode())
        after = etree.fromstring(xml.encode())
        assert len(after.findall(f".//{extra}")) == len(before.findall(f".//{extra}")) > 0
        meshes = sorted(m.get("filename") for m in before.iter("mesh"))
        assert sorted(m.get("filename") for m in after.iter("mesh")) == meshes
        masses = sorted(float(m.get("value")) for m in before.iter("mass"))
        assert sorted(float(m.get("value")) for m in after.iter("mass")) == masses
    panda_twin = _parse(
        perturb_urdf_string(
            fp.Robot.from_example_robot_data("panda").urdf_xml, rng, frame="panda_hand"
        )[0]
    )
    mimic = {j.name: j.mimic for j in panda_twin.robot.joints if j.mimic is not None}
    assert mimic["panda_finger_joint2"].joint == "panda_finger_joint1"


def test_file_version_is_atomic_and_relocates_relative_meshes(tmp_path, rng):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "part.stl").write_text("solid x\nendsolid x\n")
    tree = etree.fromstring(arm_urdf_string("nominal").encode())
    link = tree.find("link[@name='link3']")
    visual = etree.SubElement(link, "visual")
    geometry = etree.SubElement(visual, "geometry")
    etree.SubElement(geometry, "mesh", filename="meshes/part.stl")
    src = tmp_path / "arm.urdf"
    src.write_bytes(etree.tostring(tree))
    (tmp_path / "out").mkdir()
    dst = tmp_path / "out" / "exact.urdf"
    report = perturb_urdf_file(src, dst, rng, frame="tool")
    assert report.frame == "tool" and len(report.joints) == 8
    assert not list(tmp_path.glob("out/*.tmp"))
    name = etree.parse(str(dst)).find(".//mesh").get("filename")
    assert (dst.parent / name).resolve() == (tmp_path / "meshes" / "part.stl").resolve()
    twin = fp.Robot.from_urdf(dst, frame="tool")
    assert twin.nq == 8


def test_twins_name_meshes_that_are_found_from_their_new_place(tmp_path, rng):
    from fpik_pin.perturb import perturbed_twin
    from tests.helpers import arm_with_meshes, mesh_names

    path = arm_with_meshes(tmp_path)
    (tmp_path / "out").mkdir()
    perturb_urdf_file(path, tmp_path / "out" / "exact.urdf", rng)
    written = mesh_names((tmp_path / "out" / "exact.urdf").read_text())
    box = (tmp_path / "meshes" / "box.stl").resolve()
    assert (tmp_path / "out" / written["base"]).resolve() == box
    assert written["l1"] == str((tmp_path / "pkg" / "meshes" / "box.stl").resolve())
    twin, _ = perturbed_twin(fp.Robot.from_urdf(path), rng)  # text written anywhere later
    assert mesh_names(twin.urdf_xml)["base"] == str(box)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"axis_deg": -1.0},
        {"axis_deg": 91.0},
        {"length_pct": 100.0},
        {"tool_mm": float("nan")},
        {"offset_mm": "x"},
    ],
)
def test_bad_magnitudes(panda, rng, kwargs):
    with pytest.raises(ParameterError):
        perturb_urdf_string(panda.urdf_xml, rng, frame=panda.frame, **kwargs)


def test_bad_urdf_and_frame(panda, rng, tmp_path):
    with pytest.raises(URDFError):
        perturb_urdf_string("<robot><link", rng)
    with pytest.raises(URDFError):
        perturb_urdf_string("   ", rng)
    with pytest.raises(FrameNotFoundError):
        perturb_urdf_string(panda.urdf_xml, rng, frame="no_such_frame")
    with pytest.raises(URDFError):
        perturb_urdf_file(tmp_path / "missing.urdf", tmp_path / "out.urdf", rng)


def test_zero_offsets_are_off_by_default_and_keep_todays_twins(panda):
    a, report = perturb_urdf_string(panda.urdf_xml, np.random.default_rng(5), frame=panda.frame)
    b, _ = perturb_urdf_string(
        panda.urdf_xml, np.random.default_rng(5), frame=panda.frame, zero_deg=0.0
    )
    assert a == b
    assert "zero_deg" not in report.params
    assert all(j.zero_offset_deg == 0.0 for j in report.joints)


def test_zero_offsets_turn_each_joint_about_its_axis(panda, rng):
    twin, report = perturbed_twin(
        panda,
        np.random.default_rng(2),
        axis_deg=0,
        offset_mm=0,
        length_pct=0,
        tool_mm=0,
        zero_deg=4.0,
    )
    offsets = np.radians([j.zero_offset_deg for j in report.joints])
    assert report.params["zero_deg"] == 4.0
    assert 0 < np.abs(offsets).max() <= np.radians(4.0)
    for _ in range(5):
        q = panda.random_configuration(rng)
        assert np.abs(twin.pose12(q) - panda.pose12(q + offsets)).max() <= 1e-12
    with pytest.raises(ParameterError, match="zero_deg"):
        perturbed_twin(panda, np.random.default_rng(2), zero_deg=200.0)


def test_a_tool_shift_is_refused_for_a_frame_no_fixed_joint_carries(panda):
    so100 = fp.load_robot("so100")  # its gripper frame is the last joint's own link
    twin, report = perturbed_twin(so100, np.random.default_rng(0))
    assert report.tool is None and twin.joint_names == so100.joint_names
    assert report.params["tool_mm"] == 0.0  # the magnitude used, not the default's 10 mm
    assert "tool shift <= 0 mm" in report.format()
    assert perturbed_twin(so100, np.random.default_rng(0), tool_mm=0.0)[1].tool is None
    with pytest.raises(ParameterError, match="no fixed joint carries frame 'gripper'") as e:
        perturbed_twin(so100, np.random.default_rng(0), tool_mm=5.0)
    assert "\n" not in str(e.value) and "tool_mm 0 or another frame" in str(e.value)
    assert perturbed_twin(panda, np.random.default_rng(0), tool_mm=5.0)[1].tool.shift_mm <= 5.0
