"""The plant and the impedance controller in one process, without ROS.

:func:`run_closed_loop` samples the plant every control period exactly as the nodes do in
lock-step: the controller sees the state at t_k and the wrist wrench read at t_k under the
torque still held from the previous period (the *causal* sensor), and its torque is held
for the next period. ``sensor="ideal"`` gives the controller the wrench under the torque it
is computing, the paper's "no error on the force measurement", solved exactly.

:func:`.stability.stability_report` linearizes that sampled loop at a rest configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ...core.control import ImpedanceController, TaskReference, pose_error
from ...core.grasp import contact_state
from ...core.kinematics import relative_kinematics
from ...core.model import RobotState
from ...core.planner import StabilizationPlan, predict_nominal, task_pose_twist
from ...core.plant import FreeFloatingPlant, PlantDiverged
from ...core.sensor import SensorModel
from ...params.controller import CONTROLLER_PARAMETERS, ControllerConfig, PlanCache
from ...params.schema import check_parameter_files, load_parameter_files, validate
from ...params.sim import SIM_PARAMETERS, SimConfig
from ...session.controller import ControllerSession
from ...session.simulator import SimulatorSession
from ...topics import CONTROLLER_NODE, SIM_NODE
from .stability import PlanStability, StabilityReport, stability_along_plan, stability_report

SENSORS = ("causal", "ideal")


def wrench_model(plant: FreeFloatingPlant) -> tuple[np.ndarray, np.ndarray]:
    """The true wrench as an affine function of the torque at the current state:
    F(tau) = F0 + W tau (the plant's accelerations are affine in tau)."""
    n = plant.robot.n_joints
    F0 = plant.internal_wrench(np.zeros(n))
    W = np.column_stack([plant.internal_wrench(unit) - F0 for unit in np.eye(n)])
    return F0, W


def task_twist_rate(plant: FreeFloatingPlant, tau: np.ndarray, task_frame: str) -> np.ndarray:
    """The true rate of the task-frame twist under ``tau``, from the plant's accelerations."""
    if task_frame == "inertial":
        return plant.ee_acceleration(tau)
    _, phi_ddot = plant.accelerations(tau)
    state = plant.state()
    kin = relative_kinematics(plant.robot, state.joint_positions, state.joint_velocities)
    return kin.J @ phi_ddot + kin.drift


@dataclass
class ClosedLoopResult:
    """Time series of a closed-loop run, one row every ``record_every`` control periods
    (t_k, k = 0, r, 2r, ... < N).

    Twists and poses are in the task frame; wrenches in world axes about the ee origin.
    ``residual`` is Lambda_d x_tilde_ddot + D_d x_tilde_dot + K_d x_tilde from the plant's
    true accelerations, ``residual_predicted`` is Lambda_d G (F_true - F_used).
    ``task_twist`` and ``x_tilde`` are what the law saw (measured state); ``true_twist_error``
    and ``true_pose_error`` are the plant's own, for the verdict. ``stop_contacts`` and
    ``speed_limit_events`` are the plant's counters (cumulative), ``sigma_ratio`` the law's
    distance to a singularity. Between rows nothing is lost to the verdict: ``damped`` and
    ``saturated`` say whether any period since the last row was, ``sigma_ratio`` is the
    smallest since, and the counters count every period.
    """

    time: np.ndarray
    task_twist: np.ndarray
    task_twist_desired: np.ndarray
    x_tilde: np.ndarray
    tau: np.ndarray
    F_true: np.ndarray
    F_measured: np.ndarray
    F_used: np.ndarray
    base_position: np.ndarray
    base_orientation: np.ndarray
    base_twist: np.ndarray
    ee_twist_world: np.ndarray
    momentum: np.ndarray
    residual: np.ndarray
    residual_predicted: np.ndarray
    damped: np.ndarray
    saturated: np.ndarray
    estimate: np.ndarray
    estimate_std: np.ndarray
    sigma_ratio: np.ndarray
    true_twist_error: np.ndarray
    true_pose_error: np.ndarray
    joint_velocities: np.ndarray
    stop_contacts: np.ndarray
    speed_limit_events: np.ndarray
    diverged: bool = False
    estimate_covariance: np.ndarray | None = None

    @property
    def velocity_error(self) -> np.ndarray:
        return self.task_twist - self.task_twist_desired

    @property
    def estimated_mass(self) -> np.ndarray:
        return self.estimate[:, 0]


def _record(
    rows: dict[str, list],
    plant: FreeFloatingPlant,
    controller: ImpedanceController,
    state: RobotState,
    measured: RobotState,
    reference: TaskReference,
    out,
    wrench_ee: np.ndarray,
    t: float,
) -> None:
    """One row of :class:`ClosedLoopResult` (but for the flags the loop keeps between rows)."""
    gains, law = controller.settings.gains, out.law
    F_true = plant.internal_wrench(out.tau)
    e_ddot = (
        task_twist_rate(plant, out.tau, controller.settings.task_frame) - reference.acceleration
    )
    rows["time"].append(t)
    rows["task_twist"].append(law.twist)
    rows["task_twist_desired"].append(reference.twist)
    rows["x_tilde"].append(law.x_tilde)
    rows["tau"].append(out.tau)
    rows["F_true"].append(F_true)
    rows["F_measured"].append(plant.robot.wrench_in_world(measured, wrench_ee))
    rows["F_used"].append(out.F_used)
    rows["base_position"].append(state.base_position)
    rows["base_orientation"].append(state.base_orientation)
    rows["base_twist"].append(state.base_twist)
    rows["ee_twist_world"].append(law.inverted.x_e_dot)
    rows["momentum"].append(plant.momentum())
    rows["residual"].append(gains.impedance_residual(law.x_tilde, law.x_tilde_dot, e_ddot))
    rows["residual_predicted"].append(gains.Lambda_d * (law.G @ (F_true - out.F_used)))
    estimator = controller.estimator
    rows["estimate"].append(estimator.parameters if estimator else np.full(10, np.nan))
    rows["estimate_std"].append(estimator.standard_deviation if estimator else np.full(10, np.nan))
    if measured is state:
        rows["true_twist_error"].append(law.x_tilde_dot)
        rows["true_pose_error"].append(law.x_tilde)
    else:
        pose, twist = task_pose_twist(plant.robot, state, controller.settings.task_frame)
        rows["true_twist_error"].append(twist - reference.twist)
        rows["true_pose_error"].append(pose_error(pose, reference.pose))
    rows["joint_velocities"].append(state.joint_velocities)
    rows["stop_contacts"].append(plant.stop_contacts)
    rows["speed_limit_events"].append(plant.speed_limit_events)


def run_closed_loop(
    plant: FreeFloatingPlant,
    controller: ImpedanceController,
    plan: StabilizationPlan,
    duration: float,
    control_period: float = 1e-3,
    sensor: str = "causal",
    sensor_model: SensorModel | None = None,
    contact_time: float = 0.0,
    record_every: int = 1,
) -> ClosedLoopResult:
    """Run the plant and the controller in one process, as the nodes do in lock-step.

    The simulator's rules (:class:`~..session.simulator.SimulatorSession`) and the
    controller's (:class:`~..session.controller.ControllerSession`) are the nodes' own;
    only the messages between them are missing.

    Parameters
    ----------
    plant : FreeFloatingPlant
        Runs from its current state; its step must divide ``control_period``.
    controller : ImpedanceController
        The law and its state (tare, predictor, estimate), changed by the run.
    plan : StabilizationPlan
        The reference, t = 0 at the contact.
    duration : float
        Simulation time from the contact [s].
    control_period : float
        [s].
    sensor : {"causal", "ideal"}
        "causal": the controller sees the encoders and the wrist reading of
        ``sensor_model`` (exact without one), read at t_k under the torque held from the
        previous period, as the nodes do. "ideal": the wrench under the torque being
        computed, solved exactly (the paper's error-free measurement).
    sensor_model : SensorModel, optional
        The simulator's encoders and wrist sensor (causal only).
    contact_time : float
        The pre-contact phase [s]: the plant is held, the sensor reads no load and the
        controller tares it; the rows start at the contact.
    record_every : int
        One row every this many control periods; the diagnostics (true wrenches,
        residuals, momentum, true errors) are computed for the rows only.

    Returns
    -------
    ClosedLoopResult
        Stopped early, with ``diverged`` set, when the plant or the torque turns
        non-finite.

    Raises
    ------
    ValueError
        For an unknown ``sensor``, a period that is not a multiple of the plant step, or
        ``record_every`` < 1.
    """
    if sensor not in SENSORS:
        raise ValueError(f"sensor = {sensor!r}: must be one of {list(SENSORS)}")
    if record_every < 1:
        raise ValueError(f"record_every = {record_every!r}: must be >= 1")
    ideal = sensor == "ideal"
    simulator = SimulatorSession(
        plant, control_period, contact_time, None if ideal else sensor_model
    )
    session = ControllerSession(controller, plan, contact_time, control_period)
    rows: dict[str, list] = {
        name: []
        for name in ClosedLoopResult.__dataclass_fields__
        if name not in ("diverged", "estimate_covariance")
    }
    diverged = False
    damped = saturated = False
    sigma_ratio = np.inf
    steps = simulator.contact_steps + int(round(duration / control_period))
    while simulator.step_index < steps:
        k = simulator.step_index - simulator.contact_steps
        if ideal:  # no sensor is read: the controller takes the wrench model instead
            state = measured = plant.state()
            wrench_ee, model = None, wrench_model(plant) if k >= 0 else None
        else:
            reading, _ = simulator.measure()
            state, measured, wrench_ee, model = (
                reading.state,
                reading.measured,
                reading.wrench,
                None,
            )
        try:
            answer = session.step(simulator.sim_ns, measured, wrench_ee, simulator.held_tau, model)
        except ValueError:  # a non-finite torque: the loop has lost physical validity
            diverged = True
            break
        out = answer.out
        if out is not None:
            law = out.law
            damped, saturated = damped or law.damped, saturated or out.saturated
            sigma_ratio = min(sigma_ratio, law.sigma_ratio)
            if k % record_every == 0:
                if wrench_ee is None:  # the row's reading: the true wrench (still at tau_prev)
                    wrench_ee = plant.internal_wrench(simulator.held_tau, frame="ee")
                _record(
                    rows,
                    plant,
                    controller,
                    state,
                    measured,
                    answer.reference,
                    out,
                    wrench_ee,
                    answer.t,
                )
                rows["damped"].append(damped)
                rows["saturated"].append(saturated)
                rows["sigma_ratio"].append(sigma_ratio)
                damped = saturated = False
                sigma_ratio = np.inf
        try:
            simulator.advance(answer.tau)
        except PlantDiverged:
            diverged = True
            break
    estimator = controller.estimator
    return ClosedLoopResult(
        **{name: np.array(values) for name, values in rows.items()},
        diverged=diverged,
        estimate_covariance=None if estimator is None else estimator.covariance.copy(),
    )


# --- scenarios from parameter files ----------------------------------------------
def configs_from_files(
    files: list[str], controller_overrides: dict | None = None, sim_overrides: dict | None = None
) -> tuple[SimConfig, ControllerConfig]:
    """Each node's configuration from ``files`` (layered in order, each node reading its
    sections and ``/**``), then its overrides; validated by its table, another node's keys
    warned about and ignored (as the nodes do). Each file is checked on its own first, so
    that an unknown key or a wrong type is named with its file."""
    check_parameter_files(files, SIM_NODE, SIM_PARAMETERS)
    check_parameter_files(files, CONTROLLER_NODE, CONTROLLER_PARAMETERS)
    sim_names = [spec.name for spec in SIM_PARAMETERS]
    controller_names = [spec.name for spec in CONTROLLER_PARAMETERS]
    sim_values = {**load_parameter_files(files, SIM_NODE), **(sim_overrides or {})}
    controller_values = {
        **load_parameter_files(files, CONTROLLER_NODE),
        **(controller_overrides or {}),
    }
    return (
        SimConfig.from_params(
            validate(SIM_PARAMETERS, sim_values, SIM_NODE, foreign=controller_names)
        ),
        ControllerConfig.from_params(
            validate(CONTROLLER_PARAMETERS, controller_values, CONTROLLER_NODE, foreign=sim_names)
        ),
    )


@dataclass
class Scenario:
    """The plant and the controller of a set of parameter files, ready to run in-process."""

    sim: SimConfig
    controller_config: ControllerConfig
    plant: FreeFloatingPlant
    controller: ImpedanceController
    plan: StabilizationPlan

    @classmethod
    def from_files(
        cls,
        files: list[str],
        controller_overrides: dict | None = None,
        sim_overrides: dict | None = None,
        plans: PlanCache | None = None,
    ) -> Scenario:
        """The scenario of ``files`` (layered in order), then each node's overrides; its
        plan from ``plans`` when that has it."""
        sim, config = configs_from_files(files, controller_overrides, sim_overrides)
        return cls(
            sim=sim,
            controller_config=config,
            plant=sim.make_plant(),
            # the loop is lock-step: each fit inline, so that every run is the same
            controller=config.make_controller(background=False),
            plan=config.make_plan(plans),
        )

    def run(
        self, duration: float, sensor: str = "causal", record_every: int | None = None
    ) -> ClosedLoopResult:
        """The closed loop with the simulator's sensor model (``sensor.*`` parameters) from
        the contact state, after the pre-contact phase of ``grasp.contact_time``; a row every
        ``record_every`` periods (None: at the controller's ``telemetry_period``)."""
        period = self.sim.values["control_period"]
        if record_every is None:
            telemetry = self.controller_config.values["telemetry_period"]
            record_every = max(1, int(round(telemetry / period)))
        return run_closed_loop(
            self.plant,
            self.controller,
            self.plan,
            duration,
            self.sim.values["control_period"],
            sensor,
            self.sim.sensor,
            self.sim.values["grasp.contact_time"],
            record_every,
        )

    def stability(self) -> StabilityReport:
        """:func:`.stability.stability_report` at the contact configuration, with the
        simulator's wrist sensor."""
        return stability_report(
            self.plant, self.controller, self.sim.values["control_period"], sensor=self.sim.sensor
        )

    def stability_along_plan(
        self,
        fractions: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0),
        mass_factor: float = 3.0,
        offset: float = 0.3,
    ) -> PlanStability:
        """:func:`.stability.stability_along_plan` at these fractions of the plan, for the
        true target and the four corners of an uncertainty set around the estimated one:
        mass times or divided by ``mass_factor`` (inertia scaled with it), centre of mass
        moved by +-``offset`` m along the ee x axis."""
        estimate = self.controller_config.estimated_target
        targets = {"true": self.sim.target}
        for factor in (1 / mass_factor, mass_factor):
            for shift in (-offset, offset):
                name = f"estimate, mass x{factor:.3g}, offset x {shift:+g} m"
                targets[name] = replace(
                    estimate,
                    mass=estimate.mass * factor,
                    inertia=tuple(i * factor for i in estimate.inertia),
                    grasp_offset=tuple(np.add(estimate.grasp_offset, (shift, 0.0, 0.0))),
                )
        plants = {}
        for name, target in targets.items():
            plant = FreeFloatingPlant(self.sim.robot, target, dt=self.plant.dt)
            plant.set_state(contact_state(self.sim.robot, target, self.sim.grasp))
            plants[name] = plant
        config = self.controller_config
        T = self.plan.duration
        nominal = predict_nominal(
            config.robot,
            config.estimated_target,
            config.grasp,
            self.plan,
            T,
            min(0.02, T / 50),
            config.settings.nullspace_damping,
        )
        times = tuple(f * T for f in fractions)
        return stability_along_plan(
            plants,
            self.controller,
            self.plan,
            nominal,
            times,
            self.sim.values["control_period"],
            self.sim.sensor,
        )
