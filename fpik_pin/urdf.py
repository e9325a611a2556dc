"""URDF text: reading, parsing (yourdfpy), mesh paths, and the checks Pinocchio does not make.

Everything here works on the XML and yourdfpy's model only; building the Pinocchio model is
:mod:`fpik_pin.robot`'s job. The checks reject what Pinocchio would mis-read silently or
report with a vague message: kinematic loops, duplicate names, dangling links, unknown joint
types, non-finite origins, zero axes and inverted limits.
"""

from __future__ import annotations

import io
import logging
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yourdfpy
from lxml import etree

from fpik_pin import checks
from fpik_pin.exceptions import URDFError

_LOG = logging.getLogger(__name__)

#: The joint types of the URDF specification.
URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
# A joint axis shorter than this has no usable direction (Pinocchio would build a wrong model).
_MIN_AXIS_NORM = 1e-6


def read_urdf_text(path: Path) -> str:
    """The text of a URDF file.

    Raises:
        URDFError: The path does not exist, is not a file, or cannot be read as UTF-8.
    """
    path = checks.path("URDF file", path, URDFError)
    if not path.exists():
        raise URDFError(f"URDF file {str(path)!r} does not exist")
    if not path.is_file():
        raise URDFError(f"URDF path {str(path)!r} is not a file")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise URDFError(f"URDF file {str(path)!r} cannot be read: {exc}") from exc


def parse_urdf(xml: str, source: str, **load_options: Any) -> yourdfpy.URDF:
    """The yourdfpy model of ``xml`` (no meshes); ``load_options`` go to ``URDF.load``.

    Args:
        xml: The URDF text.
        source: How to name it in messages (a file path, ``<string>``, ...).
        **load_options: Passed to ``yourdfpy.URDF.load`` (e.g. a ``filename_handler``).

    Raises:
        URDFError: Empty, not well-formed XML, no ``<robot>`` root, or rejected by yourdfpy.
    """
    if not isinstance(xml, str):
        raise URDFError(f"URDF text must be a str, got {type(xml).__name__} ({source})")
    if not xml.strip():
        raise URDFError(f"URDF {source} is empty")
    # Strict parse first: on broken XML yourdfpy falls back to lxml's recover mode (logging two
    # errors) and hands a partial document on, which then fails later with a misleading message.
    # Entities are not expanded and no DTD is loaded: yourdfpy (lxml) would expand internal
    # entities and urdfdom would not, so the two would read different documents. A DTD is
    # therefore refused outright.
    parser = etree.XMLParser(resolve_entities=False, load_dtd=False, no_network=True)
    try:
        root = etree.fromstring(xml.encode("utf-8"), parser=parser)
    except etree.XMLSyntaxError as exc:
        why = " ".join(str(exc).split())  # one line (lxml's message may hold a newline)
        raise URDFError(f"URDF {source} is not well-formed XML: {why}") from exc
    docinfo = root.getroottree().docinfo
    if docinfo.doctype or docinfo.internalDTD is not None:
        raise URDFError(
            f"URDF {source} has a document type declaration (<!DOCTYPE ...>); DTDs and "
            "entities are not allowed in a URDF"
        )
    if root.tag != "robot":
        raise URDFError(f"URDF {source} has root element <{root.tag}>; a URDF has <robot>")
    check_not_xacro(root, source)
    check_joint_elements(root, source)
    try:
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite origins: see _check_joint
            return yourdfpy.URDF.load(
                io.BytesIO(xml.encode("utf-8")),
                build_scene_graph=False,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
                **load_options,
            )
    except Exception as exc:  # lxml and yourdfpy raise many unrelated types
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise URDFError(f"URDF {source} is malformed: {msg}") from exc


#: The XML namespace of xacro, ROS's URDF macro language.
XACRO_NAMESPACE = "http://www.ros.org/wiki/xacro"


