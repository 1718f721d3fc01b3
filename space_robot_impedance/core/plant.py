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

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .frames import root_acceleration_from_pinocchio
from .integration import rkmk4_step
from .kernels import all_finite, kernel
from .model import Compound, FreeFloatingRobot, RobotState, TargetParams

LIMIT_SUBSTEPS = 32
STOP_ONSET = 1e-3  # rad: the end stop's stiffness builds up over this depth


def _smooth_depth(depth: np.ndarray) -> np.ndarray:
    """max(depth, 0) with a continuous slope at contact, x^2 / (x + STOP_ONSET): a kink
    would cost RK4 its order at every touch."""
    x = np.maximum(depth, 0.0)
    return x * x / (x + STOP_ONSET)


@kernel
def _near_a_limit(
    phi: np.ndarray,
    rate: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    fast: np.ndarray,
    reach_per_rate: float,
) -> bool:
    """Some joint is within the distance its rate covers in ``reach_per_rate`` seconds
    (+1e-9) of a position limit, or faster than ``fast``."""
    for i in range(len(phi)):
        reach = abs(rate[i]) * reach_per_rate + 1e-9
        if phi[i] > upper[i] - reach or phi[i] < lower[i] + reach or abs(rate[i]) > fast[i]:
            return True
    return False


class PlantDiverged(ArithmeticError):
    """The state became non-finite, or the integrator failed; the plant keeps the last
    finite state (``time`` included), so it can be inspected or reset."""


@dataclass(frozen=True)
class JointLimits:
    """The arm's limits as the plant enforces them (docs/design.md, "Joint limits").

    Position: a stiff end stop beyond each URDF position limit (Hunt-Crossley), a joint
    torque ``stop_stiffness * depth + stop_damping * depth * rate into the stop`` that pushes
    out and never pulls; a joint torque is internal, so total momentum stays conserved.
    Velocity: the drive's torque-speed curve: a command that pushes a joint further falls
    to zero over the last 10 % below its URDF velocity limit, and beyond the limit a viscous
    brake ``drive_damping * excess`` acts (the back-EMF limit of a real joint drive). Both
    are continuous, so RK4 keeps its accuracy through them.

    Attributes:
        stop_stiffness [N m/rad], stop_damping [N m s/rad^2], drive_damping [N m s/rad].
        enabled: False = no limits (the round-1 plant, for the paper's idealization).
    """

    stop_stiffness: float = 2000.0
    stop_damping: float = 2000.0
    drive_damping: float = 50.0
    enabled: bool = True


