"""Eigenvalues of the sampled closed loop (plant + controller over one control period),
linearized at a rest configuration, or frozen at points of the plan with the contact's momentum,
for the true target and the corners of an uncertainty set (docs/design.md, "Stability
report")."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ...core.control import ImpedanceController, TaskReference
from ...core.kinematics import relative_kinematics
from ...core.model import RobotState
from ...core.planner import NominalPrediction, StabilizationPlan
from ...core.plant import FreeFloatingPlant
from ...core.sensor import SensorModel


@dataclass
class StabilityReport:
    """Eigenvalues of the sampled closed loop linearized at rest.

    Attributes:
        eigenvalues: of the one-period map of (arm angles, arm rates, held torque, the
            sensor's low-pass and delay line, the controller's replica of them and its
            correction filter) and, in the inertial task frame, the base pose; the base
            velocity follows from zero momentum, which the loop conserves.
        sensor_loop_eigenvalues: of the one-period map of (held torque, sensor and
            predictor stages) at a fixed state: the loop that a causal wrist sensor closes
            through the controller (empty without force feedback).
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
        lines = [
            "| # | |lambda| | arg(lambda) [rad] | time constant [s] |",
            "|---:|---:|---:|---:|",
        ]
        order = np.argsort(-np.abs(self.eigenvalues))
        for i, lam in enumerate(self.eigenvalues[order]):
            modulus = abs(lam)
            tc = (
                "neutral"
                if abs(lam - 1.0) < self.neutral_tolerance
                else "0"
                if modulus < 1e-300
                else f"{-self.control_period / np.log(modulus):.4g}"
                if modulus < 1
                else f"grows ({self.control_period / np.log(modulus):.4g})"
            )
            lines.append(f"| {i} | {modulus:.9f} | {np.angle(lam):+.4f} | {tc} |")
        return "\n".join(lines)


def _state_with_momentum(
    plant: FreeFloatingPlant,
    base_offset: np.ndarray,
    phi: np.ndarray,
    phi_dot: np.ndarray,
    base_placement: pin.SE3,
    momentum: np.ndarray,
) -> RobotState:
    """A state with the given centroidal momentum of the compound (zero: at rest): the base
    velocity is solved from the centroidal momentum matrix for the given joint rates."""
    moved = base_placement * pin.exp6(base_offset)
    q = np.concatenate([pin.SE3ToXYZQUAT(moved), phi])
    A_g = pin.computeCentroidalMap(plant.model, plant.data, q)
    v_base = np.linalg.solve(A_g[:, :6], momentum - A_g[:, 6:] @ phi_dot)
    return plant.robot.state_from_forward(q, np.concatenate([v_base, phi_dot]))


def _centroidal_momentum(plant: FreeFloatingPlant) -> np.ndarray:
    state = plant.state()
    q, v = plant.robot.q_forward(state), plant.robot.v_forward(state)
    return pin.computeCentroidalMap(plant.model, plant.data, q) @ v


