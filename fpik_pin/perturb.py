"""Exact twins: a realistic "real arm" made from a nominal URDF by small random changes.

The paper's exact arm differs from its nominal model by tilted joint axes, longer links and a
moved tool. :func:`perturb_urdf_string` does the same to any URDF arm:

* every joint on the chain to the end-effector frame gets its axis tilted by a rotation about a
  random direction perpendicular to it, by an angle drawn uniformly in [0, ``axis_deg``];
* its origin translation t (the link before it) is scaled, t ← (1 + u) t with u uniform in
  [-``length_pct``, ``length_pct``] %, and shifted by a vector of random direction and a length
  uniform in [0, ``offset_mm``];
* the fixed joint that carries the end-effector frame (the tool offset) is shifted by a vector
  of random direction and a length uniform in [0, ``tool_mm``];
* with ``zero_deg`` > 0 (default 0: off), every revolute or continuous chain joint gets a zero
  offset uniform in [-``zero_deg``, ``zero_deg``]: its origin turns about its own axis, so the
  real joint stands at that angle when q = 0 (the most common real calibration error). The
  offsets are drawn after everything else of a joint, so with ``zero_deg = 0`` the twin of a
  seed is the same as without the option.

Everything else (meshes, inertias, limits, joints off the chain, mimic, transmissions, Gazebo
tags) is kept. The URDF is read and written with yourdfpy; what yourdfpy's writer drops
(``<mimic>``, ``<safety_controller>``, ``<transmission>``, ``<gazebo>``, ...) is copied back from
the input document. Randomness comes only from the numpy Generator passed in.

The paper's exact arm (Table 1, eqs. 3.13-3.15) tilts its axes by 1.8°-15.4° (median 8°), makes
its links 10-20 % longer and moves its 4.3 m tool by 245 mm (5.7 %). The defaults
(:data:`DEFAULTS`) are of that order for a metre-scale arm: 5° of tilt, ±10 % lengths, 5 mm of
origin shift and 10 mm of tool shift. Real calibration errors are smaller (≈1°, ≈1 %).
"""

from __future__ import annotations

import copy
import io
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy
from lxml import etree

from fpik_pin import atomic, checks
from fpik_pin.exceptions import ParameterError, URDFError
from fpik_pin.perturb_report import JointChange, PerturbReport, ToolChange
from fpik_pin.robot import Robot
from fpik_pin.urdf import (
    check_tree,
    mesh_locator,
    parse_urdf,
    read_urdf_text,
)

#: Default perturbation magnitudes: axis tilt [deg], origin shift [mm], link length [%], tool
#: shift [mm]. See the module docstring for how they compare with the paper's exact arm.
DEFAULTS: dict[str, float] = {
    "axis_deg": 5.0,
    "offset_mm": 5.0,
    "length_pct": 10.0,
    "tool_mm": 10.0,
}

#: Joint zero offset magnitude [deg] by default: none (twins made before the option existed
#: stay the same).
ZERO_DEG_DEFAULT = 0.0
#: Every perturbation magnitude with its default.
MAGNITUDES: dict[str, float] = {**DEFAULTS, "zero_deg": ZERO_DEG_DEFAULT}
#: The largest origin or tool shift [mm].
MAX_SHIFT_MM = 1e6

#: Top-level URDF elements yourdfpy's object model holds (everything else is copied back).
_MODELLED_TOP = {"link", "joint", "material"}


