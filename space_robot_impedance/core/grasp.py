"""The state at contact: the grasp conditions and the no-impact initial condition
(docs/design.md, "The contact state").

Shared by the plant (actual conditions) and the planner (the conditions it expects).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .model import FreeFloatingRobot, RobotState, TargetParams


@dataclass(frozen=True)
class GraspConditions:
    """The state at contact, t = 0 (docs/design.md, "The contact state").

    Attributes:
        base_position: (3,) [m]; base_orientation: (4,) quaternion (x, y, z, w).
        joint_positions: (n,) [rad].
        tumble_rate: the target's angular speed about ``tumble_axis`` [rad/s].
        tumble_axis: (3,) in ``world``; normalized here.
        tumble_rate_error: actual minus expected tumble rate [rad/s]; the plant starts
            with ``tumble_rate + tumble_rate_error`` (the impact case of Fig. 7), the
            planner expects ``tumble_rate``.
    """

    base_position: tuple[float, ...]
    base_orientation: tuple[float, ...]
    joint_positions: tuple[float, ...]
    tumble_rate: float = 0.05
    tumble_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    tumble_rate_error: float = 0.0

    def __post_init__(self) -> None:
        axis = np.asarray(self.tumble_axis, dtype=float)
        if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-9:
            raise ValueError(
                "GraspConditions.tumble_axis must be a non-zero 3-vector, got "
                f"{self.tumble_axis!r}"
            )
        for name in ("tumble_rate", "tumble_rate_error"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(
                    f"GraspConditions.{name} must be finite, got {getattr(self, name)!r}"
                )


def contact_state(
    robot: FreeFloatingRobot,
    target: TargetParams,
    grasp: GraspConditions,
    rate_error: float | None = None,
) -> RobotState:
    """The chaser's state at contact: zero chaser momentum, no impact.

    The target tumbles at ``tumble_rate (+ tumble_rate_error)`` about ``tumble_axis`` with
    its centre of mass at rest; the end-effector twist equals the grasp point's twist. Joint
    rates are the minimum-norm solution through the generalized Jacobian, formed from
    Pinocchio's centroidal momentum matrix A_g: zero chaser momentum,
    ``A_base v_base + A_arm phi_dot = 0``, eliminates the base.

    Parameters
    ----------
    robot : FreeFloatingRobot
        The chaser.
    target : TargetParams
        The grasped body (mass [kg], principal inertia [kg m^2], pose in the ee frame).
    grasp : GraspConditions
        The base pose, joint angles [rad] and tumble (rate [rad/s], world axis) at contact.
    rate_error : float, optional
        Added to ``grasp.tumble_rate`` [rad/s]; None takes ``grasp.tumble_rate_error``.

    Returns
    -------
    RobotState
        Base pose and twist (world), joint angles and rates.
    """
    rate_error = grasp.tumble_rate_error if rate_error is None else rate_error
    model, data = robot.model, robot.data
    q = np.concatenate([grasp.base_position, grasp.base_orientation, grasp.joint_positions])
    q[3:7] /= np.linalg.norm(q[3:7])
    A_g = pin.computeCentroidalMap(model, data, q)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J_ee = pin.getFrameJacobian(model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    base_from_arm = -np.linalg.solve(A_g[:, :6], A_g[:, 6:])  # local base velocity per phi_dot
    Jm_star = J_ee[:, :6] @ base_from_arm + J_ee[:, 6:]
    oMe = data.oMf[robot.ee_frame_id]
    axis = np.asarray(grasp.tumble_axis, dtype=float) / np.linalg.norm(grasp.tumble_axis)
    omega = (grasp.tumble_rate + rate_error) * axis
    target_com = oMe.act(np.asarray(target.grasp_offset, dtype=float))
    ee_twist = np.concatenate([np.cross(omega, oMe.translation - target_com), omega])
    phi_dot = np.linalg.pinv(Jm_star) @ ee_twist
    v = np.concatenate([base_from_arm @ phi_dot, phi_dot])
    return robot.state_from_forward(q, v)


def pre_contact_steps(contact_time: float, control_period: float) -> int:
    """Control periods before the grasp: the wrist sensor reads no load, the plant is held
    at the contact state, and the controller tares the sensor."""
    return int(round(contact_time / control_period))
