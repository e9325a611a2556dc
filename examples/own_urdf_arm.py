"""Your own URDF arm: load it, make an "exact" twin, track a tool path, write the joint path.

The arm here is a 6-joint URDF written by the script (replace ARM with your file's text, or
call fp.Robot.from_urdf("my_arm.urdf")). Its twin stands for the real arm: the same joints with
tilted axes and longer links (`fpik perturb` on the command line).

    python examples/own_urdf_arm.py --out my_run
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import fpik_pin as fp
from fpik_pin import atomic
from fpik_pin.metrics import summary
from fpik_pin.perturb import perturb_urdf_file
from fpik_pin.trajectories import home_configuration, load


def joint(name, parent, child, xyz, axis, lower=-3.0, upper=3.0):
    """One revolute joint element with its limits [rad]."""
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>'
            f'<limit lower="{lower}" upper="{upper}" effort="10" velocity="2"/></joint>')  # fmt: skip


LINKS = ["base", "l1", "l2", "l3", "l4", "l5", "l6", "tool"]
JOINTS = [
    ("j1", "0 0 0.15", "0 0 1"),
    ("j2", "0 0 0.10", "0 1 0"),
    ("j3", "0.35 0 0", "0 1 0"),
    ("j4", "0.30 0 0", "1 0 0"),
    ("j5", "0.05 0 0", "0 1 0"),
    ("j6", "0.05 0 0", "1 0 0"),
]
ARM = (
    '<robot name="my_arm">'
    + "".join(f'<link name="{n}"/>' for n in LINKS)
    + "".join(joint(n, LINKS[i], LINKS[i + 1], x, a) for i, (n, x, a) in enumerate(JOINTS))
    + '<joint name="flange" type="fixed"><parent link="l6"/><child link="tool"/>'
    '<origin xyz="0.08 0 0"/></joint></robot>'
)


def track_into(out: Path) -> None:
    """Writes the arm and its twin into ``out``, tracks a circle, writes joints.csv."""
    (out / "arm.urdf").write_text(ARM)

    nominal = fp.Robot.from_urdf(out / "arm.urdf", frame="tool")
    perturb_urdf_file(out / "arm.urdf", out / "twin.urdf", np.random.default_rng(7))
    real = fp.ModelPlant(fp.Robot.from_urdf(out / "twin.urdf", frame="tool"))
    q0 = home_configuration(nominal)
    traj = load("circle:0.04:xz", nominal, q0, duration=1.0, resolution=2e-3)
    result = fp.track(nominal, real, traj.poses, q0, fp.DampedLeastSquaresSolver(), s=traj.s)
    m = summary(result)
    print(f"{nominal.name}: {nominal.nq} joints, frame {nominal.frame}; status {result.status}")
    print(f"position error after the warm-up: rms {m['position_rms']:.3g} m, "
          f"max {m['position_max']:.3g} m; limits respected: "
          f"{bool(np.all((result.q >= nominal.lower) & (result.q <= nominal.upper)))}")  # fmt: skip
    lines = [",".join(["s", *nominal.joint_names])]
    lines += [
        ",".join(f"{v:.9g}" for v in (s, *q)) for s, q in zip(result.s, result.q, strict=True)
    ]
    (out / "joints.csv").write_text("\n".join(lines) + "\n")


def main() -> None:
    """Writes the arm and its twin, tracks a circle, writes joints.csv."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=None, help="folder for arm.urdf, twin.urdf, joints.csv")
    args = p.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="own_arm_"))
    # The three files are one set: they replace an earlier run's together, or not at all.
    with atomic.output_set(out, ("arm.urdf", "twin.urdf", "joints.csv")) as staged:
        track_into(staged.stage)
    print(f"wrote {out / 'joints.csv'}")


if __name__ == "__main__":
    main()
