"""QoS of the package's topics, message classes from type names, and publishers without
per-publisher event handlers."""

from __future__ import annotations

import importlib

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ..topics import QUEUE_DEPTH, Topic

# State, command and telemetry topics: reliable (rosbag and late joiners see every
# message) and deep, so that a recorder that falls behind for a moment loses nothing.
STATE_QOS = QoSProfile(depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
# Published once, kept for whoever joins later (robot_state_publisher's convention).
LATCHED_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
# A controller's inputs: reliable, a few samples deep, so that a stray message published
# right after the simulator's cannot push it out of the queue before it is taken (the
# controller keeps them by stamp); a controller that falls behind a free-running plant
# catches up through at most these.
INPUT_QOS = QoSProfile(depth=16, reliability=ReliabilityPolicy.RELIABLE)


def message_class(type_name: str) -> type:
    """'sensor_msgs/msg/JointState' -> the Python message class."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def publisher(
    node: Node, topic: Topic, qos: QoSProfile = STATE_QOS, name: str | None = None
) -> Publisher:
    """A publisher without rclpy's default QoS-event handlers: each one is a waitable that
    the executor rebuilds into its wait set on every wake-up, which at 1 kHz costs more than
    the control law. The subscriptions keep theirs, so incompatible QoS is still reported."""
    return node.create_publisher(
        message_class(topic.type),
        name or topic.relative,
        qos,
        event_callbacks=PublisherEventCallbacks(use_default_callbacks=False),
    )


def subscription(
    node: Node, topic: Topic, callback, qos: QoSProfile = STATE_QOS, raw: bool = False
):
    """``raw``: the callback takes the serialized bytes (no message object is built)."""
    return node.create_subscription(
        message_class(topic.type), topic.relative, callback, qos, raw=raw
    )
