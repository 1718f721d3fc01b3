"""The plant and the impedance controller in one process, without ROS.

:func:`run_closed_loop` samples the plant every control period exactly as the nodes do in
lock-step: the controller sees the state at t_k and the wrist wrench read at t_k under the
torque still held from the previous period (the *causal* sensor), and its torque is held
for the next period. ``sensor="ideal"`` gives the controller the wrench under the torque it
is computing, the paper's "no error on the force measurement", solved exactly.

:func:`stability_report` linearizes that sampled loop at a rest configuration.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from space_robot_impedance.control import ImpedanceController, TaskReference
from space_robot_impedance.kinematics import relative_kinematics
from space_robot_impedance.model import RobotState
from space_robot_impedance.parameters import load_parameter_files, validate
from space_robot_impedance.planner import StabilizationPlan
from space_robot_impedance.scenario import CONTROLLER_PARAMETERS, ControllerConfig

from .config import SIM_PARAMETERS, SimConfig
from .plant import FreeFloatingPlant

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
    """Time series of a closed-loop run, one row per control period (t_k, k = 0..N-1).

    Twists and poses are in the task frame; wrenches in world axes about the ee origin.
    ``residual`` is Lambda_d x_tilde_ddot + D_d x_tilde_dot + K_d x_tilde from the plant's
    true accelerations, ``residual_predicted`` is Lambda_d G (F_true - F_used).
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
    estimated_mass: np.ndarray
    diverged: bool = False

    @property
    def velocity_error(self) -> np.ndarray:
        return self.task_twist - self.task_twist_desired


def run_closed_loop(plant: FreeFloatingPlant, controller: ImpedanceController, plan: StabilizationPlan,
                    duration: float, control_period: float = 1e-3, sensor: str = "causal") -> ClosedLoopResult:
    """Run ``duration`` seconds from the plant's current state. The plant's step must divide
    the control period. Stops early (``diverged``) on a non-finite state."""
    if sensor not in SENSORS:
        raise ValueError(f"sensor = {sensor!r}: must be one of {list(SENSORS)}")
    substeps = control_period / plant.dt
    if abs(substeps - round(substeps)) > 1e-9 * substeps:
        raise ValueError(f"control_period = {control_period!r} is not a multiple of the plant step {plant.dt!r}")
    substeps = int(round(substeps))
    gains = controller.settings.gains
    n = plant.robot.n_joints
    tau_prev = np.zeros(n)
    rows: dict[str, list] = {name: [] for name in ClosedLoopResult.__dataclass_fields__ if name != "diverged"}
    diverged = False
    for k in range(int(round(duration / control_period))):
        t = k * control_period
        state = plant.state()
        reference: TaskReference = plan.reference(t)
        F_measured = plant.internal_wrench(tau_prev)
        if sensor == "ideal":
            out = controller.step(state, reference, wrench_model=wrench_model(plant))
        else:
            out = controller.step(state, reference, F_measured, tau_prev)
        F_true = plant.internal_wrench(out.tau)
        e_ddot = task_twist_rate(plant, out.tau, controller.settings.task_frame) - reference.acceleration
        law = out.law
        rows["time"].append(t)
        rows["task_twist"].append(law.twist)
        rows["task_twist_desired"].append(reference.twist)
        rows["x_tilde"].append(law.x_tilde)
        rows["tau"].append(out.tau)
        rows["F_true"].append(F_true)
        rows["F_measured"].append(F_measured)
        rows["F_used"].append(out.F_used)
        rows["base_position"].append(state.base_position)
        rows["base_orientation"].append(state.base_orientation)
        rows["base_twist"].append(state.base_twist)
        rows["ee_twist_world"].append(law.inverted.x_e_dot)
        rows["momentum"].append(plant.momentum())
        rows["residual"].append(gains.impedance_residual(law.x_tilde, law.x_tilde_dot, e_ddot))
        rows["residual_predicted"].append(gains.Lambda_d * (law.G @ (F_true - out.F_used)))
        rows["damped"].append(law.damped)
        rows["saturated"].append(out.saturated)
        rows["estimated_mass"].append(controller.estimator.mass if controller.estimator else np.nan)
        for _ in range(substeps):
            plant.step(out.tau)
        tau_prev = out.tau
        if not plant.is_finite():
            diverged = True
            break
    return ClosedLoopResult(**{name: np.array(values) for name, values in rows.items()}, diverged=diverged)


