"""What an exact twin changed: per chain joint, at the tool, and the table ``fpik perturb`` prints.

:func:`fpik_pin.perturb.perturb_urdf_string` fills a :class:`PerturbReport` as it perturbs:
one :class:`JointChange` per chain joint (tilt, origin shift, length factor, zero offset, the
axis and origin before and after) and a :class:`ToolChange` when a fixed joint carries the
frame. :meth:`PerturbReport.to_dict` is its JSON form, :meth:`PerturbReport.format` the table.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class JointChange:
    """What :func:`perturb_urdf_string` did to one chain joint.

    Attributes:
        name: The joint's name.
        type: revolute, continuous or prismatic.
        tilt_deg: Angle between the old and the new axis [deg].
        shift_mm: Length of the added origin shift [mm].
        scale: The factor applied to the origin translation.
        axis_before: Unit axis in the joint frame, before. axis_after: after.
        xyz_before: Origin translation [m] in the parent link frame, before. xyz_after: after.
        zero_offset_deg: The joint's zero offset [deg] (0 unless ``zero_deg`` > 0).
    """

    name: str
    type: str
    tilt_deg: float
    shift_mm: float
    scale: float
    axis_before: list[float]
    axis_after: list[float]
    xyz_before: list[float]
    xyz_after: list[float]
    zero_offset_deg: float = 0.0


@dataclass
class ToolChange:
    """The tool offset's change: the fixed joint ``joint`` that carries the frame's link.

    Attributes:
        joint: The fixed joint's name.
        shift_mm: Length of the shift [mm].
        xyz_before: Origin translation [m], before. xyz_after: after.
    """

    joint: str
    shift_mm: float
    xyz_before: list[float]
    xyz_after: list[float]


@dataclass
class PerturbReport:
    """What changed between a nominal URDF and its exact twin.

    Attributes:
        source: Where the nominal URDF came from.
        frame: The end-effector frame whose chain was perturbed.
        params: The magnitudes used (``axis_deg``, ``offset_mm``, ``length_pct``, ``tool_mm``).
        joints: One entry per chain joint, base to tip.
        tool: The tool offset's change, or None when the frame's link hangs on a moving joint.
    """

    source: str
    frame: str
    params: dict[str, float]
    joints: list[JointChange] = field(default_factory=list)
    tool: ToolChange | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return asdict(self)

    def format(self) -> str:
        """A human-readable table of the changes."""
        p = self.params
        lines = [
            f"exact twin of {self.source} (frame {self.frame}): "
            f"axis tilt <= {p['axis_deg']:g} deg, origin shift <= {p['offset_mm']:g} mm, "
            f"lengths +-{p['length_pct']:g} %, "
            f"tool shift <= {p['tool_mm']:g} mm"
            + (f", joint zero offsets <= {p['zero_deg']:g} deg" if p.get("zero_deg") else ""),
            f"  {'joint':<28} {'tilt [deg]':>10} {'shift [mm]':>10} {'length x':>9}",
        ]
        for j in self.joints:
            lines.append(f"  {j.name:<28} {j.tilt_deg:>10.3f} {j.shift_mm:>10.3f} {j.scale:>9.4f}")
        if self.tool is None:
            lines.append("  tool: the frame's link hangs on a moving joint; no tool offset moved")
        else:
            lines.append(
                f"  tool ({self.tool.joint}): shifted {self.tool.shift_mm:.3f} mm, "
                f"{_fmt(self.tool.xyz_before)} -> {_fmt(self.tool.xyz_after)} m"
            )
        return "\n".join(lines)


def _fmt(v: list[float]) -> str:
    return "(" + ", ".join(f"{x:.5f}" for x in v) + ")"


__all__ = ["JointChange", "PerturbReport", "ToolChange"]
