"""The nodes' per-step inputs from their serialized bytes (their subscriptions are ``raw``):
the controller's joint state, base odometry and wrench, the simulator's command.

A message laid out as the simulator's (:mod:`.templates`: same frame ids, joint names in the
same order, same array lengths, zero padding) is read at the template's offsets; any other
publisher's (rclpy's serializer leaves other bytes in the padding) is deserialized and
converted field by field (:mod:`.conversions`), with the same checks. Both give the same
numbers (``test/test_templates.py``). Taking bytes and reading them costs the
controller about 60 µs less per message than taking a message object (rclpy's conversion to
Python), three times per step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..protocol import templates
from . import conversions as conv


class Joints(NamedTuple):
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray | None  # an empty JointState.effort (a driver without torques)


class Base(NamedTuple):
    position: np.ndarray
    orientation: np.ndarray  # x, y, z, w
    twist: np.ndarray  # in the base frame (REP 105)


class Wrench(NamedTuple):
    frame: str
    wrench: np.ndarray  # force, torque


class InputReader:
    """``joints(raw)``, ``base(raw)``, ``wrench(raw)`` -> (stamp in ns, the fields).

    Args:
        joint_names: the robot's joints, in the order the fields are returned.
        world_frame, base_link, ee_frame: the frames of the simulator's messages.
    """

    def __init__(
        self, joint_names: Sequence[str], world_frame: str, base_link: str, ee_frame: str
    ) -> None:
        self.joint_names = list(joint_names)
        self.ee_frame = ee_frame
        self._joints = templates.joint_state_template(self.joint_names)
        self._base = templates.odometry_template(world_frame, base_link)
        self._wrench = templates.wrench_template(ee_frame)

    def joints(self, raw: bytes) -> tuple[int, Joints]:
        """MessageError if a joint or a position/velocity is missing."""
        fast = self._joints.read(raw)
        if fast is not None:
            ns, blocks = fast
            return ns, Joints(blocks["position"], blocks["velocity"], blocks["effort"])
        msg = deserialize_message(raw, JointState)
        return conv.nanoseconds(msg.header.stamp), Joints(
            *conv.joints_from_message(msg, self.joint_names)
        )

    def base(self, raw: bytes) -> tuple[int, Base]:
        fast = self._base.read(raw)
        if fast is not None:
            ns, blocks = fast
            return ns, Base(blocks["pose"][:3], blocks["pose"][3:], blocks["twist"])
        msg = deserialize_message(raw, Odometry)
        return conv.nanoseconds(msg.header.stamp), Base(*conv.base_from_message(msg))

    def wrench(self, raw: bytes) -> tuple[int, Wrench]:
        fast = self._wrench.read(raw)
        if fast is not None:
            ns, blocks = fast
            return ns, Wrench(self.ee_frame, blocks["wrench"])
        msg = deserialize_message(raw, WrenchStamped)
        return conv.nanoseconds(msg.header.stamp), Wrench(
            msg.header.frame_id, conv.wrench_from_message(msg.wrench)
        )


class CommandReader:
    """``read(raw)`` -> (torques, the stamp answered or None) of a command: our controller's
    (:func:`.templates.command_template`) at the template's offsets, any other deserialized
    (untagged ros2_control commands, another length, another serializer's padding)."""

    def __init__(self, n_joints: int) -> None:
        self._template = templates.command_template(n_joints)

    def read(self, raw: bytes) -> tuple[np.ndarray, int | None]:
        tagged = self._template.read(raw)
        if tagged is not None:
            answers_ns, blocks = tagged
            return blocks["data"], answers_ns
        return conv.parse_command(deserialize_message(raw, Float64MultiArray))
