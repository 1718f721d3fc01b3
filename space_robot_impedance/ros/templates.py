"""Serialized message templates: the simulator's per-step messages without message objects.

rclpy publishes ``bytes`` as they are (``Publisher.publish`` of a serialized message): an
Odometry costs about a fifth of publishing the message object, which rclpy converts to C and
the rmw serializes, and building that object through its nested constructors costs several
times more again. A template is one message serialized once with its constant fields set
(frame ids, joint names, array lengths); each step writes the stamp and the float64 fields
into that buffer.

The byte offsets are not hand-written: the template serializes the message with a distinct
sentinel value in every field it will write and finds each one in the bytes, so the layout is
the installed rmw's CDR. A field whose sentinel is not found exactly once, or a block whose
fields are not consecutive doubles, is refused at construction.
"""

from __future__ import annotations

import array
import copy
import struct
from collections.abc import Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ..protocol import split_ns

_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_SENTINEL_STAMP = (0x5EC0_0DD5, 0x0BAD_CAFE)


def _resolve(message: Any, path: str) -> tuple[Any, str]:
    """(the object holding the field at ``path``, the field's name)."""
    *parents, name = path.split(".")
    owner = message
    for parent in parents:
        owner = getattr(owner, parent, None)
    if owner is None or not hasattr(owner, name):
        raise ValueError(f"{type(message).__name__} has no field {path!r}")
    return owner, name


class MessageTemplate:
    """``serialize(ns, **blocks)`` -> the bytes of ``message`` with that stamp and values.

    Args:
        message: the message with its constant fields set; sequences that a block writes
            must already have their length.
        blocks: block name -> the field paths it writes, in order (``"pose.pose.position.x"``,
            or a float64 sequence such as ``"position"``, which writes all its elements).
        stamp: path of the builtin_interfaces/Time written by ``ns``.
    """

    def __init__(
        self, message: Any, blocks: dict[str, Sequence[str]], stamp: str = "header.stamp"
    ) -> None:
        self.message_type = type(message)
        probe = copy.deepcopy(message)
        time = getattr(*_resolve(probe, stamp))
        if not isinstance(time, Time):
            raise ValueError(f"{self.message_type.__name__}.{stamp} is not a Time")
        time.sec, time.nanosec = _SENTINEL_STAMP
        count = 0
        sentinels: dict[str, list[float]] = {}
        for block, paths in blocks.items():
            sentinels[block] = []
            for path in paths:
                owner, name = _resolve(probe, path)
                current = getattr(owner, name)
                if isinstance(current, float):
                    size = 1
                elif isinstance(current, array.array) and current.typecode == "d":
                    size = len(current)
                else:
                    raise ValueError(
                        f"{self.message_type.__name__}.{path} is not a float64 field or sequence"
                    )
                values = [float(np.ldexp(1.0 + (count + k) / 4096.0, -900)) for k in range(size)]
                count += size
                setattr(owner, name, values[0] if isinstance(current, float) else values)
                sentinels[block].extend(values)
        raw = serialize_message(probe)
        if raw[:4] != b"\x00\x01\x00\x00":
            raise ValueError(f"{self.message_type.__name__}: not little-endian CDR ({raw[:4]!r})")
        self._buffer = bytearray(raw)
        self._stamp_offset = self._find(_STAMP.pack(*_SENTINEL_STAMP), stamp)
        self._views: dict[str, np.ndarray] = {}
        for block, values in sentinels.items():
            offsets = [
                self._find(struct.pack("<d", v), f"{block}[{i}]") for i, v in enumerate(values)
            ]
            if offsets != list(range(offsets[0], offsets[0] + 8 * len(offsets), 8)):
                raise ValueError(
                    f"{self.message_type.__name__}: block {block!r} is not consecutive doubles"
                )
            self._views[block] = np.frombuffer(
                self._buffer, dtype="<f8", count=len(values), offset=offsets[0]
            )
        self.serialize(0, **{block: np.zeros(len(v)) for block, v in self._views.items()})

    def _find(self, pattern: bytes, what: str) -> int:
        first = self._buffer.find(pattern)
        if first < 0 or self._buffer.find(pattern, first + 1) >= 0:
            raise ValueError(
                f"{self.message_type.__name__}: the sentinel of {what} is not found exactly once"
            )
        return first

    def serialize(self, ns: int, **blocks: np.ndarray) -> bytes:
        """The message at stamp ``ns`` with every block's values (all blocks, each in full)."""
        if blocks.keys() != self._views.keys():
            raise ValueError(
                f"{self.message_type.__name__}: blocks {sorted(blocks)}, expected "
                f"{sorted(self._views)}"
            )
        for block, values in blocks.items():
            self._views[block][:] = values
        _STAMP.pack_into(self._buffer, self._stamp_offset, *split_ns(ns))
        return bytes(self._buffer)


def _xyz(path: str) -> list[str]:
    return [f"{path}.{axis}" for axis in "xyz"]


def odometry_template(frame: str, child: str) -> MessageTemplate:
    """nav_msgs/Odometry of ``child`` in ``frame``; blocks ``pose`` (position, quaternion
    x, y, z, w) and ``twist`` (linear, angular), as :func:`.conversions.odometry_fields`."""
    message = Odometry()
    message.header.frame_id, message.child_frame_id = frame, child
    pose = [*_xyz("pose.pose.position"), *_xyz("pose.pose.orientation"), "pose.pose.orientation.w"]
    twist = [*_xyz("twist.twist.linear"), *_xyz("twist.twist.angular")]
    return MessageTemplate(message, {"pose": pose, "twist": twist})


def joint_state_template(names: Sequence[str]) -> MessageTemplate:
    """sensor_msgs/JointState of ``names``; blocks ``position``, ``velocity``, ``effort``."""
    message = JointState(name=list(names))
    for field in ("position", "velocity", "effort"):
        setattr(message, field, [0.0] * len(names))
    return MessageTemplate(message, {f: [f] for f in ("position", "velocity", "effort")})


def wrench_template(frame: str) -> MessageTemplate:
    """geometry_msgs/WrenchStamped in ``frame``; block ``wrench`` (force, torque)."""
    message = WrenchStamped()
    message.header.frame_id = frame
    return MessageTemplate(message, {"wrench": [*_xyz("wrench.force"), *_xyz("wrench.torque")]})


def clock_template() -> MessageTemplate:
    """rosgraph_msgs/Clock; no blocks."""
    return MessageTemplate(Clock(), {}, stamp="clock")
