"""The impedance controller's parameter rows and the objects they build (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..core.control import TASK_FRAMES, ControllerSettings, ImpedanceController, ImpedanceGains
from ..core.estimation import GraspedInertiaEstimator
from ..core.grasp import GraspConditions
from ..core.model import FreeFloatingRobot, TargetParams
from ..core.planner import StabilizationPlan, plan_stabilization
from .common import (
    COMMON_PARAMETERS,
    grasp_from_params,
    robot_from_params,
    target_from_params,
    target_parameters,
)
from .schema import ParameterError, ParamSpec, each, finite, length, non_negative, one_of, positive

_positive_each = each(lambda x: x > 0, "must be > 0")
_non_negative_each = each(lambda x: x >= 0, "must be >= 0")


def _gain(name: str, default: list[float], what: str, rule) -> ParamSpec:
    return ParamSpec(
        f"gains.{name}",
        default,
        f"{what} (x, y, z, roll, pitch, yaw); live",
        (length(6), finite, rule),
        live=True,
    )


CONTROLLER_PARAMETERS = (
    COMMON_PARAMETERS
    + target_parameters(
        "estimated_target",
        "estimated target (planner only, never the control law): Table II",
        50.0,
        [10.0, 10.0, 10.0],
    )
    + (
        _gain(
            "Lambda_d",
            [100.0, 100.0, 100.0, 300.0, 300.0, 300.0],
            "desired inertia [kg, kg m^2]",
            _positive_each,
        ),
        _gain("D_d", [300.0] * 6, "desired damping [N s/m, N m s/rad]", _non_negative_each),
        _gain(
            "K_d",
            [100.0, 100.0, 100.0, 500.0, 500.0, 500.0],
            "desired stiffness [N/m, N m/rad]",
            _positive_each,
        ),
        ParamSpec(
            "force_feedback",
            True,
            "true = eqs (21)-(23) with the wrist wrench, false = (16)-(18); live",
            live=True,
        ),
        ParamSpec(
            "task_frame",
            "base",
            "'base' (ee relative to the base, base axes) or 'inertial' (the "
            "paper literally: ee in world)",
            (one_of(*TASK_FRAMES),),
        ),
        ParamSpec(
            "nullspace_damping",
            0.0,
            "joint self-motion damping k [1/s]; 0 = the paper; live",
            (finite, non_negative),
            live=True,
        ),
        ParamSpec(
            "wrench_prediction",
            False,
            "causal-sensor remedy: predict the wrench under the new "
            "torque from an online inertia estimate (false = the paper); live",
            live=True,
        ),
        ParamSpec(
            "force_feedback_gain",
            1.0,
            "beta scaling the used wrench, (0, 1]; 1 = the paper; live",
            (finite,),
            live=True,
            low=1e-9,
            high=1.0,
        ),
        ParamSpec(
            "singularity_threshold",
            1e-3,
            "sigma_min/sigma_max of the inverted matrix (J or H_em) "
            "below which the pseudo-inverse is damped",
            (finite, non_negative),
            low=0.0,
            high=0.5,
        ),
        ParamSpec(
            "estimator.prior_weight",
            1e-4,
            "weight of estimated_target as the prior of the online "
            "inertia estimate (units of the regressor squared)",
            (finite, non_negative),
        ),
        ParamSpec(
            "planner.duration",
            20.0,
            "time over which the ee twist in the task frame decays to zero [s]",
            (finite, positive),
        ),
        ParamSpec(
            "telemetry_period",
            0.01,
            "period of the /impedance/* telemetry in sim time [s]; 0 = with every command",
            (finite, non_negative),
        ),
        ParamSpec(
            "wait_for_subscribers",
            0,
            "answer the first state only once each telemetry topic "
            "has this many matched subscriptions (1 with a recorder) and the command topic one",
            (non_negative,),
        ),
        ParamSpec(
            "state_timeout",
            0.1,
            "inputs older than this in sim time, relative to the newest "
            "joint state, are stale [s]",
            (finite, positive),
        ),
        ParamSpec(
            "wrench_limit",
            10000.0,
            "a wrist reading with a force or torque component beyond this is dropped as no "
            "sensor reading [N, N m]",
            (finite, positive),
        ),
        ParamSpec(
            "input_timeout",
            2.0,
            "warn when no joint state has come for this long, wall clock [s]",
            (finite, positive),
        ),
    )
)


def settings_from_params(values: dict[str, Any]) -> ControllerSettings:
    """ControllerSettings from the live-settable rows (and the fixed ones)."""
    try:
        gains = ImpedanceGains(values["gains.Lambda_d"], values["gains.D_d"], values["gains.K_d"])
        return ControllerSettings(
            gains=gains,
            force_feedback=values["force_feedback"],
            task_frame=values["task_frame"],
            nullspace_damping=values["nullspace_damping"],
            wrench_prediction=values["wrench_prediction"],
            force_feedback_gain=values["force_feedback_gain"],
            singularity_threshold=values["singularity_threshold"],
        )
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
    def from_params(cls, values: dict[str, Any]) -> ControllerConfig:
        return cls(
            values=values,
            robot=robot_from_params(values),
            settings=settings_from_params(values),
            estimated_target=target_from_params(values, "estimated_target"),
            grasp=grasp_from_params(values),
        )

    def make_controller(self) -> ImpedanceController:
        estimator = GraspedInertiaEstimator(
            self.estimated_target.inertia_in_ee(), self.values["estimator.prior_weight"]
        )
        return ImpedanceController(self.robot, self.settings, estimator)

    def make_plan(self) -> StabilizationPlan:
        return plan_stabilization(
            self.robot,
            self.estimated_target,
            self.grasp,
            self.values["planner.duration"],
            self.settings.task_frame,
        )
