"""Eigenvalues of the sampled closed loop (plant + controller over one control period),
linearized at a rest configuration (docs/design.md, "Stability report")."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..core.control import ImpedanceController
from ..core.kinematics import relative_kinematics
from ..core.model import RobotState
from ..core.planner import StabilizationPlan
from ..core.plant import FreeFloatingPlant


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


def _rest_state(
    plant: FreeFloatingPlant,
    base_offset: np.ndarray,
    phi: np.ndarray,
    phi_dot: np.ndarray,
    base_placement: pin.SE3,
) -> RobotState:
    """A state with zero total momentum of the compound: the base velocity is solved from
    the centroidal momentum matrix for the given joint rates."""
    moved = base_placement * pin.exp6(base_offset)
    q = np.concatenate([pin.SE3ToXYZQUAT(moved), phi])
    A_g = pin.computeCentroidalMap(plant.model, plant.data, q)
    v_base = -np.linalg.solve(A_g[:, :6], A_g[:, 6:] @ phi_dot)
    return plant.robot.state_from_forward(q, np.concatenate([v_base, phi_dot]))


def stability_report(
    plant: FreeFloatingPlant,
    controller: ImpedanceController,
    control_period: float = 1e-3,
    epsilon: float = 1e-7,
) -> StabilityReport:
    """Linearize plant + controller over one control period at the plant's configuration
    at rest, holding the end-effector where it is (central differences).

    Uses copies: neither the plant nor the controller is changed. The inertia estimate,
    if any, is frozen at its current value.
    """
    plant = copy.deepcopy(plant)
    controller = copy.deepcopy(controller)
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
    hold = StabilizationPlan(
        task_frame=frame, duration=1.0, start_pose=pose, start_twist=np.zeros(6)
    )
    n_base = 6 if frame == "inertial" else 0
    substeps = int(round(control_period / plant.dt))

    def controller_torque(state: RobotState, tau_prev: np.ndarray) -> np.ndarray:
        plant.set_state(state)
        return controller.step(
            state,
            hold.reference(0.0),
            plant.internal_wrench(tau_prev, frame="ee"),
            tau_prev,
            adapt=False,
        ).tau

    def one_period(z: np.ndarray) -> np.ndarray:
        base_offset = np.concatenate([z[:n_base], np.zeros(6 - n_base)])
        phi, phi_dot, tau_prev = (
            z[n_base : n_base + n],
            z[n_base + n : n_base + 2 * n],
            z[n_base + 2 * n :],
        )
        state = _rest_state(plant, base_offset, phi0 + phi, phi_dot, base0)
        tau = controller_torque(state, tau_prev)
        plant.set_state(state)
        for _ in range(substeps):
            plant.step(tau)
        after = plant.state()
        placement = pin.XYZQUATToSE3(np.concatenate([after.base_position, after.base_orientation]))
        base_after = pin.log6(base0.actInv(placement)).vector[:n_base]
        return np.concatenate(
            [base_after, after.joint_positions - phi0, after.joint_velocities, tau]
        )

    size = n_base + 3 * n
    jacobian = np.empty((size, size))
    for i in range(size):
        dz = np.zeros(size)
        dz[i] = epsilon
        jacobian[:, i] = (one_period(dz) - one_period(-dz)) / (2 * epsilon)
    sensor_loop = np.empty(0)
    if controller.settings.force_feedback:
        rest = _rest_state(plant, np.zeros(6), phi0, np.zeros(n), base0)
        loop = np.column_stack(
            [
                (
                    controller_torque(rest, epsilon * unit)
                    - controller_torque(rest, -epsilon * unit)
                )
                / (2 * epsilon)
                for unit in np.eye(n)
            ]
        )
        sensor_loop = np.linalg.eigvals(loop)
    return StabilityReport(
        eigenvalues=np.linalg.eigvals(jacobian),
        sensor_loop_eigenvalues=sensor_loop,
        control_period=control_period,
    )
