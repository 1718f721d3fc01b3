"""Impedance control of a free-floating space robot grasping a tumbling target.

The public Python API, ROS-free (the nodes are in :mod:`space_robot_impedance.ros`, the
command-line tools in :mod:`space_robot_impedance.tools`). Layers, each importing only the
ones before it: ``core`` (numpy + Pinocchio), ``session`` (each node's per-period rules),
``params`` (parameter tables and scenario files), ``study`` (in-process closed loop,
stability report, bag analysis, figures), ``ros`` (the nodes and the process runner),
``tools``. The names below load on first use, so that a module that needs no physics (the
bag recorder) does not load Pinocchio and numba by importing the package.

The paper (Abiko, Lampariello, Hirzinger, IROS 2006) and where each of its equations
lives: docs/design.md.
"""

from __future__ import annotations

import importlib
from typing import Any

#: each public name and the module that defines it
_WHERE = {
    "ControlStep": ".core.control",
    "ControllerSettings": ".core.control",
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
    "ClosedLoopResult": ".study.loop.closed_loop",
    "Scenario": ".study.loop.closed_loop",
    "run_closed_loop": ".study.loop.closed_loop",
    "StabilityReport": ".study.loop.stability",
    "stability_report": ".study.loop.stability",
}
__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_WHERE[name], __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