def check_magnitudes(
    axis_deg: float,
    offset_mm: float,
    length_pct: float,
    tool_mm: float,
    zero_deg: float = ZERO_DEG_DEFAULT,
) -> dict[str, float]:
    """Validates perturbation magnitudes.

    Returns:
        The magnitudes as floats; ``zero_deg`` only when it is > 0.

    Raises:
        ParameterError: A value is not finite, negative, ``axis_deg`` > 90,
            ``length_pct`` >= 100 or ``zero_deg`` > 180.
    """
    values = {
        "axis_deg": axis_deg,
        "offset_mm": offset_mm,
        "length_pct": length_pct,
        "tool_mm": tool_mm,
        "zero_deg": zero_deg,
    }
    out = {}
    for name, value in values.items():
        out[name] = checks.real(name, value, least=0.0)
    if out["axis_deg"] > 90:
        raise ParameterError(f"axis_deg must be <= 90, got {axis_deg!r}")
    if out["length_pct"] >= 100:
        raise ParameterError(f"length_pct must be < 100, got {length_pct!r}")
    if out["zero_deg"] > 180:
        raise ParameterError(f"zero_deg must be <= 180, got {zero_deg!r}")
    for name in ("offset_mm", "tool_mm"):  # beyond this the twin's numbers would overflow
        if out[name] > MAX_SHIFT_MM:
            raise ParameterError(f"{name} must be <= {MAX_SHIFT_MM:g} (1 km), got {values[name]!r}")
    if out["zero_deg"] == 0:
        del out["zero_deg"]
    return out


def _random_direction(rng: np.random.Generator) -> np.ndarray:
    while True:
        v = rng.normal(size=3)
        n = float(np.linalg.norm(v))
        if n > 1e-9:
            return v / n


def _perpendicular_direction(rng: np.random.Generator, axis: np.ndarray) -> np.ndarray:
    while True:
        v = rng.normal(size=3)
        v = v - (v @ axis) * axis
        n = float(np.linalg.norm(v))
        if n > 1e-9:
            return v / n


def _load(xml: str, source: str) -> yourdfpy.URDF:
    """The yourdfpy model of ``xml``, mesh file names kept verbatim."""
    return parse_urdf(xml, source, filename_handler=lambda fname: fname)


def _frame_link(urdf: yourdfpy.URDF, frame: str) -> str | None:
    """The URDF link the end-effector frame belongs to (None if it is neither link nor joint)."""
    links = {link.name for link in urdf.robot.links}
    if frame in links:
        return frame
    for joint in urdf.robot.joints:
        if joint.name == frame:
            return joint.child
    return None


def _restore_dropped(original: etree._Element, written: etree._Element) -> None:
    """Copies back what yourdfpy's writer does not write (mimic, transmissions, ...)."""
    joints = {j.get("name"): j for j in written.findall("joint")}
    for joint in original.findall("joint"):
        target = joints.get(joint.get("name"))
        if target is None:
            continue
        present = {child.tag for child in target}
        for child in joint:
            if isinstance(child.tag, str) and child.tag not in present:
                target.append(copy.deepcopy(child))
    for child in original:
        if isinstance(child.tag, str) and child.tag not in _MODELLED_TOP:
            written.append(copy.deepcopy(child))


