"""The impedance controller's parameter rows and the objects they build (ROS-free)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

from ..core.control import TASK_FRAMES, ControllerSettings, ImpedanceController, ImpedanceGains
from ..core.estimation import GraspedInertiaEstimator
from ..core.grasp import GraspConditions
from ..core.model import FreeFloatingRobot, TargetParams
from ..core.planner import StabilizationPlan, feasible_plan
from ..core.wrist import WrenchPredictor
from .common import (
    COMMON_PARAMETERS,
    grasp_from_params,
    robot_from_params,
    target_from_params,
    target_parameters,
    urdf_file,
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
            "wrist_sensor.bandwidth",
            0.0,
            "the wrist sensor's own low-pass cut-off as the controller knows it (datasheet) "
            "[Hz]; 0 = none",
            (finite, non_negative),
        ),
        ParamSpec(
            "wrist_sensor.delay_periods",
            0,
            "the wrist sensor's transport delay as the controller knows it [control periods]",
            (non_negative,),
            high=10000,
        ),
        ParamSpec(
            "wrench_correction_bandwidth",
            1e9,
            "wrench prediction: low-pass [Hz] of the reading's correction of the estimated "
            "body's wrench; 0 = none (the sensor tares and feeds the estimate only), 1e9 = the "
            "reading at full rate",
            (finite, non_negative),
            limit=1e12,
        ),
        ParamSpec(
            "estimator.prior_std",
            1.0,
            "standard deviation of estimated_target as the prior of the identification, in "
            "log-Cholesky parameters (1: mass within a factor e^2 at 1 sigma, centre of mass "
            "within 1 m); the data outweigh it as their covariance says",
            (finite, positive),
        ),
        ParamSpec(
            "estimator.window",
            0.5,
            "the identification's windows: samples are averaged over this long, and the "
            "estimate updates at the end of each [s]",
            (finite, positive),
        ),
        ParamSpec(
            "estimator.min_windows",
            6,
            "windows before the identified body enters the estimate",
            low=4,
            high=10000,
        ),
        ParamSpec(
            "estimator.momentum_std",
            [0.01, 0.01],
            "starting noise of a window's mean momentum beyond the velocities' own [N s, "
            "N m s]; the residuals then show it",
            (length(2), finite, _positive_each),
        ),
        ParamSpec(
            "estimator.impulse_std",
            [0.01, 0.01],
            "starting noise of a window pair's wrist impulse beyond the velocities' [N s, "
            "N m s]; the residuals then show it",
            (length(2), finite, _positive_each),
        ),
        ParamSpec(
            "estimator.wrist_impulse",
            True,
            "identify from the wrist impulse as well as from momentum conservation (false: "
            "the encoders and the base's navigation only)",
        ),
        ParamSpec(
            "estimator.frozen",
            False,
            "the estimate stays estimated_target, never updated (a control for studies)",
        ),
        ParamSpec(
            "estimator.solve",
            "auto",
            "where each window's fit runs: 'inline' in the control step that closes the window "
            "(lock-step: the same run every time; that step takes tens of ms), 'background' in "
            "a worker thread, the new estimate taken by the first step after it ends (a "
            "real-time loop never waits for it); 'auto': background with sync 'latest', inline "
            "with 'exact'",
            (one_of("auto", "inline", "background"),),
        ),
        ParamSpec(
            "planner.duration",
            20.0,
            "time over which the ee twist in the task frame decays to zero [s]; 0 = auto: the "
            "shortest feasible one. A plan whose nominal prediction violates a joint limit or "
            "the singular-value margin is refused",
            (finite, non_negative),
        ),
        ParamSpec(
            "planner.effort_fraction",
            0.5,
            "the plan is refused where its nominal torques exceed this fraction of the URDF "
            "effort limits (the rest is for the target the estimate gets wrong)",
            (finite, positive),
        ),
        ParamSpec(
            "planner.on_infeasible",
            "refuse",
            "'refuse' (the node exits 2, the scenario raises) or 'warn' (log it and run)",
            (one_of("refuse", "warn"),),
        ),
        ParamSpec(
            "planner.sigma_margin",
            0.02,
            "the plan is refused where the relative Jacobian's sigma_min/sigma_max falls below "
            "this",
            (finite, non_negative),
        ),
        ParamSpec(
            "nominal_horizon",
            60.0,
            "span of the planner's prediction published on /impedance/nominal_wrench and "
            "/impedance/base_pose_nominal, from the contact [s]; its last sample is held "
            "after (run_scenarios and the launch file set the run's length); computed "
            "before the first answer, at a cost that grows with it",
            (finite, positive),
            high=3600.0,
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
            high=1000,
        ),
        ParamSpec(
            "state_timeout",
            0.1,
            "inputs older than this in sim time, relative to the newest "
            "joint state, are stale [s]",
            (finite, positive),
        ),
        ParamSpec(
            "max_stamp_jump",
            10.0,
            "sync 'exact': an input stamped more than this after the last state answered is "
            "no state of this run and is dropped (a stray publisher); after input_timeout "
            "with nothing else the controller follows it (a plant that ran on) [s, sim time]",
            (finite, positive),
            high=1e6,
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
        ParamSpec(
            "sync",
            "exact",
            "'exact': answer each state once its joint state, odometry and wrench of one stamp "
            "are in (lock-step); 'latest': a timer every control_period on the node's clock "
            "uses the newest of each, each within its max_age (separate sources: "
            "ros2_control, Gazebo, hardware)",
            (one_of("exact", "latest"),),
        ),
        *(
            ParamSpec(
                f"max_age.{kind}",
                default,
                f"sync 'latest': the newest {what} may be at most this old on the node's clock "
                "when a command is computed, else no command is sent [s]",
                (finite, positive),
            )
            for kind, what, default in (
                ("joints", "joint state", 0.005),
                ("base", "base odometry", 0.05),
                ("wrench", "wrist wrench", 0.01),
            )
        ),
    )
)


class PlanRefused(ParameterError):
    """The planner refused the plan: its nominal prediction violates a limit or a margin."""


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
            control_period=values["control_period"],
        )
    except ValueError as error:  # the rows' rules catch these first; kept for direct callers
        raise ParameterError(str(error)) from None


def _plan_key(values: dict[str, Any]) -> str:
    """The planner's inputs: every parameter (a superset), and the URDF file's identity."""
    urdf = urdf_file(values)
    stat = os.stat(urdf)
    return json.dumps([values, urdf, stat.st_size, stat.st_mtime_ns], sort_keys=True)


class PlanCache:
    """Plans already checked, by everything they depend on (:func:`_plan_key`), for whoever
    builds many scenarios in one process (a sweep's worker, a test session): scenarios
    that differ only in the plant share one plan, and a refusal is remembered too."""

    def __init__(self) -> None:
        self._plans: dict[str, tuple[StabilizationPlan, list[str]] | PlanRefused] = {}

    def __len__(self) -> int:
        return len(self._plans)

    def get(self, key: str, compute) -> tuple[StabilizationPlan, list[str]]:
        """The plan of ``key``, computed by ``compute()`` the first time; raises the same
        :class:`PlanRefused` each time for a plan the planner refused."""
        if key not in self._plans:
            try:
                self._plans[key] = compute()
            except PlanRefused as error:
                self._plans[key] = error
        found = self._plans[key]
        if isinstance(found, PlanRefused):
            raise PlanRefused(str(found))
        return found


@dataclass
class ControllerConfig:
    """Everything the controller node builds from its parameters."""

    values: dict[str, Any]
    robot: FreeFloatingRobot
    settings: ControllerSettings
    estimated_target: TargetParams
    grasp: GraspConditions
    plan_violations: list[str] = field(default_factory=list)

    @classmethod
    def from_params(cls, values: dict[str, Any]) -> ControllerConfig:
        return cls(
            values=values,
            robot=robot_from_params(values),
            settings=settings_from_params(values),
            estimated_target=target_from_params(values, "estimated_target"),
            grasp=grasp_from_params(values),
        )

    def make_controller(self, background: bool | None = None) -> ImpedanceController:
        """The controller of these parameters; ``background`` (None: ``estimator.solve``'s
        choice) puts the estimator's fits in a worker thread."""
        v = self.values
        if background is None:
            background = v["estimator.solve"] == "background" or (
                v["estimator.solve"] == "auto" and v["sync"] == "latest"
            )
        bandwidth, delay = v["wrist_sensor.bandwidth"], v["wrist_sensor.delay_periods"]
        estimator = GraspedInertiaEstimator(
            self.estimated_target.inertia_in_ee(),
            prior_std=v["estimator.prior_std"],
            window=v["estimator.window"],
            momentum_std=tuple(v["estimator.momentum_std"]),
            impulse_std=tuple(v["estimator.impulse_std"]),
            wrist_impulse=v["estimator.wrist_impulse"],
            min_windows=v["estimator.min_windows"],
            frozen=v["estimator.frozen"],
            background=background,
        )
        predictor = WrenchPredictor(bandwidth, delay, v["wrench_correction_bandwidth"])
        return ImpedanceController(self.robot, self.settings, estimator, predictor)

    def make_plan(self, plans: PlanCache | None = None) -> StabilizationPlan:
        """The stabilization plan, checked on its nominal prediction (estimated target);
        what it violates is kept in ``plan_violations``.

        Parameters
        ----------
        plans : PlanCache, optional
            Plans already checked in this process; None plans afresh.

        Raises
        ------
        PlanRefused
            Naming what an infeasible plan violates and when, unless
            ``planner.on_infeasible`` is 'warn'.
        """
        v = self.values

        def compute() -> tuple[StabilizationPlan, list[str]]:
            try:
                return feasible_plan(
                    self.robot,
                    self.estimated_target,
                    self.grasp,
                    v["planner.duration"],
                    self.settings.task_frame,
                    v["planner.sigma_margin"],
                    self.settings.nullspace_damping,
                    v["planner.effort_fraction"],
                )
            except ValueError as error:
                raise PlanRefused(str(error)) from None

        plan, violations = compute() if plans is None else plans.get(_plan_key(v), compute)
        self.plan_violations = list(violations)
        if self.plan_violations and v["planner.on_infeasible"] == "refuse":
            raise PlanRefused(
                "infeasible plan: "
                + "; ".join(self.plan_violations)
                + " (planner.duration: 0.0 picks the shortest feasible one; "
                "planner.on_infeasible: warn runs it anyway)"
            )
        return plan
