"""The free-floating plant: the chaser rigidly holding the tumbling target (ROS-free).

The compound (chaser + target welded to the end-effector's body) is integrated with
Pinocchio's forward dynamics (ABA) in zero gravity. It deliberately uses none of the
controller's formulas (``space_robot_impedance.dynamics``), so that the one checks the
other. The internal wrench between target and end-effector is the target's Newton–Euler
equation evaluated on the compound's accelerations.

Integration is RK4 on the Lie group (Runge–Kutta–Munthe-Kaas): the configuration is
``q(t) = integrate(q_k, theta(t))`` with ``theta_dot = dIntegrate(q_k, theta)^-1 v``, so the
free-flyer stays on SE(3) and the method keeps its fourth order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from space_robot_impedance.model import (FreeFloatingRobot, RobotState, TargetParams,
                                         root_acceleration_from_pinocchio)

__all__ = ["FreeFloatingPlant", "FreeFloatingRobot", "GraspConditions", "SensorModel",
           "TargetParams", "contact_state", "rkmk4_step"]


@dataclass(frozen=True)
class GraspConditions:
    """The state at contact, t = 0 (DESIGN §2).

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
            raise ValueError(f"GraspConditions.tumble_axis must be a non-zero 3-vector, got {self.tumble_axis!r}")
        for name in ("tumble_rate", "tumble_rate_error"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"GraspConditions.{name} must be finite, got {getattr(self, name)!r}")


def contact_state(robot: FreeFloatingRobot, target: TargetParams, grasp: GraspConditions,
                  rate_error: float | None = None) -> RobotState:
    """The chaser's state at contact: zero chaser momentum, no impact.

    The target tumbles at ``tumble_rate (+ tumble_rate_error)`` about ``tumble_axis`` with
    its centre of mass at rest; the end-effector twist equals the grasp point's twist.
    Joint rates are the minimum-norm solution through the generalized Jacobian, which is
    formed here from Pinocchio's centroidal momentum matrix A_g: zero chaser momentum,
    ``A_base v_base + A_arm phi_dot = 0``, eliminates the base.
    """
    rate_error = grasp.tumble_rate_error if rate_error is None else rate_error
    model, data = robot.model, robot.data
    n = robot.n_joints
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


