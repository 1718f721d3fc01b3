"""Messages <-> numpy, the one place where ROS conventions meet the core's.

* ``nav_msgs/Odometry``: pose of ``child_frame_id`` in ``header.frame_id``; twist in the
  *child* frame (REP 105), linear part = velocity of the child's origin.
* ``geometry_msgs/WrenchStamped`` on ``/ft_sensor/wrench``: in frame ``ee``, about its origin.
* ``std_msgs/Float64MultiArray`` on ``/effort_controller/commands``: joint torques in
  ``/joint_states`` order (ros2_control's effort-group convention), tagged with the stamp
  of the state they answer (:mod:`space_robot_impedance.protocol`).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Time
from geometry_msgs.msg import (
    InertiaStamped,
    Pose,
    PoseStamped,
    TransformStamped,
    Twist,
    TwistStamped,
    Wrench,
    WrenchStamped,
)
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Float64MultiArray, MultiArrayDimension
from visualization_msgs.msg import Marker, MarkerArray

from ..core.frames import rotate6, twist_from_child
from ..core.model import RobotState
from ..core.visual import BodyShape
from ..protocol.stamps import (
    command_label,
    parse_command_tag,
    split_ns,
    stamp_label,
    stamp_ns,
)


class MessageError(ValueError):
    """A message is incomplete or inconsistent; the text names the field."""


def stamp(ns: int) -> Time:
    sec, nanosec = split_ns(ns)
    return Time(sec=sec, nanosec=nanosec)


nanoseconds = stamp_ns


# --- commands ----------------------------------------------------------------------


def command_message(tau: np.ndarray, answers_ns: int | None = None) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.data = [float(x) for x in tau]
    if answers_ns is not None:
        msg.layout.dim = [
            MultiArrayDimension(label=command_label(answers_ns), size=len(tau), stride=len(tau))
        ]
    return msg


def parse_command(msg: Float64MultiArray) -> tuple[np.ndarray, int | None]:
    """(torques, stamp in ns of the state answered or None if untagged)."""
    return np.asarray(msg.data, dtype=float), parse_command_tag(
        dim.label for dim in msg.layout.dim
    )


# --- the identified body ---------------------------------------------------------

#: the order of the covariance's rows and columns: Pinocchio's dynamic parameters
DYNAMIC_PARAMETERS = "m,mcx,mcy,mcz,Ixx,Ixy,Iyy,Ixz,Iyz,Izz"


def inertia_stamped_message(ns: int, frame: str, inertia: pin.Inertia) -> InertiaStamped:
    """geometry_msgs/InertiaStamped of a body in ``frame``: mass, centre of mass, and the
    inertia about the centre of mass in ``frame``'s axes (the URDF's convention)."""
    msg = _header(InertiaStamped(), ns, frame)
    body = msg.inertia
    body.m = float(inertia.mass)
    body.com.x, body.com.y, body.com.z = (float(x) for x in inertia.lever)
    about_com = inertia.inertia
    body.ixx, body.ixy, body.ixz = (float(x) for x in about_com[0])
    body.iyy, body.iyz, body.izz = (float(x) for x in about_com[1:, 1:][np.triu_indices(2)])
    return msg


def covariance_message(ns: int, covariance: np.ndarray) -> Float64MultiArray:
    """The estimate's (10, 10) covariance, row-major, stamped in its first layout label."""
    msg = Float64MultiArray()
    msg.data = [float(x) for x in np.asarray(covariance).ravel()]
    msg.layout.dim = [
        MultiArrayDimension(label=stamp_label(ns), size=10, stride=100),
        MultiArrayDimension(label=DYNAMIC_PARAMETERS, size=10, stride=10),
    ]
    return msg


# --- poses, twists, wrenches -------------------------------------------------------


def pose_message(placement: pin.SE3) -> Pose:
    pose = Pose()
    px, py, pz, x, y, z, w = (float(v) for v in pin.SE3ToXYZQUAT(placement))
    pose.position.x, pose.position.y, pose.position.z = px, py, pz
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = x, y, z, w
    return pose


