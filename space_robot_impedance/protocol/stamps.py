"""Stamps as integer nanoseconds, and the tag that pairs a command with the state it
answers.

Our controller tags each ``Float64MultiArray`` command with the stamp of the state it
answers, in the label of its single layout dimension (``answers_ns=<nanoseconds>``, 19
digits, zero-padded);
ros2_control ignores the layout, and the lock-step simulator uses the tag so that a late
command never answers a later step (docs/design.md, "Commands").
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

COMMAND_TAG = "answers_ns="
#: the same for an array that is not a command (the estimate's covariance): its own stamp
STAMP_TAG = "stamp_ns="
NS_PER_S = 1_000_000_000


def stamp_ns(stamp: Any) -> int:
    """Integer nanoseconds of anything with ``sec`` and ``nanosec`` (builtin_interfaces/Time,
    also as deserialized by ``rosbags``)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def split_ns(ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a non-negative stamp in nanoseconds."""
    return int(ns // NS_PER_S), int(ns % NS_PER_S)


#: the tag's stamp is written with this many digits (zero-padded: int64 nanoseconds have at
#: most 19), so that every tagged command of n joints has the same bytes on the wire
TAG_DIGITS = 19


def command_label(answers_ns: int) -> str:
    return f"{COMMAND_TAG}{int(answers_ns):0{TAG_DIGITS}d}"


def stamp_label(ns: int) -> str:
    return f"{STAMP_TAG}{int(ns):0{TAG_DIGITS}d}"


def parse_command_tag(labels: Iterable[str], tag: str = COMMAND_TAG) -> int | None:
    """The stamp a command answers (or with ``tag=STAMP_TAG``, an array's stamp), from its
    layout labels; None when untagged or malformed."""
    for label in labels:
        if label.startswith(tag):
            try:
                return int(label[len(tag) :])
            except ValueError:
                return None
    return None