def stability_report(
    plant: FreeFloatingPlant,
    controller: ImpedanceController,
    control_period: float = 1e-3,
    epsilon: float = 1e-7,
    reference: TaskReference | None = None,
    sensor: SensorModel | None = None,
) -> StabilityReport:
    """Linearize plant + wrist sensor + controller over one control period (central
    differences), and judge the sampled loop by its eigenvalues.

    Noise, bias, drift, quantization and range are left out: they are inputs and a
    nonlinearity, not dynamics; the tare is then zero. The inertia estimate, if any, is
    frozen at its current value. Uses copies: neither the plant, the controller nor the
    sensor is changed.

    Parameters
    ----------
    plant : FreeFloatingPlant
        The plant at the configuration to linearize about.
    controller : ImpedanceController
        The controller, with its settings and estimate.
    control_period : float
        [s].
    epsilon : float
        The central differences' step.
    reference : TaskReference, optional
        None: at the plant's configuration at rest with zero momentum, holding the
        end-effector where it is. Given: at the plant's state as it is, with its momentum,
        the controller tracking ``reference`` (frozen-time eigenvalues of a point of a run).
    sensor : SensorModel, optional
        The wrist sensor whose low-pass and delay line are states of the loop, as are the
        controller's replica of them and its correction filter; None: the reading is the
        wrench under the held torque.

    Returns
    -------
    StabilityReport
        The one-period map's eigenvalues, spectral radius and verdict.
    """
    plant = copy.deepcopy(plant)
    controller = copy.deepcopy(controller)
    controller.tare.reset()
    controller.predictor.reset()
    feedback = controller.settings.force_feedback
    # without force feedback the reading reaches nothing: its stages are left out
    chain = (
        SensorModel(bandwidth=sensor.bandwidth, delay_periods=sensor.delay_periods)
        if sensor is not None and feedback
        else SensorModel()
    )
    n = plant.robot.n_joints
    frame = controller.settings.task_frame
    state0 = plant.state()
    base0 = pin.XYZQUATToSE3(np.concatenate([state0.base_position, state0.base_orientation]))
    phi0 = state0.joint_positions.copy()
    if reference is None:
        momentum, phi_dot0 = np.zeros(6), np.zeros(n)
        plant.set_state(_state_with_momentum(plant, np.zeros(6), phi0, phi_dot0, base0, momentum))
        if frame == "inertial":
            pose = plant.robot.ee_placement(plant.state())
        else:
            pose = relative_kinematics(plant.robot, phi0, np.zeros(n)).pose
        reference = StabilizationPlan(
            task_frame=frame, duration=1.0, start_pose=pose, start_twist=np.zeros(6)
        ).reference(0.0)
    else:
        momentum, phi_dot0 = _centroidal_momentum(plant), state0.joint_velocities.copy()

    def point_state(base_offset: np.ndarray, phi: np.ndarray, phi_dot: np.ndarray) -> RobotState:
        """The linearization point moved by (base_offset, phi, phi_dot), momentum kept."""
        return _state_with_momentum(
            plant, base_offset, phi0 + phi, phi_dot0 + phi_dot, base0, momentum
        )

    n_base = 6 if frame == "inertial" else 0
    substeps = int(round(control_period / plant.dt))

    def controller_torque(state: RobotState, tau_prev: np.ndarray) -> np.ndarray:
        plant.set_state(state)
        reading = chain.wrench(plant.internal_wrench(tau_prev, frame="ee"), control_period)
        return controller.step(state, reference, reading, tau_prev, adapt=False).tau

    def memory() -> np.ndarray:
        return np.concatenate([chain.memory, controller.predictor.memory])

    def set_memory(values: np.ndarray) -> None:
        chain.set_memory(values[: chain.memory.size])
        controller.predictor.set_memory(values[chain.memory.size :])

    # the sensor's and the predictor's stages primed at the point (a constant input)
    rest = point_state(np.zeros(6), np.zeros(n), np.zeros(n))
    controller_torque(rest, np.zeros(n))
    memory0 = memory()

    def one_period(z: np.ndarray) -> np.ndarray:
        base_offset = np.concatenate([z[:n_base], np.zeros(6 - n_base)])
        phi, phi_dot, tau_prev, held = np.split(z[n_base:], [n, 2 * n, 3 * n])
        state = point_state(base_offset, phi, phi_dot)
        set_memory(memory0 + held)
        tau = controller_torque(state, tau_prev)
        held_after = memory() - memory0
        plant.set_state(state)
        for _ in range(substeps):
            plant.step(tau)
        after = plant.state()
        placement = pin.XYZQUATToSE3(np.concatenate([after.base_position, after.base_orientation]))
        base_after = pin.log6(base0.actInv(placement)).vector[:n_base]
        return np.concatenate(
            [base_after, after.joint_positions - phi0, after.joint_velocities, tau, held_after]
        )

    size = n_base + 3 * n + memory0.size
    jacobian = np.empty((size, size))
    for i in range(size):
        dz = np.zeros(size)
        dz[i] = epsilon
        jacobian[:, i] = (one_period(dz) - one_period(-dz)) / (2 * epsilon)
    # the torque and the sensor's stages at a fixed state: the loop the reading closes
    loop = slice(n_base + 2 * n, size)
    sensor_loop = np.linalg.eigvals(jacobian[loop, loop]) if feedback else np.empty(0)
    return StabilityReport(
        eigenvalues=np.linalg.eigvals(jacobian),
        sensor_loop_eigenvalues=sensor_loop,
        control_period=control_period,
    )