def pose_from_message(pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """(position, quaternion x, y, z, w)."""
    p, o = pose.position, pose.orientation
    return np.array([p.x, p.y, p.z]), np.array([o.x, o.y, o.z, o.w])


def _set_pair(first, second, values: np.ndarray) -> None:
    first.x, first.y, first.z = (float(x) for x in values[:3])
    second.x, second.y, second.z = (float(x) for x in values[3:])


def _get_pair(first, second) -> np.ndarray:
    return np.array([first.x, first.y, first.z, second.x, second.y, second.z])


def twist_message(twist: np.ndarray) -> Twist:
    msg = Twist()
    _set_pair(msg.linear, msg.angular, twist)
    return msg


def twist_from_message(msg: Twist) -> np.ndarray:
    return _get_pair(msg.linear, msg.angular)


def wrench_message(wrench: np.ndarray) -> Wrench:
    msg = Wrench()
    _set_pair(msg.force, msg.torque, wrench)
    return msg


def wrench_from_message(msg: Wrench) -> np.ndarray:
    return _get_pair(msg.force, msg.torque)


def _header(msg, ns: int, frame: str):
    msg.header.stamp, msg.header.frame_id = stamp(ns), frame
    return msg


def wrench_stamped_message(ns: int, frame: str, wrench: np.ndarray) -> WrenchStamped:
    msg = _header(WrenchStamped(), ns, frame)
    msg.wrench = wrench_message(wrench)
    return msg


def twist_stamped_message(ns: int, frame: str, twist: np.ndarray) -> TwistStamped:
    msg = _header(TwistStamped(), ns, frame)
    msg.twist = twist_message(twist)
    return msg


def pose_stamped_message(ns: int, frame: str, placement: pin.SE3) -> PoseStamped:
    msg = _header(PoseStamped(), ns, frame)
    msg.pose = pose_message(placement)
    return msg


def odometry_message(
    ns: int, frame: str, child: str, placement: pin.SE3, twist_world: np.ndarray
) -> Odometry:
    """Odometry of ``child`` (:func:`odometry_fields`)."""
    msg = _header(Odometry(), ns, frame)
    msg.child_frame_id = child
    msg.pose.pose = pose_message(placement)
    msg.twist.twist = twist_message(odometry_fields(placement, twist_world)[1])
    return msg


def odometry_fields(placement: pin.SE3, twist_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pose: position and quaternion x, y, z, w; twist: the world twist rotated into the
    child frame, REP 105) of an Odometry, as :func:`odometry_message` and the simulator's
    template (:mod:`.templates`) write them."""
    return pin.SE3ToXYZQUAT(placement), rotate6(placement.rotation.T, twist_world)


def transform_from_odometry(odometry: Odometry) -> TransformStamped:
    """The odometry's pose as the transform frame_id -> child_frame_id, same stamp (/tf)."""
    msg = TransformStamped()
    msg.header = odometry.header
    msg.child_frame_id = odometry.child_frame_id
    p, q = odometry.pose.pose.position, odometry.pose.pose.orientation
    msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z = (
        p.x,
        p.y,
        p.z,
    )
    msg.transform.rotation = q
    return msg


#: RGBA of each drawn body
COLORS = {
    "base": (0.6, 0.65, 0.75, 0.9),
    "arm": (0.2, 0.3, 0.9, 1.0),
    "target": (0.85, 0.45, 0.1, 0.8),
}


def marker_array_message(ns: int, frame: str, shapes: list[BodyShape]) -> MarkerArray:
    """One marker per body (id in order, namespace = the body's name), replacing the last."""
    out = MarkerArray()
    for index, shape in enumerate(shapes):
        marker = _header(Marker(), ns, frame)
        marker.ns, marker.id, marker.action = shape.name, index, Marker.ADD
        marker.pose = pose_message(shape.pose)
        r, g, b, a = COLORS.get(shape.name, (1.0, 1.0, 1.0, 1.0))
        marker.color = ColorRGBA(r=r, g=g, b=b, a=a)
        if shape.kind == "box":
            marker.type = Marker.CUBE
            marker.scale.x, marker.scale.y, marker.scale.z = (float(v) for v in shape.size)
        else:
            marker.type = Marker.LINE_STRIP
            marker.scale.x = 0.05  # line width [m]
            for point in shape.points:
                marker.points.append(pose_message(pin.SE3(np.eye(3), point)).position)
        out.markers.append(marker)
    return out


# --- the robot state ---------------------------------------------------------------


def joint_state_message(
    ns: int, names: list[str], positions: np.ndarray, velocities: np.ndarray, efforts: np.ndarray
) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp(ns)
    msg.name = list(names)
    msg.position = [float(x) for x in positions]
    msg.velocity = [float(x) for x in velocities]
    msg.effort = [float(x) for x in efforts]
    return msg


def joints_from_message(
    msg: JointState, names: list[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(positions, velocities, efforts or None) in the order of ``names``, whatever the
    message's order; MessageError if a name or a position/velocity is missing. ``effort``
    is optional in a JointState: None when it is empty."""
    if sorted(msg.name) != sorted(names):
        raise MessageError(f"JointState.name is {list(msg.name)}, expected the joints {names}")
    fields = ("position", "velocity") + (("effort",) if len(msg.effort) else ())
    for field in fields:
        if len(getattr(msg, field)) != len(msg.name):
            raise MessageError(
                f"JointState.{field} has {len(getattr(msg, field))} values for "
                f"{len(msg.name)} joints"
            )
    order = [list(msg.name).index(name) for name in names]
    positions, velocities = (np.asarray(getattr(msg, f), dtype=float)[order] for f in fields[:2])
    efforts = np.asarray(msg.effort, dtype=float)[order] if len(fields) == 3 else None
    return positions, velocities, efforts


def base_from_message(msg: Odometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position, quaternion x, y, z, w, twist in the child frame) of an Odometry."""
    position, orientation = pose_from_message(msg.pose.pose)
    return position, orientation, twist_from_message(msg.twist.twist)


def check_unit_quaternion(orientation: np.ndarray) -> None:
    """MessageError if the odometry's orientation is not a unit quaternion (to 1e-3)."""
    norm = math.sqrt(float(orientation @ orientation))  # np.linalg.norm's value
    if not abs(norm - 1.0) <= 1e-3:
        raise MessageError(
            f"Odometry.pose.pose.orientation {orientation.tolist()} is not a unit "
            f"quaternion (norm {norm:.6g})"
        )


def robot_state(
    positions: np.ndarray,
    velocities: np.ndarray,
    base_position: np.ndarray,
    base_orientation: np.ndarray,
    base_twist_child: np.ndarray,
) -> RobotState:
    """The state from the joints and the base odometry's fields (twist in the base frame,
    REP 105); MessageError if the orientation is not a unit quaternion (to 1e-3)."""
    check_unit_quaternion(base_orientation)
    return RobotState(
        base_position,
        base_orientation,
        twist_from_child(base_orientation, base_twist_child),
        positions,
        velocities,
    )


def robot_state_from_messages(joints: JointState, base: Odometry, names: list[str]) -> RobotState:
    positions, velocities, _ = joints_from_message(joints, names)
    return robot_state(positions, velocities, *base_from_message(base))
