"""Which robot: one resolver from a name, a result's ``source`` string or a URDF path.

:func:`load_robot` is the only place that turns a robot *spec* into a :class:`Robot`; the
library, every ``fpik`` command and the viewer go through it. A spec is one of

* ``paper`` (= ``paper:nominal``) or ``paper:exact``: the paper's 8-DoF arms;
* an example-robot-data arm by name (``panda``, ``ur5``, ...: :data:`EXAMPLE_ARMS`), also
  as ``example-robot-data:<name>``, the ``source`` its robots and results record;
* the path of a URDF file (a :class:`os.PathLike` is always a path; a string is one when it
  has a directory separator, ends in ``.urdf`` / ``.xml`` or names an existing file).

These are exactly the ``source`` strings :class:`Robot` records, except for robots that only
exist in memory (perturbed twins, arms with locked joints, URDF text): those cannot be
rebuilt by name, and the error says so.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from fpik_pin.exceptions import RobotNotFoundError
from fpik_pin.paper_arms import VARIANTS, paper_arm
from fpik_pin.robot import Robot

#: The paper's arm as a spec: its nominal model.
PAPER = "paper"
#: Prefix of the paper arms' specs and sources (``paper:nominal``, ``paper:exact``).
PAPER_PREFIX = "paper:"
#: Prefix of the example-robot-data arms' sources.
ERD_PREFIX = "example-robot-data:"
#: What every unknown-robot message adds to the list of names.
_OTHER_SPECS = "or example-robot-data:<name>, or the path of a URDF file"


@dataclass(frozen=True)
class ArmSpec:
    """An example-robot-data arm that fpik_pin loads as a serial chain.

    Attributes:
        name: The name in example-robot-data's ``ROBOTS`` table.
        frame: The default end-effector frame (flange or hand, never a finger).
        urdf: The URDF file's name, where example-robot-data's loader names another arm's
            (None: the loader's own).
    """

    name: str
    frame: str
    urdf: str | None = None


# Default end-effector frames: the flange / hand of each serial arm that example-robot-data ships.
EXAMPLE_ARMS: dict[str, ArmSpec] = {
    spec.name: spec
    for spec in (
        ArmSpec("panda", "panda_hand"),
        ArmSpec("panda_collision", "panda_hand"),
        # example-robot-data 5.0 maps "ur3" to its UR5 loader (ur5_robot.urdf): a UR5's
        # lengths under a UR3's name. The UR3's own file ships beside it.
        ArmSpec("ur3", "tool0", urdf="ur3_robot.urdf"),
        ArmSpec("ur3_limited", "tool0"),
        ArmSpec("ur3_gripper", "tool0"),
        ArmSpec("ur5", "tool0"),
        ArmSpec("ur5_limited", "tool0"),
        ArmSpec("ur5_gripper", "tool0"),
        ArmSpec("ur10", "tool0"),
        ArmSpec("ur10_limited", "tool0"),
        ArmSpec("kinova", "j2s6s200_end_effector"),
        ArmSpec("xarm7", "link_eef"),
        ArmSpec("z1", "gripperStator"),
        ArmSpec("talos_arm", "gripper_left_base_link"),
        ArmSpec("bravo7_no_ee", "end_effector_ball"),
        ArmSpec("bravo7_gripper", "grasping_poing"),  # sic: the URDF's grasp-point frame
        ArmSpec("falcon_bravo7_no_ee", "end_effector_ball"),
        ArmSpec("falcon_bravo7_gripper", "grasping_poing"),
        ArmSpec("bluevolta_bravo7_no_ee", "end_effector_ball"),
        ArmSpec("bluevolta_bravo7_gripper", "grasping_poing"),
        ArmSpec("so100", "gripper"),
        ArmSpec("so101", "gripper_frame_link"),
    )
}


def robot_names() -> list[str]:
    """Every robot name :func:`load_robot` accepts (besides URDF paths), paper arms first."""
    return [PAPER, *(PAPER_PREFIX + v for v in VARIANTS), *EXAMPLE_ARMS]


def load_robot(spec: str | os.PathLike[str], frame: str | None = None) -> Robot:
    """The robot a spec names: a paper arm, an example-robot-data arm or a URDF file.

    Args:
        spec: ``paper``, ``paper:nominal``, ``paper:exact``, an example-robot-data arm
            (``panda`` or ``example-robot-data:panda``), or a URDF path (see the module).
        frame: The end-effector frame; by default ``tool`` for the paper arms, the flange or
            hand for example-robot-data arms, the chain tip for URDF files.

    Returns:
        The robot; its ``source`` is a spec that loads it again.

    Raises:
        RobotNotFoundError: An unknown name, or a source of a robot that exists only in
            memory (the message lists the valid names).
        URDFError: A missing, unreadable or malformed URDF file.
        FrameNotFoundError: ``frame`` is not in the model (the message lists its frames).
        UnsupportedJointError: The chain has a floating, planar, spherical or mimic joint.
    """
    if isinstance(spec, os.PathLike):
        return Robot.from_urdf(spec, frame=frame)
    if not isinstance(spec, str):
        raise RobotNotFoundError(repr(spec), robot_names(), hint=_OTHER_SPECS)
    if spec.lstrip().startswith("<") and "<robot" in spec:  # the file's text, not its name
        raise RobotNotFoundError(
            " ".join(spec.split())[:30] + "...",
            robot_names(),
            hint="that is URDF text, not a name or path: load it with "
            "fp.Robot.from_urdf_string(text, frame=...)",
        )
    if spec.startswith("perturbed:") or "[locked " in spec:
        hint = "a perturbed twin or an arm with locked joints cannot be rebuilt by name; give "
        raise RobotNotFoundError(spec, robot_names(), hint=hint + "its URDF file instead")
    if spec == PAPER or spec.startswith(PAPER_PREFIX):
        variant = "nominal" if spec == PAPER else spec.removeprefix(PAPER_PREFIX)
        if variant not in VARIANTS:
            raise RobotNotFoundError(spec, robot_names(), hint=_OTHER_SPECS)
        return paper_arm(variant, frame="tool" if frame is None else frame)  # type: ignore[arg-type]
    if spec.startswith(ERD_PREFIX) or spec in EXAMPLE_ARMS:
        return example_arm(spec.removeprefix(ERD_PREFIX), frame)
    if _is_path(spec):
        return Robot.from_urdf(spec, frame=frame)
    raise RobotNotFoundError(spec, robot_names(), hint=_OTHER_SPECS)


def _is_path(spec: str) -> bool:
    seps = {os.sep, "/"} | ({os.altsep} if os.altsep else set())
    return any(s in spec for s in seps) or spec.endswith((".urdf", ".xml")) or Path(spec).is_file()


def example_arm(name: str, frame: str | None = None) -> Robot:
    """An example-robot-data arm by its name there (see :meth:`Robot.from_example_robot_data`).

    Raises:
        RobotNotFoundError: ``name`` is not one of :data:`EXAMPLE_ARMS`.
    """
    if name not in EXAMPLE_ARMS:
        raise RobotNotFoundError(name, sorted(EXAMPLE_ARMS))
    path, package_dir = example_robot_data_urdf(name)
    robot = Robot.from_urdf(
        path, frame=frame or EXAMPLE_ARMS[name].frame, package_dirs=[package_dir]
    )
    robot.name = name
    robot.source = f"{ERD_PREFIX}{name}"
    return robot


def example_robot_data_urdf(name: str) -> tuple[str, str]:
    """The URDF path of an example-robot-data robot and the directory for its meshes.

    Args:
        name: A name of example-robot-data's ``ROBOTS`` table.

    Returns:
        (urdf_path, package_dir).

    Raises:
        RobotNotFoundError: Unknown name or example-robot-data is not installed.
    """
    try:
        import example_robot_data as erd
        from example_robot_data.robots_loader import ROBOTS
    except ImportError as exc:  # pragma: no cover - it is a dependency
        raise RobotNotFoundError(name, []) from exc
    if name not in ROBOTS:
        raise RobotNotFoundError(name, sorted(EXAMPLE_ARMS))
    loader = ROBOTS[name]
    spec = EXAMPLE_ARMS.get(name)
    filename = spec.urdf if spec is not None and spec.urdf else loader.urdf_filename
    rel = str(Path(loader.path) / loader.urdf_subpath / filename)
    model_path = erd.getModelPath(rel)
    return str(Path(model_path) / rel), str(Path(model_path).parent.parent)


__all__ = [
    "ERD_PREFIX",
    "EXAMPLE_ARMS",
    "PAPER",
    "PAPER_PREFIX",
    "ArmSpec",
    "example_arm",
    "example_robot_data_urdf",
    "load_robot",
    "robot_names",
]