def perturb_urdf_string(
    xml: str,
    rng: np.random.Generator,
    *,
    frame: str | None = None,
    axis_deg: float = DEFAULTS["axis_deg"],
    offset_mm: float = DEFAULTS["offset_mm"],
    length_pct: float = DEFAULTS["length_pct"],
    tool_mm: float | None = None,
    zero_deg: float = ZERO_DEG_DEFAULT,
    source: str = "<string>",
    mesh_filename: Callable[[str], str] | None = None,
) -> tuple[str, PerturbReport]:
    """The URDF text of an exact twin of ``xml``.

    Args:
        xml: The nominal URDF text.
        rng: The only source of randomness.
        frame: The end-effector frame; by default the chain tip (as :class:`Robot` chooses).
        axis_deg: Largest axis tilt [deg], in [0, 90].
        offset_mm: Largest origin shift [mm], >= 0.
        length_pct: Largest relative change of each origin translation [%], in [0, 100).
        tool_mm: Largest shift of the tool offset [mm], >= 0 (default
            ``DEFAULTS["tool_mm"]`` where a fixed joint carries the frame, else none).
        zero_deg: Largest joint zero offset [deg], in [0, 180] (revolute and continuous
            joints; 0: none).
        source: How to name the input in messages and in the report.
        mesh_filename: Maps each mesh file name to the one written (default: unchanged).

    Returns:
        (twin URDF text, report of what changed).

    Raises:
        URDFError: The URDF is malformed. FrameNotFoundError: Unknown frame.
        UnsupportedJointError: The chain has a joint the solvers do not handle.
        ParameterError: A bad magnitude, or a tool_mm > 0 given for a frame that no fixed
            joint carries (a moving joint's own link: no tool offset to shift).
    """
    rng = checks.generator("rng", rng)
    asked_tool = tool_mm
    tool_mm = DEFAULTS["tool_mm"] if tool_mm is None else tool_mm
    params = check_magnitudes(axis_deg, offset_mm, length_pct, tool_mm, zero_deg)
    max_zero = math.radians(params.get("zero_deg", 0.0))
    nominal = Robot.from_urdf_string(xml, frame=frame, source=source)
    urdf = _load(xml, source)
    check_tree(urdf, source)
    chain = set(nominal.joint_names)
    by_name = {j.name: j for j in urdf.robot.joints}
    link = _frame_link(urdf, nominal.frame)
    parent = next((j for j in urdf.robot.joints if j.child == link), None)
    has_tool = parent is not None and parent.type == "fixed" and parent.name not in chain
    if not has_tool and asked_tool is not None and params["tool_mm"] > 0:
        raise ParameterError(
            f"tool_mm {params['tool_mm']:g}: no fixed joint carries frame {nominal.frame!r} of "
            f"{source}, so it has no tool offset to shift; give tool_mm 0 or another frame"
        )
    if not has_tool:  # the magnitude used: the report and the file say no tool moved
        params["tool_mm"] = 0.0
    report = PerturbReport(source=source, frame=nominal.frame, params=params)
    max_tilt = math.radians(params["axis_deg"])
    for name in nominal.joint_names:  # base to tip, the order of Pinocchio's chain model
        joint = by_name[name]
        axis = np.asarray(joint.axis if joint.axis is not None else [1.0, 0.0, 0.0], dtype=float)
        axis = axis / np.linalg.norm(axis)
        origin = np.array(joint.origin if joint.origin is not None else np.eye(4), dtype=float)
        tilt = rng.uniform(0.0, max_tilt)
        new_axis = pin.exp3(tilt * _perpendicular_direction(rng, axis)) @ axis
        shift = rng.uniform(0.0, params["offset_mm"]) * 1e-3 * _random_direction(rng)
        scale = 1.0 + rng.uniform(-1.0, 1.0) * params["length_pct"] / 100.0
        xyz = origin[:3, 3].copy()
        origin[:3, 3] = scale * xyz + shift
        zero = 0.0
        if max_zero > 0 and joint.type in ("revolute", "continuous"):
            # Turning the joint frame about its own axis leaves the axis where it is.
            zero = rng.uniform(-max_zero, max_zero)
            origin[:3, :3] = origin[:3, :3] @ pin.exp3(zero * new_axis)
        joint.axis = new_axis
        joint.origin = origin
        report.joints.append(
            JointChange(
                name=name,
                type=joint.type,
                tilt_deg=math.degrees(float(np.arccos(np.clip(new_axis @ axis, -1.0, 1.0)))),
                shift_mm=float(np.linalg.norm(shift) * 1e3),
                scale=float(scale),
                axis_before=axis.tolist(),
                axis_after=new_axis.tolist(),
                xyz_before=xyz.tolist(),
                xyz_after=origin[:3, 3].tolist(),
                zero_offset_deg=math.degrees(zero),
            )
        )
    if has_tool:
        origin = np.array(parent.origin if parent.origin is not None else np.eye(4), dtype=float)
        shift = rng.uniform(0.0, params["tool_mm"]) * 1e-3 * _random_direction(rng)
        xyz = origin[:3, 3].copy()
        origin[:3, 3] = xyz + shift
        parent.origin = origin
        report.tool = ToolChange(
            joint=parent.name,
            shift_mm=float(np.linalg.norm(shift) * 1e3),
            xyz_before=xyz.tolist(),
            xyz_after=origin[:3, 3].tolist(),
        )
    if mesh_filename is not None:
        for ulink in urdf.robot.links:
            for item in ulink.visuals + ulink.collisions:
                mesh = item.geometry.mesh if item.geometry is not None else None
                if mesh is not None and mesh.filename:
                    mesh.filename = mesh_filename(mesh.filename)
    tree = urdf.write_xml()
    original = etree.fromstring(xml.encode("utf-8"), parser=etree.XMLParser(remove_comments=False))
    _restore_dropped(original, tree.getroot())
    p = params
    comment = etree.Comment(
        f" exact twin of {Path(source).name} made by fpik perturb: axis tilt <= {p['axis_deg']:g}"
        f" deg, origin shift <= {p['offset_mm']:g} mm, lengths +-{p['length_pct']:g} %, tool"
        f" shift <= {p['tool_mm']:g} mm"
        + (f", joint zero offsets <= {p['zero_deg']:g} deg" if "zero_deg" in p else "")
        + " "
    )
    tree.getroot().insert(0, comment)
    etree.indent(tree, space="  ")  # one element per line, whatever the input's layout
    buf = io.BytesIO()
    tree.write(buf, xml_declaration=True, pretty_print=True, encoding="utf-8")
    return buf.getvalue().decode("utf-8"), report


