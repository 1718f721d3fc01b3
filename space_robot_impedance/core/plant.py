"""The free-floating plant: the chaser rigidly holding the tumbling target (ROS-free).

The compound (chaser + target welded to the end-effector's body) is integrated with
Pinocchio's forward dynamics (ABA) in zero gravity. It deliberately uses none of the
controller's formulas (:mod:`.dynamics`), so that the one checks the
other. The internal wrench between target and end-effector is the target's Newton–Euler
equation evaluated on the compound's accelerations.

Integration is RK4 on the Lie group (:func:`.integration.rkmk4_step`),
so the free-flyer stays on SE(3) and the method keeps its fourth order.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .frames import root_acceleration_from_pinocchio
from .integration import rkmk4_step
from .model import Compound, FreeFloatingRobot, RobotState, TargetParams


class PlantDiverged(ArithmeticError):
    """The state became non-finite, or the integrator failed; the plant keeps the last
    finite state (``time`` included), so it can be inspected or reset."""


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
        self.compound = Compound(robot, target)
        self.model, self.data = self.compound.model, self.compound.data
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.model.nv)
        self.time = 0.0

    # --- state --------------------------------------------------------------------

    def set_state(self, state: RobotState) -> None:
        if len(state.joint_positions) != self.robot.n_joints:
            raise ValueError(
                f"state has {len(state.joint_positions)} joints, the robot {self.robot.n_joints}"
            )
        self.q = self.robot.q_forward(state)
        self.v = self.robot.v_forward(state)

    def state(self) -> RobotState:
        return self.robot.state_from_forward(self.q, self.v)

    def is_finite(self) -> bool:
        return bool(np.all(np.isfinite(self.q)) and np.all(np.isfinite(self.v)))

    # --- dynamics -----------------------------------------------------------------

    def _aba(self, tau: np.ndarray) -> np.ndarray:
        return pin.aba(
            self.model,
            self.data,
            self.q,
            self.v,
            np.concatenate([np.zeros(6), np.asarray(tau, dtype=float)]),
        )

    def accelerations(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(base twist rate in ``world``, joint accelerations) under joint torques ``tau``."""
        a = self._aba(tau)
        R = pin.Quaternion(self.q[3:7]).normalized().toRotationMatrix()
        return root_acceleration_from_pinocchio(R, self.v, a), a[6:].copy()

    def ee_acceleration(self, tau: np.ndarray) -> np.ndarray:
        """Rate of the end-effector twist (origin acceleration, angular acceleration) in
        ``world`` under ``tau``."""
        pin.forwardKinematics(self.model, self.data, self.q, self.v, self._aba(tau))
        return pin.getFrameClassicalAcceleration(
            self.model, self.data, self.compound.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
        ).vector.copy()

    def internal_wrench(self, tau: np.ndarray, frame: str = "world") -> np.ndarray:
        """Wrench the target exerts on the end-effector under ``tau``: (force, torque about
        the ``ee`` origin), in ``world`` axes, or in ``ee`` axes with ``frame="ee"``
        (what a wrist sensor reads), at the accelerations the compound actually has."""
        return self.compound.target_wrench_on_ee(self.q, self.v, self._aba(tau), frame)

    def momentum(self) -> np.ndarray:
        """Total (linear momentum, angular momentum about the ``world`` origin) in ``world``."""
        return self.compound.momentum(self.q, self.v)

    def target_pose_twist(self) -> tuple[pin.SE3, np.ndarray]:
        """Pose of the target's principal frame (at its centre of mass) in ``world``, and its
        twist (centre-of-mass velocity, angular velocity) in ``world``."""
        return self.compound.target_pose_twist(self.q, self.v)

    def ee_pose(self) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, self.q)
        return self.data.oMf[self.compound.ee_frame_id].copy()

    # --- integration --------------------------------------------------------------

    def step(self, tau: np.ndarray) -> None:
        """Advance by ``dt`` with the joint torques ``tau`` held constant.

        Raises PlantDiverged, leaving the state as it was, if the step fails or its result
        is not finite.
        """
        tau_full = np.concatenate([np.zeros(6), np.asarray(tau, dtype=float)])
        try:
            q, v = rkmk4_step(
                self.model,
                self.q,
                self.v,
                lambda q, v, _: pin.aba(self.model, self.data, q, v, tau_full),
                self.dt,
            )
        except (np.linalg.LinAlgError, ArithmeticError, RuntimeError, ValueError) as error:
            raise PlantDiverged(
                f"the integrator failed at t = {self.time:.6f} s under torque "
                f"{tau_full[6:].tolist()}: {type(error).__name__}: {error}"
            ) from error
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise PlantDiverged(
                f"the state became non-finite at t = {self.time:.6f} s under "
                f"torque {tau_full[6:].tolist()}"
            )
        self.q, self.v = q, v
        self.time += self.dt
