"""Regenerates robots/8dof_nominal.urdf and robots/8dof_exact.urdf from the paper's tables."""

from fpik_pin.paper_arms import write_arm_urdfs

if __name__ == "__main__":
    for path in write_arm_urdfs():
        print(f"wrote {path}")