def perturb_urdf_file(
    path: str | Path,
    out_path: str | Path,
    rng: np.random.Generator,
    *,
    frame: str | None = None,
    **magnitudes: float,
) -> PerturbReport:
    """Reads a URDF file, writes its exact twin atomically (parent directories created).

    See :func:`perturb_urdf_string`.

    Mesh file names are rewritten to name the same files from the output's directory
    (:func:`fpik_pin.urdf.mesh_locator`: relative names stay relative, a ``package://`` URI
    that the output's directory does not resolve becomes an absolute path).

    Returns:
        The report of what changed.
    """
    path, out_path = checks.path("URDF file", path, URDFError), checks.path("out_path", out_path)
    xml = read_urdf_text(path)
    mapper = mesh_locator([path.resolve().parent], out_path.resolve().parent)
    twin, report = perturb_urdf_string(
        xml, rng, frame=frame, source=str(path), mesh_filename=mapper, **magnitudes
    )
    atomic.write_text(out_path, twin)  # OutputError names the path and the cause
    return report


def perturbed_twin(
    robot: Robot, rng: np.random.Generator, *, label: str = "", **magnitudes: float
) -> tuple[Robot, PerturbReport]:
    """An exact twin of a loaded robot, same frame; see :func:`perturb_urdf_string`.

    Args:
        robot: The nominal model.
        rng: Where the perturbation comes from.
        label: Appended to the twin's source (for example ``":seed3"``).
        **magnitudes: See :func:`perturb_urdf_string`.

    Returns:
        (the twin as a Robot with source ``perturbed:<robot.source><label>`` and its URDF
        text in ``urdf_xml``, with every mesh found as an absolute path (``package://`` and
        relative names alike) so the text works when written anywhere; the report).
    """
    if not isinstance(robot, Robot):
        raise ParameterError(f"robot must be a fpik_pin Robot, got {type(robot).__name__}")
    label = checks.text("label", label)
    twin_xml, report = perturb_urdf_string(
        robot.urdf_xml,
        rng,
        frame=robot.frame,
        source=robot.source,
        mesh_filename=mesh_locator(robot.package_dirs),
        **magnitudes,
    )
    twin = Robot.from_urdf_string(
        twin_xml,
        frame=robot.frame,
        source=f"perturbed:{robot.source}{label}",
        package_dirs=robot.package_dirs,
    )
    twin.name = f"{robot.name}_twin"
    return twin, report


__all__ = [
    "DEFAULTS",
    "MAGNITUDES",
    "ZERO_DEG_DEFAULT",
    "JointChange",
    "PerturbReport",
    "ToolChange",
    "check_magnitudes",
    "perturb_urdf_file",
    "perturb_urdf_string",
    "perturbed_twin",
]
