"""Scenario parameters: the rows both nodes share, the controller's rows, and the objects
they build. The same code reads ROS parameters (the node) and parameter files (the
in-process runner, the stability report, the tests).

Parameter files put the shared rows under ``/**`` so that the simulator (actual grasp)
and the controller (expected grasp) read one set of numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .control import TASK_FRAMES, ControllerSettings, ImpedanceController, ImpedanceGains
from .estimation import GraspedInertiaEstimator
from .grasp import GraspConditions
from .model import FreeFloatingRobot, TargetParams
from .parameters import (ParameterError, ParamSpec, each, finite, length, non_negative,
                         nonzero_vector, one_of, positive)
from .planner import StabilizationPlan, plan_stabilization
from .resources import config_path, default_urdf

_positive_each = each(lambda x: x > 0, "must be > 0")
_non_negative_each = each(lambda x: x >= 0, "must be >= 0")

COMMON_PARAMETERS = (
    ParamSpec("urdf_path", "", "URDF of the chaser; '' = the package's config/chaser.urdf; a "
              "relative name is looked up in the package's config/"),
    ParamSpec("ee_frame", "ee", "end-effector frame of the URDF, also the wrist sensor frame"),
    ParamSpec("grasp.base_position", [0.0, 0.0, 0.0], "base origin at contact, world [m]",
              (length(3), finite)),
    ParamSpec("grasp.base_orientation", [0.0, 0.0, 0.0, 1.0], "base quaternion (x, y, z, w) at contact",
              (length(4), finite, nonzero_vector)),
    ParamSpec("grasp.joint_positions", [0.2, 0.5, 0.3, 1.5, -0.3, -0.5, 0.1],
              "joint angles at contact [rad], URDF order", (finite,)),
    ParamSpec("grasp.tumble_rate", 0.05, "target angular speed at contact that the planner expects "
              "[rad/s]", (finite,)),
    ParamSpec("grasp.tumble_axis", [0.0, 1.0, 0.0], "tumble axis, world", (length(3), finite, nonzero_vector)),
)


def target_parameters(prefix: str, what: str, mass: float, inertia: list[float]) -> tuple[ParamSpec, ...]:
    """Rows of a grasped body: ``<prefix>.mass``, ``.inertia``, ``.grasp_offset``, ``.grasp_orientation``."""
    return (
        ParamSpec(f"{prefix}.mass", mass, f"{what} mass [kg]", (finite, positive)),
        ParamSpec(f"{prefix}.inertia", inertia, f"{what} principal inertia [kg m^2]",
                  (length(3), finite, _positive_each)),
        ParamSpec(f"{prefix}.grasp_offset", [0.0, 0.0, 0.5], f"{what} centre of mass in the ee frame [m]",
                  (length(3), finite)),
        ParamSpec(f"{prefix}.grasp_orientation", [0.0, 0.0, 0.0, 1.0], f"{what} principal axes in the "
                  "ee frame, quaternion (x, y, z, w)", (length(4), finite, nonzero_vector)),
    )


def _gain(name: str, default: list[float], what: str, rule) -> ParamSpec:
    return ParamSpec(f"gains.{name}", default, f"{what} (x, y, z, roll, pitch, yaw); live",
                     (length(6), finite, rule), live=True)


CONTROLLER_PARAMETERS = COMMON_PARAMETERS + target_parameters(
    "estimated_target", "estimated target (planner only, never the control law): Table II",
    50.0, [10.0, 10.0, 10.0]) + (
    _gain("Lambda_d", [100.0, 100.0, 100.0, 300.0, 300.0, 300.0], "desired inertia [kg, kg m^2]", _positive_each),
    _gain("D_d", [300.0] * 6, "desired damping [N s/m, N m s/rad]", _non_negative_each),
    _gain("K_d", [100.0, 100.0, 100.0, 500.0, 500.0, 500.0], "desired stiffness [N/m, N m/rad]", _positive_each),
    ParamSpec("force_feedback", True, "true = eqs (21)-(23) with the wrist wrench, false = (16)-(18); live",
              live=True),
    ParamSpec("task_frame", "base", "'base' (ee relative to the base, base axes) or 'inertial' (the "
              "paper literally: ee in world)", (one_of(*TASK_FRAMES),)),
    ParamSpec("nullspace_damping", 0.0, "joint self-motion damping k [1/s]; 0 = the paper; live",
              (finite, non_negative), live=True),
    ParamSpec("wrench_prediction", False, "causal-sensor remedy: predict the wrench under the new "
              "torque from an online inertia estimate (false = the paper); live", live=True),
    ParamSpec("force_feedback_gain", 1.0, "beta scaling the used wrench, (0, 1]; 1 = the paper; live",
              (finite,), live=True, low=1e-9, high=1.0),
    ParamSpec("singularity_threshold", 1e-3, "sigma_min/sigma_max of the inverted matrix (J or H_em) "
              "below which the pseudo-inverse is damped", (finite, non_negative), low=0.0, high=0.5),
    ParamSpec("estimator.prior_weight", 1e-4, "weight of estimated_target as the prior of the online "
              "inertia estimate (units of the regressor squared)", (finite, non_negative)),
    ParamSpec("planner.duration", 20.0, "time over which the ee twist in the task frame decays to "
              "zero [s]", (finite, positive)),
    ParamSpec("telemetry_period", 0.01, "period of the /impedance/* telemetry in sim time [s]; "
              "0 = with every command", (finite, non_negative)),
    ParamSpec("wait_for_subscribers", 0, "answer the first state only once each telemetry topic "
              "has this many matched subscriptions (1 with a recorder) and the command topic one",
              (non_negative,)),
    ParamSpec("state_timeout", 0.1, "inputs older than this in sim time, relative to the newest "
              "joint state, are stale [s]", (finite, positive)),
)


def robot_from_params(values: dict[str, Any]) -> FreeFloatingRobot:
    path = config_path(values["urdf_path"]) if values["urdf_path"] else default_urdf()
    try:
        robot = FreeFloatingRobot.from_urdf(path, ee_frame=values["ee_frame"])
    except (FileNotFoundError, ValueError) as error:
        raise ParameterError(f"parameters 'urdf_path' = {values['urdf_path']!r}, 'ee_frame' = "
                             f"{values['ee_frame']!r}: {error}") from None
    if len(values["grasp.joint_positions"]) != robot.n_joints:
        raise ParameterError(f"parameter 'grasp.joint_positions' = {values['grasp.joint_positions']!r}: "
                             f"must have {robot.n_joints} elements (the joints of {path})")
    return robot


def grasp_from_params(values: dict[str, Any], rate_error: float = 0.0) -> GraspConditions:
    return GraspConditions(tuple(values["grasp.base_position"]), tuple(values["grasp.base_orientation"]),
                           tuple(values["grasp.joint_positions"]), values["grasp.tumble_rate"],
                           tuple(values["grasp.tumble_axis"]), rate_error)


def target_from_params(values: dict[str, Any], prefix: str) -> TargetParams:
    try:
        return TargetParams(values[f"{prefix}.mass"], tuple(values[f"{prefix}.inertia"]),
                            tuple(values[f"{prefix}.grasp_offset"]), tuple(values[f"{prefix}.grasp_orientation"]))
    except ValueError as error:
        raise ParameterError(f"parameters '{prefix}.*': {error}") from None


def settings_from_params(values: dict[str, Any]) -> ControllerSettings:
    """ControllerSettings from the live-settable rows (and the fixed ones)."""
    try:
        gains = ImpedanceGains(values["gains.Lambda_d"], values["gains.D_d"], values["gains.K_d"])
        return ControllerSettings(
            gains=gains, force_feedback=values["force_feedback"], task_frame=values["task_frame"],
            nullspace_damping=values["nullspace_damping"], wrench_prediction=values["wrench_prediction"],
            force_feedback_gain=values["force_feedback_gain"],
            singularity_threshold=values["singularity_threshold"])
    except ValueError as error:  # the rows' rules catch these first; kept for direct callers
        raise ParameterError(str(error)) from None


@dataclass
class ControllerConfig:
    """Everything the controller node builds from its parameters."""

    values: dict[str, Any]
    robot: FreeFloatingRobot
    settings: ControllerSettings
    estimated_target: TargetParams
    grasp: GraspConditions

    @classmethod
    def from_params(cls, values: dict[str, Any]) -> "ControllerConfig":
        return cls(values=values, robot=robot_from_params(values), settings=settings_from_params(values),
                   estimated_target=target_from_params(values, "estimated_target"),
                   grasp=grasp_from_params(values))

    def make_controller(self) -> ImpedanceController:
        estimator = GraspedInertiaEstimator(self.estimated_target.inertia_in_ee(),
                                            self.values["estimator.prior_weight"])
        return ImpedanceController(self.robot, self.settings, estimator)

    def make_plan(self) -> StabilizationPlan:
        return plan_stabilization(self.robot, self.estimated_target, self.grasp,
                                  self.values["planner.duration"], self.settings.task_frame)


# --- the paper's scenarios as layered parameter files --------------------------------

FAMILIES = ("paper", "recommended")
CASES = {"case1": ("case1.yaml",), "case2": ("case2.yaml",), "impact": ("case1.yaml", "impact.yaml")}


def scenario_files(family: str, case: str) -> list[str]:
    """The parameter files of ``family`` x ``case`` in the order they are layered."""
    if family not in FAMILIES:
        raise ValueError(f"family = {family!r}: must be one of {list(FAMILIES)}")
    if case not in CASES:
        raise ValueError(f"case = {case!r}: must be one of {list(CASES)}")
    return [config_path(name) for name in ("common.yaml", f"{family}.yaml", *CASES[case])]


def parse_scenario(name: str) -> tuple[str, str]:
    """'recommended/case1' -> ('recommended', 'case1'), validated."""
    family, _, case = name.partition("/")
    scenario_files(family, case)
    return family, case
