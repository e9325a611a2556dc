"""fpik_pin: adaptive, matrix-inversion-free inverse kinematics for redundant arms."""

from fpik_pin.exceptions import FpikError
from fpik_pin.paper_arms import paper_arm
from fpik_pin.robot import Robot

__version__ = "0.1.0"

__all__ = ["FpikError", "Robot", "__version__", "paper_arm"]
