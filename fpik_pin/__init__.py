"""fpik_pin: adaptive, matrix-inversion-free inverse kinematics for redundant arms.

The public API: models (:class:`Robot`, :func:`load_robot`, :func:`paper_arm`), the sensor
boundary (:class:`Plant`, :class:`ModelPlant`, :class:`GravityCompliancePlant`), the solvers,
the tracking driver (:func:`track`, :func:`solve`, :class:`TrackResult`), calibration
(:func:`calibrate`, :func:`excitation_poses`, :class:`CalibrationResult`) and the error
hierarchy (:class:`FpikError`).
"""

from fpik_pin.batch import track_batch
from fpik_pin.calibration import (
    CalibrationResult,
    calibrate,
    calibrate_results,
    excitation_poses,
)
from fpik_pin.catalog import load_robot
from fpik_pin.compliance import GravityCompliancePlant
from fpik_pin.exceptions import (
    BatchError,
    ConfigurationError,
    FpikError,
    FrameNotFoundError,
    MeasurementError,
    OutputError,
    ParameterError,
    PoseError,
    ResultFileError,
    RobotNotFoundError,
    TrackingError,
    TrajectoryError,
    UnsupportedJointError,
    URDFError,
)
from fpik_pin.paper_arms import paper_arm
from fpik_pin.plant import ModelPlant, Plant
from fpik_pin.robot import Robot
from fpik_pin.rotations import PlaneRotation, abstract_rotation, plane_rotation
from fpik_pin.solvers import (
    SOLVERS,
    BroydenSolver,
    DampedLeastSquaresSolver,
    FPISolver,
    JacobianTransposeSolver,
    KrylovFPISolver,
    OracleSolver,
    PseudoinverseSolver,
    SecantSolver,
    Solver,
    TruncatedSVDSolver,
    make_solver,
)
from fpik_pin.tracking import (
    PAPER_SCHEDULE,
    PointIK,
    Schedule,
    SolveResult,
    StepRejectedError,
    Tracker,
    TrackResult,
    solve,
    solve_with_restarts,
    track,
    track_open_loop,
)

__version__ = "0.1.0"

__all__ = [
    "PAPER_SCHEDULE",
    "SOLVERS",
    "BatchError",
    "BroydenSolver",
    "CalibrationResult",
    "ConfigurationError",
    "DampedLeastSquaresSolver",
    "FPISolver",
    "FpikError",
    "FrameNotFoundError",
    "GravityCompliancePlant",
    "JacobianTransposeSolver",
    "KrylovFPISolver",
    "MeasurementError",
    "ModelPlant",
    "OracleSolver",
    "OutputError",
    "ParameterError",
    "PlaneRotation",
    "Plant",
    "PointIK",
    "PoseError",
    "PseudoinverseSolver",
    "ResultFileError",
    "Robot",
    "RobotNotFoundError",
    "Schedule",
    "SecantSolver",
    "SolveResult",
    "Solver",
    "StepRejectedError",
    "TrackResult",
    "Tracker",
    "TrackingError",
    "TrajectoryError",
    "TruncatedSVDSolver",
    "URDFError",
    "UnsupportedJointError",
    "__version__",
    "abstract_rotation",
    "calibrate",
    "calibrate_results",
    "excitation_poses",
    "load_robot",
    "make_solver",
    "paper_arm",
    "plane_rotation",
    "solve",
    "solve_with_restarts",
    "track",
    "track_batch",
    "track_open_loop",
]
