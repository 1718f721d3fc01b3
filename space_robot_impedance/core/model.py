"""Robot model of a free-floating space robot: URDF loading, the serial chain, state.

Twists and wrenches are in ``world`` coordinates unless a name says otherwise; the
conventions and the conversion to Pinocchio's local free-flyer velocity are in
:mod:`space_robot_impedance.core.frames`.

The robot is held twice as a Pinocchio model, built from one :class:`SerialChain`:

* the *forward chain*, rooted at the base (free-flyer at ``base_link``), the textbook
  model of eqs (5)–(11) of Abiko et al.;
* the *inverted chain*, rooted at the end-effector (free-flyer at ``ee``, joints back to
  the base), the model of eqs (1)–(4). It is a different kinematic tree with the same
  joint angles, not a change of coordinates of the forward model.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .frames import (
    momentum_about_origin,
    root_velocity_from_pinocchio,
    root_velocity_to_pinocchio,
    rotate6,
    rotation_matrix,
)
from .kernels import all_finite


class RobotModelError(ValueError):
    """The URDF does not describe one floating root with a serial chain to the end-effector."""


@dataclass(frozen=True)
class ChainJoint:
    """One revolute joint of a serial chain and the body it carries.

    Attributes:
        name: joint name (as in the URDF).
        placement: fixed pose of the joint frame in the parent joint's frame.
        axis: unit rotation axis in the joint frame; the child frame is
            ``placement * exp(angle * axis)``.
        body_inertia: spatial inertia of the body moved by this joint, in the joint frame.
    """

    name: str
    placement: pin.SE3
    axis: np.ndarray
    body_inertia: pin.Inertia


@dataclass(frozen=True)
class SerialChain:
    """A floating root body followed by revolute joints, ending at a tip frame.

    Attributes:
        root_name: name of the floating root frame (the free-flyer's frame).
        root_inertia: spatial inertia of the root body in the root frame.
        joints: the joints from the root to the tip.
        tip_name: name of the tip frame.
        tip_placement: pose of the tip frame in the last joint's frame.
    """

    root_name: str
    root_inertia: pin.Inertia
    joints: tuple[ChainJoint, ...]
    tip_name: str
    tip_placement: pin.SE3

    def reversed(self) -> SerialChain:
        """The same bodies rooted at the tip: the inverted chain of the paper's §IV-A.

        Joint ``k`` with placement ``M_k`` and axis ``a_k`` gives the child pose
        ``M_k exp(phi_k a_k)``; walking it backwards the parent is at
        ``exp(-phi_k a_k) M_k^-1`` = ``exp(phi_k (-a_k)) M_k^-1``, so the reversed joint
        has axis ``-a_k``, the *same* angle ``phi_k``, and carries body ``k - 1`` at
        ``M_k^-1``. Reversing twice gives the original chain back.
        """
        joints = self.joints
        n = len(joints)
        reversed_joints = []
        for k in range(n - 1, -1, -1):
            placement = (self.tip_placement if k == n - 1 else joints[k + 1].placement).inverse()
            carried = joints[k - 1].body_inertia if k > 0 else self.root_inertia
            reversed_joints.append(
                ChainJoint(
                    name=joints[k].name,
                    placement=placement,
                    axis=-joints[k].axis,
                    body_inertia=joints[k].placement.inverse().act(carried),
                )
            )
        return SerialChain(
            root_name=self.tip_name,
            root_inertia=self.tip_placement.inverse().act(joints[-1].body_inertia),
            joints=tuple(reversed_joints),
            tip_name=self.root_name,
            tip_placement=joints[0].placement.inverse(),
        )

    def build_model(self) -> pin.Model:
        """A zero-gravity Pinocchio model: free-flyer root, one revolute joint per chain joint.

        Frames ``root_name`` and ``tip_name`` are added as operational frames.
        """
        model = pin.Model()
        model.gravity = pin.Motion.Zero()
        parent = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root_joint")
        model.appendBodyToJoint(parent, self.root_inertia, pin.SE3.Identity())
        model.addFrame(
            pin.Frame(self.root_name, parent, pin.SE3.Identity(), pin.FrameType.OP_FRAME)
        )
        for joint in self.joints:
            parent = model.addJoint(
                parent, pin.JointModelRevoluteUnaligned(joint.axis), joint.placement, joint.name
            )
            model.appendBodyToJoint(parent, joint.body_inertia, pin.SE3.Identity())
        model.addFrame(
            pin.Frame(self.tip_name, parent, self.tip_placement, pin.FrameType.OP_FRAME)
        )
        return model


def _unit_quaternion(quaternion: np.ndarray) -> np.ndarray:
    """A new array: ``quaternion`` over its norm; ValueError when that is not a rotation."""
    norm = math.sqrt(float(quaternion @ quaternion))
    if not (math.isfinite(norm) and norm >= 1e-9):
        raise ValueError(f"RobotState.base_orientation is not a rotation: {quaternion}")
    return quaternion / norm


_STATE_FIELDS = (
    "base_position",
    "base_orientation",
    "base_twist",
    "joint_positions",
    "joint_velocities",
)


@dataclass
class RobotState:
    """State of the free-floating robot.

    Attributes:
        base_position: (3,) base origin in ``world`` [m].
        base_orientation: (4,) quaternion (x, y, z, w) of ``base_link`` in ``world``.
        base_twist: (6,) linear velocity of the base origin and angular velocity, both in
            ``world`` [m/s, rad/s].
        joint_positions: (n,) joint angles phi [rad].
        joint_velocities: (n,) joint rates [rad/s].
    """

    base_position: np.ndarray
    base_orientation: np.ndarray
    base_twist: np.ndarray
    joint_positions: np.ndarray
    joint_velocities: np.ndarray

    def __post_init__(self) -> None:
        for name in _STATE_FIELDS:
            setattr(self, name, np.array(getattr(self, name), dtype=float))
        for name, size in (("base_position", 3), ("base_orientation", 4), ("base_twist", 6)):
            if getattr(self, name).shape != (size,):
                raise ValueError(
                    f"RobotState.{name} must have {size} elements, got shape "
                    f"{getattr(self, name).shape}"
                )
        if (
            self.joint_positions.shape != self.joint_velocities.shape
            or self.joint_positions.ndim != 1
        ):
            raise ValueError(
                "RobotState.joint_positions and joint_velocities must be 1-D of equal "
                f"length, got {self.joint_positions.shape} and "
                f"{self.joint_velocities.shape}"
            )
        self.base_orientation = _unit_quaternion(self.base_orientation)

    @classmethod
    def of_fresh_arrays(
        cls,
        base_position: np.ndarray,
        base_orientation: np.ndarray,
        base_twist: np.ndarray,
        joint_positions: np.ndarray,
        joint_velocities: np.ndarray,
    ) -> RobotState:
        """The same state as the constructor's from float arrays of the right shapes that
        no one else writes to (the hot loops' own): their checks and copies skipped, the
        quaternion normalized as there."""
        state = cls.__new__(cls)
        state.base_position, state.base_twist = base_position, base_twist
        state.joint_positions, state.joint_velocities = joint_positions, joint_velocities
        state.base_orientation = _unit_quaternion(base_orientation)
        return state

    def is_finite(self) -> bool:
        return all(
            all_finite(a)
            for a in (
                self.base_position,
                self.base_orientation,
                self.base_twist,
                self.joint_positions,
                self.joint_velocities,
            )
        )

    @property
    def R_world_base(self) -> np.ndarray:
        return rotation_matrix(self.base_orientation)


@dataclass(frozen=True)
class TargetParams:
    """Rigid body held rigidly at the end-effector (the grasped target).

    Attributes:
        mass: [kg], > 0.
        inertia: (3,) principal moments of inertia about the centre of mass [kg m^2].
        grasp_offset: (3,) the target's centre of mass in the ``ee`` frame [m].
        grasp_orientation: (4,) quaternion (x, y, z, w) of the principal axes in ``ee``.
    """

    mass: float
    inertia: tuple[float, float, float]
    grasp_offset: tuple[float, float, float]
    grasp_orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.mass) and self.mass > 0):
            raise ValueError(f"TargetParams.mass must be finite and > 0, got {self.mass!r}")
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (3,) or not np.all(np.isfinite(inertia)) or np.any(inertia <= 0):
            raise ValueError(
                f"TargetParams.inertia must be 3 positive moments, got {self.inertia!r}"
            )
        a, b, c = np.sort(inertia)
        if a + b < c * (1 - 1e-12):
            raise ValueError(
                f"TargetParams.inertia violates the triangle inequality: {self.inertia!r}"
            )
        offset = np.asarray(self.grasp_offset, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise ValueError(
                f"TargetParams.grasp_offset must be 3 finite values, got {self.grasp_offset!r}"
            )
        quat = np.asarray(self.grasp_orientation, dtype=float)
        if quat.shape != (4,) or not np.all(np.isfinite(quat)) or np.linalg.norm(quat) < 1e-9:
            raise ValueError(
                "TargetParams.grasp_orientation must be a quaternion (x, y, z, w), "
                f"got {self.grasp_orientation!r}"
            )

    def inertia_in_ee(self) -> pin.Inertia:
        """Spatial inertia of the target in the ``ee`` frame."""
        quat = pin.Quaternion(np.asarray(self.grasp_orientation, dtype=float))
        quat.normalize()
        ee_target = pin.SE3(quat.toRotationMatrix(), np.asarray(self.grasp_offset, dtype=float))
        principal = pin.Inertia(
            self.mass, np.zeros(3), np.diag(np.asarray(self.inertia, dtype=float))
        )
        return ee_target.act(principal)


# --- URDF --------------------------------------------------------------------------


def _revolute_axis(joint_model: pin.JointModel, name: str) -> np.ndarray:
    if joint_model.nv != 1:
        raise RobotModelError(
            f"joint '{name}' ({joint_model.shortname()}) is not revolute: "
            f"it has {joint_model.nv} degrees of freedom"
        )
    joint_data = joint_model.createData()
    joint_model.calc(joint_data, pin.neutral(_single_joint_model(joint_model)))
    subspace = np.asarray(joint_data.S).reshape(6)
    if np.linalg.norm(subspace[:3]) > 1e-12 or abs(np.linalg.norm(subspace[3:]) - 1.0) > 1e-9:
        raise RobotModelError(
            f"joint '{name}' ({joint_model.shortname()}) is not revolute "
            f"(motion subspace {subspace})"
        )
    return subspace[3:].copy()


def _single_joint_model(joint_model: pin.JointModel) -> pin.Model:
    model = pin.Model()
    model.addJoint(0, joint_model, pin.SE3.Identity(), "j")
    return model


@dataclass
class FreeFloatingRobot:
    """A free-floating robot: a floating base and a serial arm to the end-effector frame.

    Build with :meth:`from_urdf`. Holds the forward-chain model (``model``) and the
    inverted-chain model (``inverted_model``) with their Pinocchio data.

    Attributes:
        chain: the serial chain, base to end-effector.
        joint_names: URDF joint names in chain order.
        position_lower, position_upper, velocity_limit, effort_limit: (n,) URDF limits.
    """

    chain: SerialChain
    position_lower: np.ndarray
    position_upper: np.ndarray
    velocity_limit: np.ndarray
    effort_limit: np.ndarray
    model: pin.Model = field(init=False)
    data: pin.Data = field(init=False)
    inverted_model: pin.Model = field(init=False)
    inverted_data: pin.Data = field(init=False)

    def __post_init__(self) -> None:
        self.model = self.chain.build_model()
        self.data = self.model.createData()
        self.inverted_model = self.chain.reversed().build_model()
        self.inverted_data = self.inverted_model.createData()
        self.ee_frame_id = self.model.getFrameId(self.chain.tip_name)
        self.base_frame_id = self.inverted_model.getFrameId(self.chain.root_name)
        #: relative_kinematics' (q, v, a) with the base at the world origin and at rest; each
        #: call writes the arm's part (Pinocchio copies them: nothing keeps a reference)
        self.relative_coordinates = (
            pin.neutral(self.model),
            np.zeros(self.model.nv),
            np.zeros(self.model.nv),
        )

    @property
    def n_joints(self) -> int:
        return len(self.chain.joints)

    @property
    def joint_names(self) -> list[str]:
        return [joint.name for joint in self.chain.joints]

    @property
    def base_link(self) -> str:
        return self.chain.root_name

    @property
    def ee_frame(self) -> str:
        return self.chain.tip_name

    @property
    def mass(self) -> float:
        return float(sum(inertia.mass for inertia in self.model.inertias))

    @classmethod
    def from_urdf(cls, path: str | os.PathLike, ee_frame: str = "ee") -> FreeFloatingRobot:
        """Load a URDF with one floating root and a serial revolute chain to ``ee_frame``.

        Links fixed to a moving body (such as a massless ``ee`` link) are merged into that
        body, as Pinocchio does. Raises FileNotFoundError for a missing file and
        RobotModelError for a branching chain, a missing end-effector frame, a joint that
        is not revolute, or a body without mass.
        """
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"URDF not found: {path}")
        try:
            urdf_model = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
        except (RuntimeError, ValueError) as error:
            raise RobotModelError(f"cannot parse URDF {path}: {error}") from error
        if not urdf_model.existFrame(ee_frame):
            raise RobotModelError(
                f"URDF {path} has no frame '{ee_frame}' (ee_frame); frames: "
                f"{[f.name for f in urdf_model.frames][1:]}"
            )
        ee = urdf_model.frames[urdf_model.getFrameId(ee_frame)]
        n_bodies = urdf_model.njoints - 1
        for joint_id in range(2, urdf_model.njoints):
            if urdf_model.parents[joint_id] != joint_id - 1:
                raise RobotModelError(
                    f"URDF {path} is not a serial chain: joint '{urdf_model.names[joint_id]}' "
                    f"branches from '{urdf_model.names[urdf_model.parents[joint_id]]}'"
                )
        if ee.parentJoint != urdf_model.njoints - 1:
            raise RobotModelError(
                f"frame '{ee_frame}' is on joint '{urdf_model.names[ee.parentJoint]}', not at "
                f"the tip of the chain ('{urdf_model.names[urdf_model.njoints - 1]}')"
            )
        if n_bodies < 2:
            raise RobotModelError(f"URDF {path} has no joints between the root and '{ee_frame}'")
        for joint_id in range(1, urdf_model.njoints):
            if not urdf_model.inertias[joint_id].mass > 0:
                raise RobotModelError(
                    f"body moved by '{urdf_model.names[joint_id]}' has zero mass in {path}"
                )
        root_name = next(
            f.name
            for f in urdf_model.frames
            if f.type == pin.FrameType.BODY and f.parentJoint == 1
        )
        joints = []
        for joint_id in range(2, urdf_model.njoints):
            name = urdf_model.names[joint_id]
            joints.append(
                ChainJoint(
                    name=name,
                    placement=urdf_model.jointPlacements[joint_id].copy(),
                    axis=_revolute_axis(urdf_model.joints[joint_id], name),
                    body_inertia=urdf_model.inertias[joint_id].copy(),
                )
            )
        chain = SerialChain(
            root_name=root_name,
            root_inertia=urdf_model.inertias[1].copy(),
            joints=tuple(joints),
            tip_name=ee_frame,
            tip_placement=ee.placement.copy(),
        )
        idx_q = [urdf_model.joints[j].idx_q for j in range(2, urdf_model.njoints)]
        idx_v = [urdf_model.joints[j].idx_v for j in range(2, urdf_model.njoints)]
        continuous = [urdf_model.joints[j].nq == 2 for j in range(2, urdf_model.njoints)]
        lower = np.where(continuous, -np.inf, urdf_model.lowerPositionLimit[idx_q])
        upper = np.where(continuous, np.inf, urdf_model.upperPositionLimit[idx_q])
        return cls(
            chain=chain,
            position_lower=lower,
            position_upper=upper,
            velocity_limit=np.array(urdf_model.velocityLimit[idx_v]),
            effort_limit=np.array(urdf_model.effortLimit[idx_v]),
        )

    # --- configuration and velocity of both models ---------------------------------

    def q_forward(self, state: RobotState) -> np.ndarray:
        return np.concatenate([state.base_position, state.base_orientation, state.joint_positions])

    def v_forward(self, state: RobotState) -> np.ndarray:
        return root_velocity_to_pinocchio(
            state.R_world_base, state.base_twist, state.joint_velocities
        )

    def state_from_forward(self, q: np.ndarray, v: np.ndarray) -> RobotState:
        q = np.array(q, dtype=float)  # the state's own: its fields are views of it
        R = pin.Quaternion(q[3:7]).normalized().toRotationMatrix()
        twist, rates = root_velocity_from_pinocchio(R, v)
        return RobotState.of_fresh_arrays(q[:3], q[3:7], twist, q[7:], rates)

    def ee_placement(self, state: RobotState) -> pin.SE3:
        """Pose of the end-effector frame in ``world``."""
        pin.framesForwardKinematics(self.model, self.data, self.q_forward(state))
        return self.data.oMf[self.ee_frame_id].copy()

    def ee_pose_twist(self, state: RobotState) -> tuple[pin.SE3, np.ndarray]:
        """End-effector pose in ``world`` and twist x_e_dot (origin velocity, angular
        velocity) in ``world``, from one forward-kinematics pass."""
        placement, twist = self.ee_placement_twist(state)
        return pin.SE3(placement), twist

    def ee_placement_twist(self, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`ee_pose_twist` with the pose as a (4, 4) homogeneous matrix."""
        pin.forwardKinematics(self.model, self.data, self.q_forward(state), self.v_forward(state))
        placement = pin.updateFramePlacement(self.model, self.data, self.ee_frame_id).homogeneous
        twist = pin.getFrameVelocity(
            self.model, self.data, self.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
        ).vector
        return placement, twist.copy()

    def ee_twist(self, state: RobotState) -> np.ndarray:
        """End-effector twist x_e_dot (origin velocity, angular velocity) in ``world``."""
        return self.ee_pose_twist(state)[1]

    def wrench_in_world(self, state: RobotState, wrench_ee: np.ndarray) -> np.ndarray:
        """A wrench on the end-effector from the sensor frame (``ee`` axes, about its origin)
        to ``world`` axes (same point), with the end-effector orientation at ``state``."""
        return rotate6(self.ee_placement(state).rotation, np.asarray(wrench_ee, dtype=float))

    def inverted_configuration(
        self, state: RobotState
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, pin.SE3]:
        """(q, v) of the inverted-chain model (free-flyer at ``ee``, joints tip to base), and
        the end-effector twist in ``world`` and pose, from one forward-kinematics pass."""
        oMe, twist = self.ee_pose_twist(state)
        quat = pin.Quaternion(oMe.rotation).coeffs()
        q = np.concatenate([oMe.translation, quat, state.joint_positions[::-1]])
        v = np.concatenate([rotate6(oMe.rotation.T, twist), state.joint_velocities[::-1]])
        return q, v, twist, oMe


class Compound:
    """The robot's forward-chain model with a rigid ``target`` welded to the end-effector.

    Used by the plant (true target) and by the planner (estimated target). Attributes:
    ``model``/``data`` (Pinocchio), ``ee_joint`` (joint carrying the end-effector),
    ``joint_ee`` (pose of ``ee`` in that joint's frame), ``target_inertia`` (in that joint's
    frame), ``ee_frame_id``, ``target_frame_id`` (the target's principal frame).
    """

    def __init__(self, robot: FreeFloatingRobot, target: TargetParams) -> None:
        self.robot, self.target = robot, target
        self.model = robot.chain.build_model()
        ee = self.model.frames[self.model.getFrameId(robot.ee_frame)]
        self.ee_joint, self.joint_ee = ee.parentJoint, ee.placement.copy()
        self.target_inertia = self.joint_ee.act(target.inertia_in_ee())
        self.model.appendBodyToJoint(self.ee_joint, self.target_inertia, pin.SE3.Identity())
        quat = pin.Quaternion(np.asarray(target.grasp_orientation, dtype=float)).normalized()
        self.target_frame_id = self.model.addFrame(
            pin.Frame(
                "target",
                self.ee_joint,
                self.joint_ee
                * pin.SE3(quat.toRotationMatrix(), np.asarray(target.grasp_offset, float)),
                pin.FrameType.OP_FRAME,
            )
        )
        self.ee_frame_id = self.model.getFrameId(robot.ee_frame)
        self.data = self.model.createData()

    def target_wrench_on_ee(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, frame: str = "world"
    ) -> np.ndarray:
        """Wrench the target exerts on the end-effector at (q, v, a) (Pinocchio coordinates):
        (force, torque about the ``ee`` origin) in ``world`` axes, or ``ee`` axes.

        It is minus the target's Newton–Euler wrench ``Y a + v x* (Y v)``, i.e. minus the
        rate of the target's momentum.
        """
        pin.forwardKinematics(self.model, self.data, q, v, a)
        v_joint, a_joint = self.data.v[self.ee_joint], self.data.a[self.ee_joint]
        on_target = self.target_inertia * a_joint + v_joint.cross(self.target_inertia * v_joint)
        on_ee = self.joint_ee.actInv(-on_target)  # ee axes, about the ee origin
        if frame == "ee":
            return on_ee.vector.copy()
        if frame != "world":
            raise ValueError(f"frame must be 'world' or 'ee', got {frame!r}")
        R_world_ee = (self.data.oMi[self.ee_joint] * self.joint_ee).rotation
        return rotate6(R_world_ee, on_ee.vector)

    def momentum(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Total (linear momentum, angular momentum about the ``world`` origin) in ``world``."""
        h_com = pin.computeCentroidalMomentum(self.model, self.data, q, v)
        return momentum_about_origin(self.data.com[0], h_com.linear, h_com.angular)

    def target_pose_twist(self, q: np.ndarray, v: np.ndarray) -> tuple[pin.SE3, np.ndarray]:
        """Pose of the target's principal frame in ``world`` and its twist (centre-of-mass
        velocity, angular velocity) in ``world``."""
        pin.forwardKinematics(self.model, self.data, q, v)
        pin.updateFramePlacement(self.model, self.data, self.target_frame_id)
        twist = pin.getFrameVelocity(
            self.model, self.data, self.target_frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        return self.data.oMf[self.target_frame_id].copy(), twist.vector.copy()