# --- linearization ---------------------------------------------------------------

@dataclass
class StabilityReport:
    """Eigenvalues of the sampled closed loop linearized at rest.

    Attributes:
        eigenvalues: of the one-period map of (arm angles, arm rates, held torque) and, in
            the inertial task frame, the base pose; the base velocity follows from zero
            momentum, which the loop conserves.
        sensor_loop_eigenvalues: of d tau_k / d tau_(k-1) at a fixed state: the algebraic
            loop that a causal wrist sensor closes through the controller (empty without
            force feedback).
        control_period: [s].
        neutral_tolerance: |lambda - 1| below which a mode counts as neutral (the arm's
            self-motion when nothing holds it).
    """

    eigenvalues: np.ndarray
    sensor_loop_eigenvalues: np.ndarray
    control_period: float
    neutral_tolerance: float = 1e-6

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))

    @property
    def neutral(self) -> np.ndarray:
        return np.abs(self.eigenvalues - 1.0) < self.neutral_tolerance

    @property
    def stable(self) -> bool:
        """All modes inside the unit circle, but for exactly neutral ones."""
        return bool(np.all(np.abs(self.eigenvalues[~self.neutral]) < 1.0))

    @property
    def slowest_time_constant(self) -> float:
        """-T / ln|lambda| of the slowest decaying non-neutral mode [s] (inf if none decays)."""
        moduli = np.abs(self.eigenvalues[~self.neutral])
        decaying = moduli[moduli < 1.0]
        if decaying.size == 0:
            return float("inf")
        return float(-self.control_period / np.log(np.max(decaying)))

    def table(self) -> str:
        lines = ["| # | |lambda| | arg(lambda) [rad] | time constant [s] |", "|---:|---:|---:|---:|"]
        order = np.argsort(-np.abs(self.eigenvalues))
        for i, lam in enumerate(self.eigenvalues[order]):
            modulus = abs(lam)
            tc = ("neutral" if abs(lam - 1.0) < self.neutral_tolerance else
                  "0" if modulus < 1e-300 else
                  f"{-self.control_period / np.log(modulus):.4g}" if modulus < 1 else
                  f"grows ({self.control_period / np.log(modulus):.4g})")
            lines.append(f"| {i} | {modulus:.9f} | {np.angle(lam):+.4f} | {tc} |")
        return "\n".join(lines)


def _rest_state(plant: FreeFloatingPlant, base_offset: np.ndarray, phi: np.ndarray,
                phi_dot: np.ndarray, base_placement: pin.SE3) -> RobotState:
    """A state with zero total momentum of the compound: the base velocity is solved from
    the centroidal momentum matrix for the given joint rates."""
    moved = base_placement * pin.exp6(base_offset)
    q = np.concatenate([pin.SE3ToXYZQUAT(moved), phi])
    A_g = pin.computeCentroidalMap(plant.model, plant.data, q)
    v_base = -np.linalg.solve(A_g[:, :6], A_g[:, 6:] @ phi_dot)
    return plant.robot.state_from_forward(q, np.concatenate([v_base, phi_dot]))