def check_not_xacro(root: Any, source: str) -> None:
    """Refuses xacro (macros, properties, ``${...}`` or ``$(...)`` values) before it is read.

    Unexpanded, its numbers and included links read as malformed joints or a missing root.

    Raises:
        URDFError: The first xacro element or substitution, named, with how to expand it.
    """
    found = ""
    for element in root.iter():
        tag = element.tag if isinstance(element.tag, str) else ""
        if tag.startswith("{" + XACRO_NAMESPACE + "}"):
            found = f"<xacro:{etree.QName(element).localname}>"
            break
        value = next((v for v in element.attrib.values() if "${" in v or "$(" in v), None)
        if value is not None:
            found = f'"{value:.40}"'
            break
    if found:
        raise URDFError(
            f"URDF {source} is xacro, not URDF ({found}); expand it first, e.g. "
            "`xacro arm.urdf.xacro > arm.urdf` (ROS's xacro command)"
        )


#: The largest |origin| entry of a joint [m or rad]: beyond, the numbers overflow downstream.
MAX_ORIGIN = 1e6
#: The most movable joints a URDF may have (Pinocchio's data is quadratic in them).
MAX_MOVABLE_JOINTS = 1000


def _numbers(element: Any, attribute: str, count: int | None) -> list[float] | None:
    """The numbers of an attribute (None when absent); ValueError when malformed."""
    text = element.get(attribute)
    if text is None:
        return None
    values = [float(v) for v in text.split()]
    if count is not None and len(values) != count:
        raise ValueError(f"{len(values)} values, {count} expected")
    return values


def check_joint_elements(root: Any, source: str) -> None:
    """Checks every ``<joint>`` element's data as urdfdom (Pinocchio's parser) will read it.

    Caught here, each with the joint's name, instead of urdfdom's C++ lines on stderr and
    Pinocchio's "does not contain a valid URDF model": a joint without a name, an origin or
    axis without 3 numbers, no parent or child link, a revolute or prismatic joint without
    ``<limit>``, a non-finite lower or upper limit; and a link without a name.

    Raises:
        URDFError: The first bad joint, named.
    """
    for number, link in enumerate(root.findall("link")):
        if not link.get("name"):
            raise URDFError(f"URDF {source}: link number {number + 1} has no name attribute")
    joints = root.findall("joint")
    movable = sum(j.get("type") not in ("fixed", None) for j in joints)
    if movable > MAX_MOVABLE_JOINTS:  # Pinocchio's data grows with the square of the dofs
        raise URDFError(
            f"URDF {source} has {movable} movable joints; at most {MAX_MOVABLE_JOINTS} are "
            "supported"
        )
    for number, joint in enumerate(joints):
        name = joint.get("name")
        if not name:
            raise URDFError(f"URDF {source}: joint number {number + 1} has no name attribute")
        where = f'URDF {source}: joint "{name}"'
        for tag in ("origin", "axis", "limit", "parent", "child", "mimic"):
            if len(joint.findall(tag)) > 1:  # which one counts differs between readers
                raise URDFError(f"{where} has {len(joint.findall(tag))} <{tag}> elements; one")
        for tag, attribute in (("origin", "xyz"), ("origin", "rpy"), ("axis", "xyz")):
            element = joint.find(tag)
            if element is None:
                continue
            try:
                values = _numbers(element, attribute, 3)
            except ValueError as exc:
                text = element.get(attribute)
                raise URDFError(
                    f'{where} has {tag} {attribute}="{text:.60}": {exc}; need 3 numbers'
                ) from None
            if tag == "origin" and values and any(math.isfinite(v) and abs(v) > MAX_ORIGIN
                                                  for v in values):  # fmt: skip
                unit = "m" if attribute == "xyz" else "rad"
                raise URDFError(
                    f'{where} has origin {attribute}="{element.get(attribute):.60}"; values '
                    f"beyond {MAX_ORIGIN:g} {unit} are not a robot (lengths are in metres)"
                )
        for end in ("parent", "child"):
            element = joint.find(end)
            if element is None or not element.get("link"):
                raise URDFError(f'{where} has no <{end} link="..."/>')
        if joint.find("parent").get("link") == joint.find("child").get("link"):
            raise URDFError(f'{where} makes a kinematic loop: link "{joint.find("child").get("link")}"'
                            " is its parent and its child")  # fmt: skip
        kind = joint.get("type")
        limit = joint.find("limit")
        if kind in ("revolute", "prismatic") and limit is None:
            raise URDFError(
                f"{where} is {kind} but has no <limit> (lower, upper, effort, velocity); "
                "a URDF needs one for revolute and prismatic joints"
            )
        if limit is not None:
            for attribute in ("lower", "upper"):
                try:
                    values = _numbers(limit, attribute, 1)
                except ValueError:
                    values = [math.nan]
                if values is not None and not math.isfinite(values[0]):
                    raise URDFError(
                        f'{where} has limit {attribute}="{limit.get(attribute):.40}"; '
                        "need a finite number"
                    )


