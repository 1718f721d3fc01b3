"""QoS of the package's topics, and publishers without per-publisher event handlers."""

from __future__ import annotations

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile, ReliabilityPolicy

# State, command and telemetry topics: reliable (rosbag and late joiners see every
# message) and deep, so that a recorder that falls behind for a moment loses nothing.
STATE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def publisher(node: Node, msg_type, topic: str, qos: QoSProfile = STATE_QOS) -> Publisher:
    """A publisher without rclpy's default QoS-event handlers: each one is a waitable that
    the executor rebuilds into its wait set on every wake-up, which at 1 kHz costs more than
    the control law. The subscriptions keep theirs, so incompatible QoS is still reported."""
    return node.create_publisher(msg_type, topic, qos,
                                 event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
