"""Impedance control of a free-floating space robot grasping a tumbling target.

The public Python API, ROS-free (the nodes are in :mod:`space_robot_impedance.ros`, the
command-line tools in :mod:`space_robot_impedance.tools`). Layers, each importing only the
ones before it: ``core`` (numpy + Pinocchio), ``params`` (parameter tables and scenario
files), ``study`` (in-process closed loop, stability report, bag analysis, figures),
``ros`` (the nodes), ``tools``.

The paper (Abiko, Lampariello, Hirzinger, IROS 2006) and where each of its equations
lives: docs/design.md.
"""

from .core.control import (
    ControllerSettings,
    ControlStep,
    ImpedanceController,
    ImpedanceGains,
    ImpedanceLaw,
    TaskReference,
    impedance_law,
)
from .core.dynamics import ForwardChain, InvertedChain, forward_chain, inverted_chain
from .core.estimation import GraspedInertiaEstimator
from .core.frames import rotate6
from .core.grasp import GraspConditions, contact_state
from .core.kinematics import RelativeKinematics, relative_kinematics
from .core.model import (
    Compound,
    FreeFloatingRobot,
    RobotModelError,
    RobotState,
    SerialChain,
    TargetParams,
)
from .core.planner import (
    NominalPrediction,
    NominalPredictor,
    StabilizationPlan,
    plan_stabilization,
    predict_nominal,
)
from .core.plant import FreeFloatingPlant, JointLimits, PlantDiverged
from .core.sensor import SensorModel
from .params.scenarios import scenario_files
from .params.schema import ParameterError, load_parameter_files
from .study.closed_loop import ClosedLoopResult, Scenario, run_closed_loop
from .study.stability import StabilityReport, stability_report

__all__ = [
    "ClosedLoopResult",
    "Compound",
    "ControlStep",
    "ControllerSettings",
    "ForwardChain",
    "FreeFloatingPlant",
    "FreeFloatingRobot",
    "GraspConditions",
    "GraspedInertiaEstimator",
    "ImpedanceController",
    "ImpedanceGains",
    "ImpedanceLaw",
    "InvertedChain",
    "JointLimits",
    "NominalPrediction",
    "NominalPredictor",
    "ParameterError",
    "PlantDiverged",
    "RelativeKinematics",
    "RobotModelError",
    "RobotState",
    "Scenario",
    "SensorModel",
    "SerialChain",
    "StabilityReport",
    "StabilizationPlan",
    "TargetParams",
    "TaskReference",
    "contact_state",
    "forward_chain",
    "impedance_law",
    "inverted_chain",
    "load_parameter_files",
    "plan_stabilization",
    "predict_nominal",
    "relative_kinematics",
    "rotate6",
    "run_closed_loop",
    "scenario_files",
    "stability_report",
]