def check_tree(urdf: yourdfpy.URDF, source: str) -> None:
    """Rejects what Pinocchio would mis-read silently: loops and duplicate names.

    Raises:
        URDFError: Duplicate link or joint names, a link with two parents, a joint naming a
            missing link, bad joint data (see :func:`check_joint`), or not exactly one root.
    """
    robot = urdf.robot
    link_names = [link.name for link in robot.links]
    joint_names = [joint.name for joint in robot.joints]
    for kind, names in (("link", link_names), ("joint", joint_names)):
        seen: set[str] = set()
        for name in names:
            if name in seen:
                raise URDFError(f'URDF {source} has two {kind}s named "{name}"')
            seen.add(name)
    children: dict[str, str] = {}
    for joint in robot.joints:
        if joint.child in children:
            raise URDFError(
                f'URDF {source} has a kinematic loop: link "{joint.child}" is the child of both '
                f'"{children[joint.child]}" and "{joint.name}"; only trees are supported'
            )
        children[joint.child] = joint.name
    for joint in robot.joints:
        for end in (joint.parent, joint.child):
            if end not in link_names:
                raise URDFError(
                    f'URDF {source}: joint "{joint.name}" names link "{end}", which does not exist'
                )
    for joint in robot.joints:
        check_joint(joint, source)
    roots = [name for name in link_names if name not in children]
    if len(roots) != 1:
        raise URDFError(
            f"URDF {source} must have exactly one root link, found {len(roots)}: "
            f"{', '.join(roots) or 'none (every link has a parent: a loop)'}"
        )


def check_joint(joint: yourdfpy.Joint, source: str) -> None:
    """Rejects joint data Pinocchio would reject with a vague message or accept as nonsense.

    Raises:
        URDFError: An unknown type, a non-finite origin, an axis without direction, or
            lower > upper.
    """
    where = f'URDF {source}: joint "{joint.name}"'
    if joint.type not in URDF_JOINT_TYPES:
        raise URDFError(
            f'{where} has type "{joint.type}"; URDF joint types: {", ".join(URDF_JOINT_TYPES)}'
        )
    if joint.origin is not None and not np.all(np.isfinite(joint.origin)):
        raise URDFError(f"{where} has a non-finite origin")
    if joint.type not in ("revolute", "continuous", "prismatic"):
        return
    axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        squared = float(np.dot(axis, axis)) if np.all(np.isfinite(axis)) else math.nan
    if math.isinf(squared):  # Pinocchio's normalization would overflow: a dead joint
        raise URDFError(
            f"{where} has axis {axis.tolist()}, whose length overflows; give a unit vector"
        )
    if not (math.isfinite(squared) and math.sqrt(squared) >= _MIN_AXIS_NORM):
        raise URDFError(f"{where} has axis {axis.tolist()}, which has no direction")
    limit = joint.limit
    if joint.type != "continuous" and limit is not None:
        lower, upper = limit.lower, limit.upper
        if lower is not None and upper is not None and not lower <= upper:
            raise URDFError(
                f"{where} has limits lower = {lower}, upper = {upper}; need lower <= upper"
            )


def distinct_joint_names(xml: str, urdf: yourdfpy.URDF, source: str) -> str:
    """``xml`` with every joint that shares its name with a link renamed ``<name>_joint``.

    URDF allows a joint and a link of the same name (so100 has both a "gripper" joint and link);
    Pinocchio then has two frames of that name and cannot build a reduced model. Link (body)
    frames keep their names; the renamed joints are logged.
    """
    links = {link.name for link in urdf.robot.links}
    joints = {joint.name for joint in urdf.robot.joints}
    clashes = sorted(links & joints)
    if not clashes:
        return xml
    root = etree.fromstring(xml.encode("utf-8"))
    renamed = {}
    for name in clashes:
        new = f"{name}_joint"
        while new in links or new in joints:
            new += "_"
        renamed[name] = new
    for element in root.iter("joint"):
        if element.get("name") in renamed and element.getparent() is root:
            element.set("name", renamed[element.get("name")])
    for element in root.iter("mimic"):
        if element.get("joint") in renamed:
            element.set("joint", renamed[element.get("joint")])
    _LOG.info("%s: joints renamed where a link has the same name: %s", source, renamed)
    return etree.tostring(root, encoding="unicode")