class FreeFloatingPlant:
    """The chaser of ``robot`` with ``target`` welded to its end-effector.

    Args:
        robot: the chaser (its forward-chain model is copied; the target is added to the
            body that carries the end-effector frame).
        target: true parameters of the grasped body.
        dt: integration step [s].
        limits: how the URDF joint limits are enforced.

    ``stop_contacts`` and ``speed_limit_events`` count the steps that began with a joint
    beyond its position or velocity limit.
    """

    def __init__(
        self,
        robot: FreeFloatingRobot,
        target: TargetParams,
        dt: float = 1e-3,
        limits: JointLimits | None = None,
    ) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        self.robot, self.target, self.dt = robot, target, float(dt)
        self.limits = JointLimits() if limits is None else limits
        self._zone_limits = (
            robot.position_lower.copy(),
            robot.position_upper.copy(),
            0.85 * robot.velocity_limit,
        )
        self.stop_contacts = self.speed_limit_events = 0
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
        return bool(np.isfinite(self.q).all() and np.isfinite(self.v).all())

    # --- dynamics -----------------------------------------------------------------

    def _aba(self, tau: np.ndarray) -> np.ndarray:
        tau = np.asarray(tau, dtype=float)
        return pin.aba(
            self.model,
            self.data,
            self.q,
            self.v,
            self._generalized_force(self.q, self.v, tau, self._in_limit_zone()),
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
        """Advance by ``dt`` with the joint torques ``tau`` held constant (the drive and the
        end stops act on top of them, see :class:`JointLimits`). While a joint is on or may
        reach an end stop, or is in the drive's speed-limit zone, the step is taken in
        ``LIMIT_SUBSTEPS`` RK4 substeps: those torques are stiff at 1 ms. A step that starts
        clear of every limit zone (by the distance its rates cover in two steps, and below
        85 % of the speed limits) is integrated with the commanded torque alone: the
        limits' torques are zero there.

        Raises PlantDiverged, leaving the state as it was, if the step fails or its result
        is not finite.
        """
        tau = np.asarray(tau, dtype=float)
        in_zone = self._in_limit_zone()
        if in_zone:
            self._count_limit_events()
        substeps = LIMIT_SUBSTEPS if in_zone else 1
        h = self.dt / substeps
        q, v = self.q, self.v
        model, data = self.model, self.data
        if in_zone:

            def acceleration(q: np.ndarray, v: np.ndarray, _: float) -> np.ndarray:
                return pin.aba(model, data, q, v, self.joint_torque(q, v, tau))

        else:
            force = np.concatenate([np.zeros(6), tau])  # the limits' torques are zero here

            def acceleration(q: np.ndarray, v: np.ndarray, _: float) -> np.ndarray:
                return pin.aba(model, data, q, v, force)

        try:
            for _ in range(substeps):
                q, v = rkmk4_step(model, q, v, acceleration, h)
        except (np.linalg.LinAlgError, ArithmeticError, RuntimeError, ValueError) as error:
            raise PlantDiverged(
                f"the integrator failed at t = {self.time:.6f} s under torque "
                f"{tau.tolist()}: {type(error).__name__}: {error}"
            ) from error
        if not (all_finite(q) and all_finite(v)):
            raise PlantDiverged(
                f"the state became non-finite at t = {self.time:.6f} s under torque {tau.tolist()}"
            )
        self.q, self.v = q, v
        self.time += self.dt

    def joint_torque(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Pinocchio's generalized force: zero on the base, on the joints the commanded torque
        through the drive's speed limit plus the end-stop torques (:class:`JointLimits`)."""
        out = np.zeros(self.model.nv)
        if not self.limits.enabled:
            out[6:] = tau
            return out
        robot, limits = self.robot, self.limits
        phi, rate = q[7:], v[6:]
        # the drive's torque-speed curve: the command that pushes a joint further falls
        # to zero over the last 10 % below the speed limit; beyond it a viscous brake
        speed, limit = np.abs(rate), robot.velocity_limit
        pushing = np.sign(tau) == np.sign(rate)
        available = np.clip((limit - speed) / (0.1 * limit), 0.0, 1.0)
        brake = limits.drive_damping * np.maximum(speed - limit, 0.0) * np.sign(rate)
        drive = np.where(pushing, tau * available, tau) - brake
        # Hunt-Crossley end stop: pushes out, never pulls, continuous at the contact
        into_lower = _smooth_depth(robot.position_lower - phi)
        into_upper = _smooth_depth(phi - robot.position_upper)
        k, c = limits.stop_stiffness, limits.stop_damping
        stop = np.maximum(k * into_lower - c * into_lower * rate, 0.0)
        stop -= np.maximum(k * into_upper + c * into_upper * rate, 0.0)
        out[6:] = drive + stop
        return out

    def _in_limit_zone(self) -> bool:
        """A joint is on or within two steps of an end stop, or above 85 % of its speed limit:
        only there do the limits' torques act (and need substeps)."""
        if not self.limits.enabled:
            return False
        return _near_a_limit(self.q[7:], self.v[6:], *self._zone_limits, 2.0 * self.dt)

    def _generalized_force(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, in_zone: bool
    ) -> np.ndarray:
        if in_zone:
            return self.joint_torque(q, v, tau)
        return np.concatenate([np.zeros(6), tau])

    def _count_limit_events(self) -> None:
        """Called only in the limit zone, which every event lies in."""
        phi, rate, robot = self.q[7:], self.v[6:], self.robot
        if np.any((phi < robot.position_lower) | (phi > robot.position_upper)):
            self.stop_contacts += 1
        if np.any(np.abs(rate) > robot.velocity_limit * (1 + 1e-9)):
            self.speed_limit_events += 1
