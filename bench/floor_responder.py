"""The lock-step floor: a node in the controller's place that answers each complete state
(joint state, base odometry and wrist wrench of one stamp, taken as bytes) with zero torque,
at once — DDS, the executor and the simulator, without the controller's work.

    python bench/floor_responder.py --ros-args ...   (bench_dds.py --floor starts it)
"""

from __future__ import annotations

import collections
import struct
import sys

import numpy as np
import rclpy
from rclpy.node import Node

from space_robot_impedance import topics
from space_robot_impedance.protocol import NS_PER_S, templates
from space_robot_impedance.ros.node_main import spin
from space_robot_impedance.ros.qos import publisher, subscription

HEADER_STAMP = struct.Struct("<iI")  # after the 4-byte CDR encapsulation header
INPUTS = (topics.JOINT_STATES, topics.BASE_ODOM, topics.WRIST_WRENCH)
N_JOINTS = 7  # the chaser's arm: bench_dds runs recommended/case1


def main() -> None:
    rclpy.init(args=sys.argv)
    node = Node(topics.CONTROLLER_NODE)
    command = templates.command_template(N_JOINTS)
    zeros = np.zeros(N_JOINTS)
    commands = publisher(node, topics.COMMANDS)
    seen: collections.Counter[int] = collections.Counter()

    def on_input(raw: bytes) -> None:
        sec, nanosec = HEADER_STAMP.unpack_from(raw, 4)
        ns = sec * NS_PER_S + nanosec
        seen[ns] += 1
        if seen[ns] == len(INPUTS):
            del seen[ns]
            commands.publish(command.serialize(ns, data=zeros))

    for topic in INPUTS:
        subscription(node, topic, on_input, raw=True)
    try:
        spin(node)
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