def stability_report(plant: FreeFloatingPlant, controller: ImpedanceController,
                     control_period: float = 1e-3, epsilon: float = 1e-7) -> StabilityReport:
    """Linearize plant + controller over one control period at the plant's configuration
    at rest, holding the end-effector where it is (central differences).

    Uses copies: neither the plant nor the controller is changed. The inertia estimate,
    if any, is frozen at its current value.
    """
    plant = copy.deepcopy(plant)
    controller = copy.deepcopy(controller)
    controller.adapt = False
    n = plant.robot.n_joints
    frame = controller.settings.task_frame
    state0 = plant.state()
    base0 = pin.XYZQUATToSE3(np.concatenate([state0.base_position, state0.base_orientation]))
    phi0 = state0.joint_positions.copy()
    plant.set_state(_rest_state(plant, np.zeros(6), phi0, np.zeros(n), base0))
    if frame == "inertial":
        pose = plant.robot.ee_placement(plant.state())
    else:
        pose = relative_kinematics(plant.robot, phi0, np.zeros(n)).pose
    hold = StabilizationPlan(task_frame=frame, duration=1.0, start_pose=pose, start_twist=np.zeros(6))
    n_base = 6 if frame == "inertial" else 0
    substeps = int(round(control_period / plant.dt))

    def controller_torque(state: RobotState, tau_prev: np.ndarray) -> np.ndarray:
        plant.set_state(state)
        return controller.step(state, hold.reference(0.0), plant.internal_wrench(tau_prev), tau_prev).tau

    def one_period(z: np.ndarray) -> np.ndarray:
        base_offset = np.concatenate([z[:n_base], np.zeros(6 - n_base)])
        phi, phi_dot, tau_prev = z[n_base:n_base + n], z[n_base + n:n_base + 2 * n], z[n_base + 2 * n:]
        state = _rest_state(plant, base_offset, phi0 + phi, phi_dot, base0)
        tau = controller_torque(state, tau_prev)
        plant.set_state(state)
        for _ in range(substeps):
            plant.step(tau)
        after = plant.state()
        placement = pin.XYZQUATToSE3(np.concatenate([after.base_position, after.base_orientation]))
        base_after = pin.log6(base0.actInv(placement)).vector[:n_base]
        return np.concatenate([base_after, after.joint_positions - phi0, after.joint_velocities, tau])

    size = n_base + 3 * n
    jacobian = np.empty((size, size))
    for i in range(size):
        dz = np.zeros(size)
        dz[i] = epsilon
        jacobian[:, i] = (one_period(dz) - one_period(-dz)) / (2 * epsilon)
    sensor_loop = np.empty(0)
    if controller.settings.force_feedback:
        rest = _rest_state(plant, np.zeros(6), phi0, np.zeros(n), base0)
        loop = np.column_stack([(controller_torque(rest, epsilon * unit) - controller_torque(rest, -epsilon * unit))
                                / (2 * epsilon) for unit in np.eye(n)])
        sensor_loop = np.linalg.eigvals(loop)
    return StabilityReport(eigenvalues=np.linalg.eigvals(jacobian), sensor_loop_eigenvalues=sensor_loop,
                           control_period=control_period)


# --- scenarios from parameter files ----------------------------------------------

@dataclass
class Scenario:
    """The plant and the controller of a set of parameter files, ready to run in-process."""

    sim: SimConfig
    controller_config: ControllerConfig
    plant: FreeFloatingPlant
    controller: ImpedanceController
    plan: StabilizationPlan

    @classmethod
    def from_files(cls, files: list[str], controller_overrides: dict | None = None) -> "Scenario":
        sim = SimConfig.from_params(validate(SIM_PARAMETERS, load_parameter_files(files, "free_floating_sim"),
                                             "free_floating_sim"))
        values = {**load_parameter_files(files, "impedance_controller"), **(controller_overrides or {})}
        config = ControllerConfig.from_params(validate(CONTROLLER_PARAMETERS, values, "impedance_controller"))
        return cls(sim=sim, controller_config=config, plant=sim.make_plant(),
                   controller=config.make_controller(), plan=config.make_plan())

    def run(self, duration: float, sensor: str = "causal") -> ClosedLoopResult:
        return run_closed_loop(self.plant, self.controller, self.plan, duration,
                               self.sim.values["control_period"], sensor)

    def stability(self) -> StabilityReport:
        return stability_report(self.plant, self.controller, self.sim.values["control_period"])