@dataclass(frozen=True)
class PlanPoint:
    """One linearization: of a target (``"true"``, or a corner of the uncertainty set), at
    rest (``time`` None) or frozen at plan time ``time`` with the contact's momentum."""

    target: str
    time: float | None
    report: StabilityReport

    @property
    def largest_modulus(self) -> float:
        moduli = np.abs(self.report.eigenvalues[~self.report.neutral])
        return float(moduli.max()) if moduli.size else 0.0


@dataclass
class PlanStability:
    """Frozen-time stability at rest and along the plan, for the true target and the corners
    of an uncertainty set around the estimated one."""

    points: list[PlanPoint]

    def worst(self, target: str | None = None) -> PlanPoint:
        """The point with the largest non-neutral |lambda| (of ``target``; None = any)."""
        chosen = [p for p in self.points if target is None or p.target == target]
        return max(chosen, key=lambda p: p.largest_modulus)

    @property
    def stable(self) -> bool:
        """Every point of the true target stable: the verdict that predicts the run."""
        return all(p.report.stable for p in self.points if p.target == "true")

    @property
    def robust(self) -> bool:
        """Every point of every corner stable too."""
        return all(p.report.stable for p in self.points)

    def table(self) -> str:
        lines = [
            "| target | at | largest non-neutral abs(lambda) | slowest decaying mode [s] "
            "| stable |",
            "|---|---|---:|---:|---|",
        ]
        for p in self.points:
            at = "rest" if p.time is None else f"t = {p.time:g} s"
            lines.append(
                f"| {p.target} | {at} | {p.largest_modulus:.9f} | "
                f"{p.report.slowest_time_constant:.4g} | {'yes' if p.report.stable else 'NO'} |"
            )
        return "\n".join(lines)


def stability_along_plan(
    plants: dict[str, FreeFloatingPlant],
    controller: ImpedanceController,
    plan: StabilizationPlan,
    nominal: NominalPrediction,
    times: tuple[float, ...],
    control_period: float = 1e-3,
    sensor: SensorModel | None = None,
) -> PlanStability:
    """For each plant (at its contact state: the true target and the corners), the report at
    rest and frozen at each plan time: the arm where the nominal prediction puts it, the base
    velocity from the plant's own contact momentum (conserved), tracking ``plan``."""
    points = []
    for name, plant in plants.items():
        at_rest = stability_report(plant, controller, control_period, sensor=sensor)
        points.append(PlanPoint(name, None, at_rest))
        plant = copy.deepcopy(plant)
        contact = plant.state()
        base = pin.XYZQUATToSE3(np.r_[contact.base_position, contact.base_orientation])
        momentum = _centroidal_momentum(plant)
        for t in times:
            k = int(np.argmin(np.abs(nominal.time - t)))
            plant.set_state(
                _state_with_momentum(
                    plant,
                    np.zeros(6),
                    nominal.joint_positions[k],
                    nominal.joint_velocities[k],
                    base,
                    momentum,
                )
            )
            report = stability_report(
                plant, controller, control_period, reference=plan.reference(t), sensor=sensor
            )
            points.append(PlanPoint(name, float(t), report))
    return PlanStability(points)
