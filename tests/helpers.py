"""Helpers shared by test modules: tolerances, runs, plants that pick a lane, URDFs, the CLI."""

from __future__ import annotations

import functools
import io
import shutil
import sys
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from lxml import etree

import fpik_pin as fp
from fpik_pin.calibration import CalibrationWarning
from fpik_pin.cli import main
from fpik_pin.plant import with_noise

#: Finite-difference step for Jacobian checks [rad or m].
FD_STEP = 1e-6
#: Max entry difference allowed between an analytic and a central-difference Jacobian.
FD_TOL = 1e-7
#: Agreement of two independent FK implementations of the same chain.
FK_TOL = 1e-12


#: q's relative perturbation that measures a reference run's rounding sensitivity.
NUDGE = 1e-15
ROBOTS = Path(__file__).resolve().parent.parent / "robots"
NOMINAL = str(ROBOTS / "8dof_nominal.urdf")
EXACT = str(ROBOTS / "8dof_exact.urdf")

#: Scenario-1-like run: q1 moves by this much per grid point [rad] (s resolution 1e-3).
Q1_RATE = 1e-3
GRID_POINTS = 120
#: The paper's S1 start configuration.
Q0 = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])


def scenario1_targets(nominal, points=GRID_POINTS, q0=Q0):
    """Targets of a run that moves only q1 on the nominal model, pose12 rows (points, 12)."""
    qs = np.tile(q0, (points, 1))
    qs[:, 0] += Q1_RATE * np.arange(points)
    return np.array([nominal.pose12(q) for q in qs])


class Sensor:
    """A plant with only ``nq`` and ``measure``: the generic lane, whatever the solver.

    Attributes:
        calls: How many readings were taken.
    """

    def __init__(self, robot):
        self._robot = robot
        self.nq = robot.nq
        self.calls = 0

    def measure(self, q):
        self.calls += 1
        return self._robot.pose12(q)


class NoisySensor(Sensor):
    """A noisy plant with only ``nq`` and ``measure``: ``ModelPlant``'s noise, the generic lane.

    ``with_noise`` with the same generator and levels, so it reads what
    ``fp.ModelPlant(robot, std_position, std_rotation, rng)`` reads; its levels have
    ModelPlant's names (``SecantSolver.from_plant`` reads them).
    """

    def __init__(self, robot, std_position, std_rotation, rng):
        super().__init__(robot)
        self.noise_std_position, self.noise_std_rotation = std_position, std_rotation
        self.rng = rng

    def measure(self, q):
        x = super().measure(q)
        return with_noise(x, self.rng, self.noise_std_position, self.noise_std_rotation)


