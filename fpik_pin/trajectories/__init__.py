"""Trajectories of the tool: read from CSV / NPZ files or generated on the nominal model.

A trajectory is a grid of s values (strictly increasing, unit of your choice; the paper's
resolution is 1e-3) and one target pose per grid point, as pose12 rows (see
:mod:`fpik_pin.pose`: 9 rotation entries row-major, then the position [m]).

* :mod:`~fpik_pin.trajectories.files`: CSV and NPZ files (:class:`Trajectory`).
* :mod:`~fpik_pin.trajectories.generated`: ``joint:``, ``line:`` and ``circle:`` specs.
* :mod:`~fpik_pin.trajectories.spec`: :func:`load` (either), the reach check.
"""

from fpik_pin.trajectories.files import (
    MATRIX_COLUMNS,
    POSITION_COLUMNS,
    QUAT_COLUMNS,
    QUAT_TOL,
    ROTATION_TOL,
    Trajectory,
    read_csv,
    read_npz,
    read_tum,
    write_csv,
)
from fpik_pin.trajectories.generated import (
    GENERATED_KINDS,
    GRAMMAR,
    HOME_OFFSETS,
    MAX_POINTS,
    JointTerm,
    dexterity,
    generate,
    grid,
    home_configuration,
    is_generated,
    joint_motion,
    parse_joint_spec,
)
from fpik_pin.trajectories.spec import REACH_FACTOR, check_reach, load, reach, read_trajectory

__all__ = [
    "GENERATED_KINDS",
    "GRAMMAR",
    "HOME_OFFSETS",
    "MATRIX_COLUMNS",
    "MAX_POINTS",
    "POSITION_COLUMNS",
    "QUAT_COLUMNS",
    "QUAT_TOL",
    "REACH_FACTOR",
    "ROTATION_TOL",
    "JointTerm",
    "Trajectory",
    "check_reach",
    "dexterity",
    "generate",
    "grid",
    "home_configuration",
    "is_generated",
    "joint_motion",
    "load",
    "parse_joint_spec",
    "reach",
    "read_csv",
    "read_npz",
    "read_trajectory",
    "read_tum",
    "write_csv",
]
