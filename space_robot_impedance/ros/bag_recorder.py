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

import os
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from .. import topics
from ..params.schema import ParameterError, ParamSpec
from ..topics import QUEUE_DEPTH
from .node_main import run_node
from .params import declare_and_read
from .qos import message_class

DEFAULT_TOPICS = [topic.name for topic in topics.PACKAGE_TOPICS]

PARAMETERS = (
    ParamSpec(
        "output",
        "",
        "rosbag2 directory to create (must not exist)",
        (lambda value: None if value else "must be set",),
    ),
    ParamSpec("topics", DEFAULT_TOPICS, "topics to record"),
)


def _bag_qos(reliability: ReliabilityPolicy, durability: DurabilityPolicy) -> Qos:
    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        QUEUE_DEPTH,
        QosReliability.RELIABLE
        if reliability == ReliabilityPolicy.RELIABLE
        else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL
        if durability == DurabilityPolicy.TRANSIENT_LOCAL
        else QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


class BagRecorderNode(Node):
    def __init__(self, **kwargs) -> None:
        kwargs.setdefault("parameter_overrides", [Parameter("use_sim_time", value=True)])
        super().__init__(topics.RECORDER_NODE, **kwargs)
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
        for topic in self.topics:  # the package's own at once: nothing is missed during discovery
            if (type_name := topics.topic_type(topic)) is not None:
                self._subscribe(
                    topic, type_name, ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE
                )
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

    def _subscribe(
        self,
        topic: str,
        type_name: str,
        reliability: ReliabilityPolicy,
        durability: DurabilityPolicy,
    ) -> None:
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=QUEUE_DEPTH,
            reliability=reliability,
            durability=durability,
        )
        self.connections[topic] = self.writer.add_connection(
            topic,
            type_name,
            typestore=self.typestore,
            offered_qos_profiles=[_bag_qos(reliability, durability)],
        )
        self.counts[topic] = 0
        self.create_subscription(
            message_class(type_name),
            topic,
            lambda data, t=topic: self._write(t, data),
            qos,
            raw=True,
        )

    def _write(self, topic: str, data: bytes) -> None:
        self.writer.write(self.connections[topic], self.get_clock().now().nanoseconds, data)
        self.counts[topic] += 1

    def destroy_node(self) -> None:
        self.writer.close()
        # after SIGINT the context is gone, and with it /rosout: plain stderr
        print(
            f"[bag_recorder] bag closed: {sum(self.counts.values())} messages on "
            f"{len(self.counts)} "
            f"topics in {self.output}",
            file=sys.stderr,
        )
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(BagRecorderNode, args))


if __name__ == "__main__":
    main()