def finite_difference_jacobian(robot: fp.Robot, q: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    cols = [(robot.pose12(q + h * e) - robot.pose12(q - h * e)) / (2 * h) for e in np.eye(robot.nq)]
    return np.array(cols).T


def chain_urdf(
    joints: list[tuple[str, np.ndarray, np.ndarray]],
    *,
    tool: np.ndarray | None = None,
    mimic: dict[int, int] | None = None,
    name: str = "test_chain",
) -> str:
    """URDF text of a serial chain: joints are (type, origin xyz, axis)."""
    links = [yourdfpy.Link(name="base")]
    ujoints = []
    parent = "base"
    for i, (jtype, xyz, axis) in enumerate(joints):
        child = f"l{i + 1}"
        links.append(yourdfpy.Link(name=child))
        limit = None
        if jtype in ("revolute", "prismatic"):
            limit = yourdfpy.Limit(effort=1.0, velocity=1.0, lower=-2.0, upper=2.0)
        m = None
        if mimic and i in mimic:
            m = yourdfpy.Mimic(joint=f"j{mimic[i] + 1}", multiplier=1.0, offset=0.0)
        ujoints.append(
            yourdfpy.Joint(
                name=f"j{i + 1}",
                type=jtype,
                parent=parent,
                child=child,
                origin=pin.SE3(np.eye(3), np.asarray(xyz, float)).homogeneous,
                axis=np.asarray(axis, float) / np.linalg.norm(axis),
                limit=limit,
                mimic=m,
            )
        )
        parent = child
    if tool is not None:
        links.append(yourdfpy.Link(name="tool"))
        ujoints.append(
            yourdfpy.Joint(
                name="tool_joint",
                type="fixed",
                parent=parent,
                child="tool",
                origin=pin.SE3(np.eye(3), np.asarray(tool, float)).homogeneous,
            )
        )
    urdf = yourdfpy.URDF(
        robot=yourdfpy.Robot(name=name, links=links, joints=ujoints),
        build_scene_graph=False,
        load_meshes=False,
    )
    tree = urdf.write_xml()
    # yourdfpy (0.0.60) does not write <mimic>; add it to the tree it produced.
    for joint in ujoints:
        if joint.mimic is not None:
            element = tree.getroot().find(f"joint[@name='{joint.name}']")
            etree.SubElement(element, "mimic", joint=joint.mimic.joint, multiplier="1", offset="0")
    buf = io.BytesIO()
    tree.write(buf, pretty_print=True)
    return buf.getvalue().decode()


def effort_only_limits(xml: str) -> str:
    """``xml`` with every ``<limit>``'s lower and upper removed: what a hand-written URDF with
    effort-only limits has (Pinocchio reads the range as [0, 0])."""
    root = etree.fromstring(xml.encode())
    for limit in root.iter("limit"):
        limit.attrib.pop("lower", None)
        limit.attrib.pop("upper", None)
    return etree.tostring(root, encoding="unicode")


#: The smallest mesh file a mesh loader reads: one triangle (ASCII STL) [m].
TRIANGLE_STL = """solid box
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 0.05 0 0
vertex 0 0.05 0
endloop
endfacet
endsolid box
"""


def arm_with_meshes(folder: Path) -> Path:
    """A 2-joint arm file in ``folder`` whose links name meshes three ways: relative
    (``meshes/box.stl``), by ``package://pkg/...`` (``folder/pkg``) and missing."""
    for sub in ("meshes", "pkg/meshes"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
        (folder / sub / "box.stl").write_text(TRIANGLE_STL)
    xml = chain_urdf([("revolute", [0, 0, 0.3], [0, 0, 1]), ("revolute", [0, 0, 0.3], [0, 1, 0])],
                     tool=[0.2, 0, 0])  # fmt: skip
    root = etree.fromstring(xml.encode())
    names = {"base": "meshes/box.stl", "l1": "package://pkg/meshes/box.stl", "l2": "gone.stl"}
    for link, name in names.items():
        geometry = etree.SubElement(etree.SubElement(root.find(f"link[@name='{link}']"), "visual"),
                                    "geometry")  # fmt: skip
        etree.SubElement(geometry, "mesh", filename=name)
    path = folder / "arm.urdf"
    path.write_bytes(etree.tostring(root))
    return path


def mesh_names(xml: str) -> dict[str, str]:
    """Link name -> the mesh file name of its visual."""
    root = etree.fromstring(xml.encode())
    return {link.get("name"): mesh.get("filename")
            for link in root.iter("link") for mesh in link.iter("mesh")}  # fmt: skip


def run_cli(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_bad_input(argv, capsys, *words):
    code, _, err = run_cli(argv, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for word in words:
        assert word in lines[0], lines[0]


def fpik_script() -> str:
    script = Path(sys.executable).parent / "fpik"
    if script.exists():
        return str(script)
    found = shutil.which("fpik")
    if found is None:
        pytest.skip("the fpik console script is not installed")
    return found


@functools.cache
def cached_nominal() -> fp.Robot:
    """The paper's nominal arm, built once per process (for module-level case tables)."""
    return fp.paper_arm("nominal")


@functools.cache
def cached_exact() -> fp.Robot:
    """The paper's exact arm, built once per process."""
    return fp.paper_arm("exact")


@functools.cache
def cached_chain() -> fp.Robot:
    """The small chain of the bad-input corpus (bad_inputs/chain.urdf), built once."""
    return fp.Robot.from_urdf(Path(__file__).resolve().parent / "bad_inputs" / "chain.urdf")


def rounding_sensitivity(run, reference, q):
    """How far ``run(q)`` moves from ``reference`` when q moves by NUDGE (relative), worst of
    three seeded nudges: the reference's own rounding noise, which a twin may be held to."""
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(3):
        nudged = run(q + NUDGE * np.maximum(1.0, np.abs(q)) * rng.standard_normal(q.size))
        if nudged.shape == reference.shape:
            worst = max(worst, float(np.abs(nudged - reference).max()))
    return worst


def quiet_calibrate(*args, **kwargs) -> fp.CalibrationResult:
    """``fp.calibrate`` without its CalibrationWarnings (tests that judge the result)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        return fp.calibrate(*args, **kwargs)


def noisy_twin_samples(
    name: str, samples: int, sigma: float
) -> tuple[fp.Robot, fp.Robot, np.ndarray, np.ndarray]:
    """A catalog arm, its perturbed twin and the twin's noisy readings at excitation poses.

    Seeds: the twin 0, the poses 1, the noise 2. Returns (nominal, exact, q, measured pose12).
    """
    from fpik_pin.calibration import excitation_poses
    from fpik_pin.perturb import perturbed_twin

    nominal = fp.load_robot(name)
    exact, _ = perturbed_twin(nominal, np.random.default_rng(0))
    q = excitation_poses(nominal, samples, rng=np.random.default_rng(1))
    plant = fp.ModelPlant(exact, sigma, sigma, rng=np.random.default_rng(2))
    return nominal, exact, q, np.array([plant.measure(qk) for qk in q])
