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


@kernel
def _maximum(a: float, b: float) -> float:
    """numpy.maximum of two numbers: a NaN propagates, and maximum(-0.0, 0.0) is -0.0."""
    return a if (a >= b or a != a) else b


@kernel
def _sign(x: float) -> float:
    """numpy.sign of a number (0 for 0, NaN for NaN)."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else x)


@kernel
def _smooth_depth(depth: float) -> float:
    """max(depth, 0) with a continuous slope at contact, x^2 / (x + STOP_ONSET): a kink
    would cost RK4 its order at every touch."""
    x = _maximum(depth, 0.0)
    return x * x / (x + STOP_ONSET)


@kernel
def _limited_torque(
    phi: np.ndarray,
    rate: np.ndarray,
    tau: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    limit: np.ndarray,
    drive_damping: float,
    stop_stiffness: float,
    stop_damping: float,
) -> np.ndarray:
    """Pinocchio's generalized force of :meth:`FreeFloatingPlant.joint_torque` with the limits
    on (see :class:`JointLimits`), joint by joint with numpy's operations: zero on the base;
    the command through the drive's torque-speed curve (it falls to zero over the last 10 %
    below the speed limit for a command that pushes the joint further; beyond the limit a
    viscous brake) plus the Hunt-Crossley end stops (they push out, never pull, continuous
    at the contact)."""
    n = len(phi)
    out = np.zeros(6 + n)
    for i in range(n):
        speed = abs(rate[i])
        available = (limit[i] - speed) / (0.1 * limit[i])
        if available < 0.0:  # numpy.clip to [0, 1]: a NaN stays
            available = 0.0
        elif available > 1.0:
            available = 1.0
        brake = drive_damping * _maximum(speed - limit[i], 0.0) * _sign(rate[i])
        pushing = _sign(tau[i]) == _sign(rate[i])
        drive = (tau[i] * available if pushing else tau[i]) - brake
        into_lower = _smooth_depth(lower[i] - phi[i])
        into_upper = _smooth_depth(phi[i] - upper[i])
        stop = _maximum(stop_stiffness * into_lower - stop_damping * into_lower * rate[i], 0.0)
        stop -= _maximum(stop_stiffness * into_upper + stop_damping * into_upper * rate[i], 0.0)
        out[6 + i] = drive + stop
    return out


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


def _commanded_force(tau: np.ndarray) -> np.ndarray:
    """Pinocchio's generalized force of the commanded joint torques alone (zero on the base)."""
    return np.concatenate([np.zeros(6), tau])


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
        enabled: False = no limits (the paper's idealization).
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
            self.joint_torque(self.q, self.v, tau)
            if self._in_limit_zone()
            else _commanded_force(tau),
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
            force = _commanded_force(tau)  # the limits' torques are zero here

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
        tau = np.asarray(tau, dtype=float)
        if not self.limits.enabled:
            return _commanded_force(tau)
        robot, limits = self.robot, self.limits
        return _limited_torque(
            q[7:],
            v[6:],
            tau,
            robot.position_lower,
            robot.position_upper,
            robot.velocity_limit,
            limits.drive_damping,
            limits.stop_stiffness,
            limits.stop_damping,
        )

    def _in_limit_zone(self) -> bool:
        """A joint is on or within two steps of an end stop, or above 85 % of its speed limit:
        only there do the limits' torques act (and need substeps)."""
        if not self.limits.enabled:
            return False
        return _near_a_limit(self.q[7:], self.v[6:], *self._zone_limits, 2.0 * self.dt)

    def _count_limit_events(self) -> None:
        """Called only in the limit zone, which every event lies in."""
        phi, rate, robot = self.q[7:], self.v[6:], self.robot
        if ((phi < robot.position_lower) | (phi > robot.position_upper)).any():
            self.stop_contacts += 1
        if (np.abs(rate) > robot.velocity_limit * (1 + 1e-9)).any():
            self.speed_limit_events += 1