@dataclass
class SensorModel:
    """Optional measurement errors, all off by default.

    Attributes:
        force_noise_std, torque_noise_std: white noise on the wrist wrench [N, N m].
        wrench_bias: (6,) constant offset of the wrist wrench, sensor frame.
        joint_position_noise_std, joint_velocity_noise_std: [rad, rad/s].
        seed: seed of the noise generator, for reproducible runs.
    """

    force_noise_std: float = 0.0
    torque_noise_std: float = 0.0
    wrench_bias: tuple[float, ...] = (0.0,) * 6
    joint_position_noise_std: float = 0.0
    joint_velocity_noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("force_noise_std", "torque_noise_std", "joint_position_noise_std",
                     "joint_velocity_noise_std"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"SensorModel.{name} must be finite and >= 0, got {value!r}")
        if len(self.wrench_bias) != 6 or not np.all(np.isfinite(self.wrench_bias)):
            raise ValueError(f"SensorModel.wrench_bias must be 6 finite values, got {self.wrench_bias!r}")
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def wrench(self, wrench: np.ndarray) -> np.ndarray:
        noise = np.r_[self.force_noise_std * self._rng.standard_normal(3),
                      self.torque_noise_std * self._rng.standard_normal(3)]
        return wrench + np.asarray(self.wrench_bias) + noise

    def joints(self, positions: np.ndarray, velocities: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(positions)
        return (positions + self.joint_position_noise_std * self._rng.standard_normal(n),
                velocities + self.joint_velocity_noise_std * self._rng.standard_normal(n))


class FreeFloatingPlant:
    """The chaser of ``robot`` with ``target`` welded to its end-effector.

    Args:
        robot: the chaser (its forward-chain model is copied; the target is added to the
            body that carries the end-effector frame).
        target: true parameters of the grasped body.
        dt: integration step [s].
    """

    def __init__(self, robot: FreeFloatingRobot, target: TargetParams, dt: float = 1e-3) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        self.robot, self.target, self.dt = robot, target, float(dt)
        self.model = robot.chain.build_model()
        ee = self.model.frames[self.model.getFrameId(robot.ee_frame)]
        self._ee_joint, self._joint_ee = ee.parentJoint, ee.placement.copy()
        # target inertia in the frame of the joint that carries the end-effector
        self._target_inertia = self._joint_ee.act(target.inertia_in_ee())
        self.model.appendBodyToJoint(self._ee_joint, self._target_inertia, pin.SE3.Identity())
        quat = pin.Quaternion(np.asarray(target.grasp_orientation, dtype=float)).normalized()
        self._target_frame = self.model.addFrame(pin.Frame(
            "target", self._ee_joint,
            self._joint_ee * pin.SE3(quat.toRotationMatrix(), np.asarray(target.grasp_offset, float)),
            pin.FrameType.OP_FRAME))
        self.ee_frame_id = self.model.getFrameId(robot.ee_frame)
        self.data = self.model.createData()
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.model.nv)
        self.time = 0.0

    # --- state --------------------------------------------------------------------

    def set_state(self, state: RobotState) -> None:
        if len(state.joint_positions) != self.robot.n_joints:
            raise ValueError(f"state has {len(state.joint_positions)} joints, the robot "
                             f"{self.robot.n_joints}")
        self.q = self.robot.q_forward(state)
        self.v = self.robot.v_forward(state)

    def state(self) -> RobotState:
        return self.robot.state_from_forward(self.q, self.v)

    def is_finite(self) -> bool:
        return bool(np.all(np.isfinite(self.q)) and np.all(np.isfinite(self.v)))

    # --- dynamics -----------------------------------------------------------------

    def _aba(self, tau: np.ndarray) -> np.ndarray:
        return pin.aba(self.model, self.data, self.q, self.v,
                       np.concatenate([np.zeros(6), np.asarray(tau, dtype=float)]))

    def accelerations(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(base twist rate in ``world``, joint accelerations) under joint torques ``tau``."""
        a = self._aba(tau)
        R = pin.Quaternion(self.q[3:7]).normalized().toRotationMatrix()
        return root_acceleration_from_pinocchio(R, self.v, a), a[6:].copy()

    def internal_wrench(self, tau: np.ndarray, frame: str = "world") -> np.ndarray:
        """Wrench the target exerts on the end-effector under ``tau``: (force, torque about
        the ``ee`` origin), in ``world`` axes, or in ``ee`` axes with ``frame="ee"``
        (what a wrist sensor reads).

        It is minus the target's Newton–Euler wrench ``Y a + v x* (Y v)`` (the rate of the
        target's momentum), at the accelerations the compound actually has.
        """
        a = self._aba(tau)
        pin.forwardKinematics(self.model, self.data, self.q, self.v, a)
        v_joint, a_joint = self.data.v[self._ee_joint], self.data.a[self._ee_joint]
        on_target = self._target_inertia * a_joint + v_joint.cross(self._target_inertia * v_joint)
        on_ee = self._joint_ee.actInv(-on_target)  # ee axes, about the ee origin
        if frame == "ee":
            return on_ee.vector.copy()
        if frame != "world":
            raise ValueError(f"frame must be 'world' or 'ee', got {frame!r}")
        R = (self.data.oMi[self._ee_joint] * self._joint_ee).rotation
        return np.concatenate([R @ on_ee.linear, R @ on_ee.angular])

    def momentum(self) -> np.ndarray:
        """Total (linear momentum, angular momentum about the ``world`` origin) in ``world``."""
        h_com = pin.computeCentroidalMomentum(self.model, self.data, self.q, self.v)
        com = self.data.com[0]
        return np.concatenate([h_com.linear, h_com.angular + np.cross(com, h_com.linear)])

    def target_pose_twist(self) -> tuple[pin.SE3, np.ndarray]:
        """Pose of the target's principal frame (at its centre of mass) in ``world``, and its
        twist (centre-of-mass velocity, angular velocity) in ``world``."""
        pin.forwardKinematics(self.model, self.data, self.q, self.v)
        pin.updateFramePlacement(self.model, self.data, self._target_frame)
        twist = pin.getFrameVelocity(self.model, self.data, self._target_frame, pin.LOCAL_WORLD_ALIGNED)
        return self.data.oMf[self._target_frame].copy(), twist.vector.copy()

    def ee_pose(self) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, self.q)
        return self.data.oMf[self.ee_frame_id].copy()

    # --- integration --------------------------------------------------------------

    def step(self, tau: np.ndarray) -> None:
        """Advance by ``dt`` with the joint torques ``tau`` held constant."""
        tau_full = np.concatenate([np.zeros(6), np.asarray(tau, dtype=float)])
        self.q, self.v = rkmk4_step(self.model, self.data, self.q, self.v, tau_full, self.dt)
        self.time += self.dt


def rkmk4_step(model: pin.Model, data: pin.Data, q0: np.ndarray, v0: np.ndarray,
               tau: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of Pinocchio's forward dynamics on the Lie group (Munthe-Kaas).

    The configuration is written ``q = integrate(q0, theta)``; ``theta`` and ``v`` live in
    one vector space, where classical RK4 applies, with ``theta_dot = J(theta)^-1 v`` and
    ``J = dIntegrate/dtheta``. ``tau`` is the full generalized force (nv,), held constant.
    """
    def rates(theta: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = pin.integrate(model, q0, theta)
        J = pin.dIntegrate(model, q0, theta, pin.ArgumentPosition.ARG1)
        return np.linalg.solve(J, v), pin.aba(model, data, q, v, tau)

    k1 = (v0, pin.aba(model, data, q0, v0, tau))
    k2 = rates(0.5 * h * k1[0], v0 + 0.5 * h * k1[1])
    k3 = rates(0.5 * h * k2[0], v0 + 0.5 * h * k2[1])
    k4 = rates(h * k3[0], v0 + h * k3[1])
    theta = h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    v = v0 + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    return pin.integrate(model, q0, theta), v
