"""The bag recorder's parameter table (the node: :mod:`..ros.bag_recorder`)."""

from __future__ import annotations

from .. import topics
from .schema import ParamSpec, finite, non_negative, positive

DEFAULT_TOPICS = [topic.name for topic in topics.RECORDED_TOPICS]

RECORDER_PARAMETERS = (
    ParamSpec(
        "output",
        "",
        "rosbag2 directory to create (must not exist)",
        (lambda value: None if value else "must be set",),
    ),
    ParamSpec("topics", DEFAULT_TOPICS, "topics to record"),
    ParamSpec(
        "chunk_messages",
        500,
        "write a chunk to disk after this many messages (what a SIGKILL can lose at most)",
        (lambda value: None if value >= 1 else "must be >= 1",),
        high=10_000_000,
    ),
    ParamSpec(
        "flush_period",
        1.0,
        "and at least this often, wall clock [s]",
        (finite, positive),
    ),
    ParamSpec(
        "drain_time",
        3.5,
        "on SIGINT/SIGTERM, record on at least this long, then until 0.5 s without a message "
        "[s]: longer than the publishers' heartbeat period (Fast DDS: 3 s, config/fastdds.xml: "
        "0.1 s)",
        (finite, non_negative),
    ),
)
