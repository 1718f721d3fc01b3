"""``bag_recorder``: record topics to a rosbag2 directory (MCAP) without rosbag2.

    bag_recorder --ros-args -p output:=runs/case1_bag [-p topics:="['/joint_states', ...]"]

For machines where ROS 2 comes from PyPI wheels (no ``ros2 bag``). Subscribes *raw*: the
serialized CDR bytes as they arrived on the wire are written unchanged, with the
``rosbags`` library, so ``ros2 bag info/play``, ``rosbags`` and Foxglove read the bag.
The package's own topics are subscribed at start-up (reliable, volatile, as the nodes offer
them); any other topic once a publisher appears, with that publisher's reliability and
durability. Queues are deep, and the QoS is stored in the bag's metadata.
Timestamps are the node's clock, simulation time when ``/clock`` is published
(``use_sim_time`` defaults to true here), as ``ros2 bag record --use-sim-time`` does.
SIGINT/SIGTERM close the bag with its metadata.
"""

from __future__ import annotations

import importlib
import os
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from .parameters import ParameterError, ParamSpec
from .ros.node_main import run_node
from .ros.params import declare_and_read

# the package's topics, subscribed at once (reliable, volatile: what the nodes offer), so that
# nothing published after the recorder started is missed while discovery runs
KNOWN_TYPES = {
    "/clock": "rosgraph_msgs/msg/Clock", "/joint_states": "sensor_msgs/msg/JointState",
    "/ft_sensor/wrench": "geometry_msgs/msg/WrenchStamped", "/base/odom": "nav_msgs/msg/Odometry",
    "/target/odom": "nav_msgs/msg/Odometry", "/effort_controller/commands": "std_msgs/msg/Float64MultiArray",
    "/free_floating_sim/status": "std_msgs/msg/String",
    "/impedance/pose": "geometry_msgs/msg/PoseStamped", "/impedance/pose_desired": "geometry_msgs/msg/PoseStamped",
    "/impedance/twist": "geometry_msgs/msg/TwistStamped",
    "/impedance/twist_desired": "geometry_msgs/msg/TwistStamped",
    "/impedance/wrench_used": "geometry_msgs/msg/WrenchStamped",
    "/impedance/nominal_wrench": "geometry_msgs/msg/WrenchStamped",
    "/impedance/base_pose_nominal": "geometry_msgs/msg/PoseStamped",
}
DEFAULT_TOPICS = list(KNOWN_TYPES)
QUEUE_DEPTH = 1000

PARAMETERS = (
    ParamSpec("output", "", "rosbag2 directory to create (must not exist)",
              (lambda value: None if value else "must be set",)),
    ParamSpec("topics", DEFAULT_TOPICS, "topics to record"),
)


def message_class(type_name: str):
    """'sensor_msgs/msg/JointState' -> the Python message class."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def _bag_qos(reliability: ReliabilityPolicy, durability: DurabilityPolicy) -> Qos:
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, QUEUE_DEPTH,
               QosReliability.RELIABLE if reliability == ReliabilityPolicy.RELIABLE else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if durability == DurabilityPolicy.TRANSIENT_LOCAL
               else QosDurability.VOLATILE, zero, zero, QosLiveliness.AUTOMATIC, zero, False)


class BagRecorderNode(Node):
    def __init__(self, **kwargs) -> None:
        kwargs.setdefault("parameter_overrides", [Parameter("use_sim_time", value=True)])
        super().__init__("bag_recorder", **kwargs)
        values = declare_and_read(self, PARAMETERS)
        self.output = values["output"]
        if os.path.exists(self.output):
            raise ParameterError(f"parameter 'output' = {self.output!r}: already exists")
        self.topics = list(values["topics"])
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.writer = Writer(self.output, version=8, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        for topic in self.topics:
            if topic in KNOWN_TYPES:
                self._subscribe(topic, KNOWN_TYPES[topic], ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)
        self._discover()
        # a steady clock: discovery must run while simulation time stands still
        self.create_timer(0.05, self._discover, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"recording {len(self.topics)} topics to {self.output}")

    def _discover(self) -> None:
        """Subscribe to each other topic once it has a publisher, with that publisher's QoS."""
        types = dict(self.get_topic_names_and_types())
        for topic in self.topics:
            if topic in self.connections or topic not in types:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if publishers:
                offered = publishers[0].qos_profile
                self._subscribe(topic, types[topic][0], offered.reliability, offered.durability)

    def _subscribe(self, topic: str, type_name: str, reliability: ReliabilityPolicy,
                   durability: DurabilityPolicy) -> None:
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=QUEUE_DEPTH, reliability=reliability,
                         durability=durability)
        self.connections[topic] = self.writer.add_connection(
            topic, type_name, typestore=self.typestore, offered_qos_profiles=[_bag_qos(reliability, durability)])
        self.counts[topic] = 0
        self.create_subscription(message_class(type_name), topic,
                                 lambda data, t=topic: self._write(t, data), qos, raw=True)

    def _write(self, topic: str, data: bytes) -> None:
        self.writer.write(self.connections[topic], self.get_clock().now().nanoseconds, data)
        self.counts[topic] += 1

    def destroy_node(self) -> None:
        self.writer.close()
        # after SIGINT the context is gone, and with it /rosout: plain stderr
        print(f"[bag_recorder] bag closed: {sum(self.counts.values())} messages on {len(self.counts)} "
              f"topics in {self.output}", file=sys.stderr)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(BagRecorderNode, args))


if __name__ == "__main__":
    main()
