"""Impedance control of a free-floating space robot grasping a tumbling target.

The public Python API, ROS-free (the nodes are in :mod:`space_robot_impedance.ros`, the
command-line tools in :mod:`space_robot_impedance.tools`). Layers, each importing only the
ones before it: ``core`` (numpy + Pinocchio), ``params`` (parameter tables and scenario
files), ``study`` (in-process closed loop, stability report, bag analysis, figures),
``ros`` (the nodes), ``tools``.

The paper (Abiko, Lampariello, Hirzinger, IROS 2006) and where each of its equations
lives: docs/design.md.
"""

import importlib

# name -> the module that defines it: imported on first use (PEP 562), so that a node
# or tool importing one submodule (the recorder: no dynamics at all) does not pay for
# the whole API (the core's import is ~0.4 s, numba's and Pinocchio's)
_API = {
    "ControllerSettings": ".core.control",
    "ControlStep": ".core.control",
    "ImpedanceController": ".core.control",
    "ImpedanceGains": ".core.control",
    "ImpedanceLaw": ".core.control",
    "TaskReference": ".core.control",
    "impedance_law": ".core.control",
    "ForwardChain": ".core.dynamics",
    "InvertedChain": ".core.dynamics",
    "forward_chain": ".core.dynamics",
    "inverted_chain": ".core.dynamics",
    "GraspedInertiaEstimator": ".core.estimation",
    "rotate6": ".core.frames",
    "GraspConditions": ".core.grasp",
    "contact_state": ".core.grasp",
    "RelativeKinematics": ".core.kinematics",
    "relative_kinematics": ".core.kinematics",
    "Compound": ".core.model",
    "FreeFloatingRobot": ".core.model",
    "RobotModelError": ".core.model",
    "RobotState": ".core.model",
    "SerialChain": ".core.model",
    "TargetParams": ".core.model",
    "NominalPrediction": ".core.planner",
    "NominalPredictor": ".core.planner",
    "StabilizationPlan": ".core.planner",
    "plan_stabilization": ".core.planner",
    "predict_nominal": ".core.planner",
    "FreeFloatingPlant": ".core.plant",
    "JointLimits": ".core.plant",
    "PlantDiverged": ".core.plant",
    "SensorModel": ".core.sensor",
    "scenario_files": ".params.scenarios",
    "ParameterError": ".params.schema",
    "load_parameter_files": ".params.schema",
    "ClosedLoopResult": ".study.closed_loop",
    "Scenario": ".study.closed_loop",
    "run_closed_loop": ".study.closed_loop",
    "StabilityReport": ".study.stability",
    "stability_report": ".study.stability",
}

__all__ = sorted(_API)


def __getattr__(name: str):
    if name not in _API:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_API[name], __name__), name)
    globals()[name] = value  # once
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