def mimic_joint_names(urdf: yourdfpy.URDF) -> set[str]:
    """The names of the joints that mimic another joint."""
    return {j.name for j in urdf.robot.joints if j.mimic is not None}


#: The prefix of a ROS package URI.
PACKAGE = "package://"


def find_mesh(fname: str, package_dirs: Sequence[str | Path]) -> Path | None:
    """The file a mesh name names when a URDF is read with ``package_dirs``, or None.

    As Pinocchio looks: an absolute name as it is; a ``package://pkg/rest`` URI as
    ``dir/pkg/rest`` or ``dir/rest``, and a relative name as ``dir/name``, in each of
    ``package_dirs`` in turn (a URDF file's own directory, by default). Other URIs: None.
    """
    if fname.startswith(PACKAGE):
        rest = fname[len(PACKAGE) :]
        tails = [rest, rest.split("/", 1)[-1]]
    elif "://" in fname:
        return None
    elif os.path.isabs(fname):
        return Path(fname) if os.path.isfile(fname) else None
    else:
        tails = [fname]
    for d in package_dirs:
        for tail in tails:
            candidate = Path(d) / tail
            if candidate.is_file():
                return candidate.resolve()
    return None


def mesh_locator(
    package_dirs: Sequence[str | Path], out_dir: str | Path | None = None
) -> Callable[[str], str]:
    """Rewrites a mesh name so that a URDF written to ``out_dir`` still finds the same file.

    For URDF text read with ``package_dirs`` and written to ``out_dir`` (then read with its
    own directory, as :meth:`fpik_pin.Robot.from_urdf` does). A name that finds the same file
    from there is kept (so is a ``package://`` URI a ROS workspace resolves); a relative name
    becomes the path from ``out_dir`` to its file (the pair can move together); a
    ``package://`` URI becomes its file's absolute path. With ``out_dir`` None (text kept in
    memory, written anywhere later) every name found becomes its absolute path. A relative
    name not found is still re-pointed from the first package directory; other names not
    found are kept.
    """
    dirs = [Path(d) for d in package_dirs]
    out = None if out_dir is None else Path(out_dir).resolve()

    def fix(fname: str) -> str:
        found = find_mesh(fname, dirs)
        relative = "://" not in fname and not os.path.isabs(fname)
        if found is None:
            if relative and dirs and out is not None:
                return os.path.relpath(dirs[0].resolve() / fname, out)
            return fname
        if out is not None and find_mesh(fname, [out]) == found:
            return fname
        if relative and out is not None:
            return os.path.relpath(found, out)
        return str(found)

    return fix


def with_mesh_names(xml: str, fix: Callable[[str], str]) -> str:
    """``xml`` with every ``<mesh filename>`` rewritten by ``fix`` (the rest kept as it is)."""
    parser = etree.XMLParser(remove_comments=False, resolve_entities=False, load_dtd=False)
    root = etree.fromstring(xml.encode("utf-8"), parser=parser)
    meshes = [m for m in root.iter("mesh") if m.get("filename")]
    if not meshes:
        return xml
    for mesh in meshes:
        mesh.set("filename", fix(mesh.get("filename")))
    # The whole document: comments before <robot> are kept too.
    text = etree.tostring(root.getroottree(), xml_declaration=True, encoding="utf-8")
    return text.decode("utf-8") + "\n"


__all__ = [
    "URDF_JOINT_TYPES",
    "check_joint",
    "check_joint_elements",
    "check_not_xacro",
    "check_tree",
    "distinct_joint_names",
    "find_mesh",
    "mesh_locator",
    "mimic_joint_names",
    "parse_urdf",
    "read_urdf_text",
    "with_mesh_names",
]
