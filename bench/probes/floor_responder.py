"""The lock-step floor: a node in the controller's place that answers each complete state
(joint state, base odometry and wrist wrench of one stamp, taken as bytes) with zero torque,
at once — DDS, the executor and the simulator, without the controller's work.

    python bench/probes/floor_responder.py [--work US] --ros-args ...

(``dds_experiments.py --floor`` starts it.)

``--work US``: before each answer, US microseconds of this thread's CPU time in a busy loop:
a controller whose own work per step (its callbacks' Python, the law, the serialization) took
that long, warm, with DDS's part as the floor's. bench_dds.py --floor --work finds from it the
work at which lock-step falls below real time.
"""

from __future__ import annotations

import collections
import struct
import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from space_robot_impedance import topics
from space_robot_impedance.protocol import templates
from space_robot_impedance.protocol.stamps import NS_PER_S
from space_robot_impedance.ros.node_main import spin
from space_robot_impedance.ros.qos import publisher, subscription

HEADER_STAMP = struct.Struct("<iI")  # after the 4-byte CDR encapsulation header
INPUTS = (topics.JOINT_STATES, topics.BASE_ODOM, topics.WRIST_WRENCH)
N_JOINTS = 7  # the chaser's arm: bench_dds runs recommended/case1


def busy(ns: int) -> None:
    """``ns`` of this thread's CPU time spent."""
    end = time.thread_time_ns() + ns
    while time.thread_time_ns() < end:
        pass


def main() -> None:
    args = remove_ros_args(sys.argv)
    work_ns = round(float(args[args.index("--work") + 1]) * 1e3) if "--work" in args else 0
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
            if work_ns:
                busy(work_ns)
            commands.publish(command.serialize(ns, data=zeros))

    for topic in INPUTS:
        subscription(node, topic, on_input, raw=True)
    try:
        spin(node)
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
