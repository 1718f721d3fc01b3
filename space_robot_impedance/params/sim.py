"""The simulator's parameter rows and the objects they build (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.grasp import GraspConditions, contact_state
from ..core.model import FreeFloatingRobot, RobotState, TargetParams
from ..core.plant import FreeFloatingPlant
from ..core.sensor import SensorModel
from ..core.visual import CaptureShapes, description_with_target
from .common import (
    COMMON_PARAMETERS,
    grasp_from_params,
    robot_from_params,
    target_from_params,
    target_parameters,
    urdf_file,
)
from .schema import ParameterError, ParamSpec, finite, length, non_negative, one_of


def _sensor_row(field: str, unit: str, what: str) -> ParamSpec:
    return ParamSpec(f"sensor.{field}", 0.0, f"{what} [{unit}]; 0 = none", (finite, non_negative))


# the rows of core.sensor.SensorModel: one per error term (config/sensor_*.yaml are profiles)
SENSOR_PARAMETERS = (
    _sensor_row("force_noise_std", "N", "wrist force white noise, std per axis"),
    _sensor_row("torque_noise_std", "N m", "wrist torque white noise, std per axis"),
    ParamSpec(
        "sensor.wrench_bias",
        [0.0] * 6,
        "wrist wrench constant bias, sensor (ee) frame [N, N m]",
        (length(6), finite),
    ),
    _sensor_row("force_drift_std", "N/sqrt(s)", "random walk of the force bias"),
    _sensor_row("torque_drift_std", "N m/sqrt(s)", "random walk of the torque bias"),
    _sensor_row("bandwidth", "Hz", "first-order low-pass cut-off of the wrist sensor"),
    ParamSpec(
        "sensor.delay_periods",
        0,
        "transport delay of the wrist reading [control periods]",
        (non_negative,),
        high=10000,
    ),
    _sensor_row("force_resolution", "N", "quantization step of the force"),
    _sensor_row("torque_resolution", "N m", "quantization step of the torque"),
    _sensor_row("force_range", "N", "saturation of the force"),
    _sensor_row("torque_range", "N m", "saturation of the torque"),
    _sensor_row("joint_position_noise_std", "rad", "joint angle white noise"),
    _sensor_row("joint_velocity_noise_std", "rad/s", "joint rate white noise"),
    _sensor_row("joint_position_resolution", "rad", "joint angle quantization (encoder)"),
    _sensor_row("joint_velocity_resolution", "rad/s", "joint rate quantization"),
    _sensor_row("base_attitude_noise_std", "rad", "base attitude white noise, base axes"),
    _sensor_row("base_rate_noise_std", "rad/s", "base angular velocity white noise, base axes"),
    ParamSpec(
        "sensor.base_rate_bias",
        [0.0] * 3,
        "base angular velocity constant bias, base axes (a gyro's) [rad/s]",
        (length(3), finite),
    ),
    _sensor_row("base_position_noise_std", "m", "base position white noise, world axes"),
    _sensor_row("base_velocity_noise_std", "m/s", "base velocity white noise, world axes"),
    ParamSpec(
        "sensor.dead",
        False,
        "the wrist reads its bias only (its tare value): no load reaches the controller, a "
        "control for studies",
    ),
)

SIM_PARAMETERS = (
    COMMON_PARAMETERS
    + target_parameters("target", "true target (Table I)", 140.0, [18.0, 20.0, 22.0])
    + (
        ParamSpec(
            "mode",
            "lockstep",
            "'lockstep' (wait for each command) or 'free_running' (real-time "
            "pace, zero-order hold of the newest command)",
            (one_of("lockstep", "free_running"),),
        ),
        ParamSpec("physics_dt", 0.001, "RK4 integration step [s]", (finite,), low=1e-5, high=0.01),
        ParamSpec(
            "command_timeout",
            0.5,
            "lock-step: wall-clock wait for an answer before a warning (repeated with "
            "back-off; the sim keeps waiting while a controller is matched) or, with no "
            "controller matched, one zero-torque period [s]",
            (finite,),
            low=0.01,
            high=3600.0,
        ),
        ParamSpec(
            "max_command_age",
            0.01,
            "free-running: the oldest command (by the stamp it answers) still applied, in "
            "sim time [s]; older means zero torque",
            (finite,),
            low=0.0,
            high=10.0,
        ),
        ParamSpec(
            "wait_for_subscribers",
            1,
            "offer state 0 once /joint_states has this many matched "
            "subscriptions and every other state topic one fewer (2 with a recorder)",
            (non_negative,),
            high=1000,
        ),
        ParamSpec(
            "max_sim_time",
            0.0,
            "stop stepping at this simulation time [s]; 0 = never",
            (finite, non_negative),
        ),
        ParamSpec(
            "exit_at_end",
            False,
            "exit (status 0) once max_sim_time is reached and every reader has acknowledged "
            "the last state, 5 s at most: a launch file then shuts the other nodes down",
        ),
        ParamSpec(
            "ground_truth_period",
            0.01,
            "sim-time period of ~/ground_truth/joint_states (the plant's exact joint state, "
            "published only when the sensor model has errors) [s]; 0 = every step",
            (finite,),
            low=0.0,
            high=1.0,
        ),
        ParamSpec(
            "target_odom_period",
            0.01,
            "sim-time period of /target/odom (the target's pose and twist: ground truth, "
            "which no controller input needs) [s]; 0 = every step",
            (finite,),
            low=0.0,
            high=1.0,
        ),
        ParamSpec(
            "clock_period",
            0.0,
            "sim-time period of /clock [s]; 0 = every step, which a node whose timers run on "
            "simulation time needs (a 'latest' controller); lock-step runs need no more than "
            "the recorder's and the viewers' rate",
            (finite,),
            low=0.0,
            high=1.0,
        ),
        ParamSpec(
            "markers_rate",
            30.0,
            "sim-time rate of ~/markers (base, arm and target as shapes in the world frame, "
            "for RViz and Foxglove) [Hz]; 0 = none",
            (finite,),
            low=0.0,
            high=1000.0,
        ),
        ParamSpec(
            "grasp.tumble_rate_error",
            0.0,
            "actual minus expected tumble rate [rad/s] (0.05 for the impact case, Fig. 7)",
            (finite,),
            limit=10.0,
        ),
        *SENSOR_PARAMETERS,
        ParamSpec("sensor.seed", 0, "seed of the sensor noise", (non_negative,)),
    )
)


@dataclass
class SimConfig:
    """Everything the simulator builds from its parameters."""

    values: dict[str, Any]
    robot: FreeFloatingRobot
    target: TargetParams
    grasp: GraspConditions
    sensor: SensorModel
    substeps: int
    control_period_ns: int

    @classmethod
    def from_params(cls, values: dict[str, Any]) -> SimConfig:
        robot = robot_from_params(values)
        ratio = values["control_period"] / values["physics_dt"]
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ParameterError(
                f"parameter 'control_period' = {values['control_period']!r}: must be a "
                f"whole multiple of physics_dt = {values['physics_dt']!r}"
            )
        fields = {spec.name.split(".", 1)[1]: values[spec.name] for spec in SENSOR_PARAMETERS}
        fields["wrench_bias"] = tuple(fields["wrench_bias"])
        fields["base_rate_bias"] = tuple(fields["base_rate_bias"])
        sensor = SensorModel(**fields, seed=values["sensor.seed"])
        return cls(
            values=values,
            robot=robot,
            target=target_from_params(values, "target"),
            grasp=grasp_from_params(values, values["grasp.tumble_rate_error"]),
            sensor=sensor,
            substeps=int(round(ratio)),
            control_period_ns=int(round(values["control_period"] * 1e9)),
        )

    def make_plant(self) -> FreeFloatingPlant:
        plant = FreeFloatingPlant(self.robot, self.target, dt=self.values["physics_dt"])
        plant.set_state(self.initial_state())
        return plant

    def initial_state(self) -> RobotState:
        return contact_state(self.robot, self.target, self.grasp)

    def robot_description(self, shapes: CaptureShapes | None = None) -> str:
        """The URDF simulated with the target as a box link of its mass and inertia, fixed to
        the end-effector (``/robot_description``; robot_state_publisher's parameter)."""
        shapes = shapes or CaptureShapes(self.make_plant().compound)
        return description_with_target(
            Path(urdf_file(self.values)).read_text(),
            self.values["ee_frame"],
            self.target.grasp_offset,
            self.target.grasp_orientation,
            shapes.target_box,
        )
