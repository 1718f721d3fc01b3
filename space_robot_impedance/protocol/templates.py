"""Serialized message templates: the per-step messages without message objects (ROS-free).

rclpy publishes ``bytes`` as they are (``Publisher.publish`` of a serialized message): an
Odometry costs about a fifth of publishing the message object, which rclpy converts to C and
the rmw serializes, and building that object through its nested constructors costs several
times more again. A template is one message serialized once with its constant fields set
(frame ids, joint names, array lengths); each step writes the stamp and the float64 fields
into that buffer.

The messages are ``rosbags``' (the Jazzy type store) and its CDR serializer writes them, with
zero padding, so every process's template of a layout is the same bytes, and no ROS
installation is needed: the nodes publish and read them, the bag analysis reads a recorded
topic at their offsets. The byte offsets are not hand-written: the template serializes the
message with a distinct sentinel value in every field it will write and finds each one in
the bytes. A field whose sentinel is not found exactly once, or a block whose fields are not
consecutive doubles, is refused at construction.

The same offsets read a received message (``read``, or ``read_all`` for many) when its bytes
are the template's outside the stamp and the blocks (same frame ids, joint names and order,
array lengths, padding): taking a message as bytes costs the subscriber about two thirds of
taking it as an object (``bench/probes/messages.py``), and no Python object is built. Any
other layout is the caller's to deserialize.
"""

from __future__ import annotations

import copy
import functools
import itertools
import struct
from collections.abc import Sequence
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore

from .stamps import NS_PER_S, TAG_DIGITS, command_label, split_ns

_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_SENTINEL_STAMP = (0x5EC0_0DD5, 0x0BAD_CAFE)
_SENTINEL_DIGITS = b"4710937502816482093"[:TAG_DIGITS]
_INT64_MAX = 2**63 - 1


@functools.cache
def _typestore():
    return get_typestore(Stores.ROS2_JAZZY)


def make_message(type_name: str, **fields: Any) -> Any:
    """A ``rosbags`` message of ``type_name`` (``"sensor_msgs/msg/JointState"``), its fields
    given or zero: numbers 0, strings empty, sequences empty, nested messages so (a
    quaternion is the identity, as in ROS)."""
    store = _typestore()
    cls = store.types[type_name]
    values = {}
    for name, kind in store.get_msgdef(type_name).fields:
        if name in fields:
            values[name] = fields[name]
        elif kind[0] == Nodetype.NAME:  # a nested message
            values[name] = make_message(kind[1])
        elif kind[0] == Nodetype.BASE:
            values[name] = "" if kind[1][0] == "string" else 0.0 if "float" in kind[1][0] else 0
        elif kind[0] == Nodetype.ARRAY:  # of numbers, in these messages
            values[name] = np.zeros(kind[1][1], dtype=kind[1][0][1][0])
        else:  # a sequence: numbers as numpy, strings and messages as lists
            element = kind[1][0]
            numeric = element[0] == Nodetype.BASE and element[1][0] != "string"
            values[name] = np.zeros(0, dtype=element[1][0]) if numeric else []
    if type_name == "geometry_msgs/msg/Quaternion" and "w" not in fields:
        values["w"] = 1.0
    return cls(**values)


def _resolve(message: Any, path: str) -> tuple[Any, str]:
    """(the object holding the field at ``path``, the field's name); a number in the path
    indexes a sequence (``"layout.dim.0.label"``)."""
    *parents, name = path.split(".")
    owner = message
    for parent in parents:
        if parent.isdigit():
            owner = owner[int(parent)] if int(parent) < len(owner) else None
        else:
            owner = getattr(owner, parent, None)
    if owner is None or not hasattr(owner, name):
        raise ValueError(f"{type(message).__name__} has no field {path!r}")
    return owner, name


class MessageTemplate:
    """``serialize(ns, **blocks)`` -> the bytes of ``message`` with that stamp and values.

    Args:
        message: the ``rosbags`` message (:func:`make_message`) with its constant fields set;
            sequences that a block writes must already have their length.
        blocks: block name -> the field paths it writes, in order (``"pose.pose.position.x"``,
            or a float64 sequence such as ``"position"``, which writes all its elements).
        stamp: path of what ``ns`` writes: a builtin_interfaces/Time, or a string that ends
            in a number of :data:`~space_robot_impedance.protocol.TAG_DIGITS` digits (the
            command's tag, :func:`~space_robot_impedance.protocol.command_label`).
    """

    def __init__(
        self, message: Any, blocks: dict[str, Sequence[str]], stamp: str = "header.stamp"
    ) -> None:
        self.type_name = message.__msgtype__
        probe = copy.deepcopy(message)
        owner, name = _resolve(probe, stamp)
        time = getattr(owner, name)
        self._tagged = isinstance(time, str)
        if self._tagged:
            if not (len(time) >= TAG_DIGITS and time[-TAG_DIGITS:].isdigit()):
                raise ValueError(
                    f"{self.type_name}.{stamp} = {time!r} does not end in {TAG_DIGITS} digits"
                )
            setattr(owner, name, time[:-TAG_DIGITS] + _SENTINEL_DIGITS.decode())
        elif hasattr(time, "sec") and hasattr(time, "nanosec"):
            time.sec, time.nanosec = _SENTINEL_STAMP
        else:
            raise ValueError(f"{self.type_name}.{stamp} is not a Time or a tag")
        count = 0
        sentinels: dict[str, list[float]] = {}
        for block, paths in blocks.items():
            sentinels[block] = []
            for path in paths:
                owner, name = _resolve(probe, path)
                current = getattr(owner, name)
                if isinstance(current, float):
                    size = 1
                elif isinstance(current, np.ndarray) and current.dtype == np.float64:
                    size = len(current)
                else:
                    raise ValueError(f"{self.type_name}.{path} is not a float64 field or sequence")
                values = [float(np.ldexp(1.0 + (count + k) / 4096.0, -900)) for k in range(size)]
                count += size
                setattr(owner, name, values[0] if isinstance(current, float) else np.array(values))
                sentinels[block].extend(values)
        raw = bytes(_typestore().serialize_cdr(probe, self.type_name))
        if raw[:4] != b"\x00\x01\x00\x00":
            raise ValueError(f"{self.type_name}: not little-endian CDR ({raw[:4]!r})")
        self._buffer = bytearray(raw)
        self._stamp_offset = self._find(
            _SENTINEL_DIGITS if self._tagged else _STAMP.pack(*_SENTINEL_STAMP), stamp
        )
        self._stamp_size = TAG_DIGITS if self._tagged else _STAMP.size
        self._views: dict[str, np.ndarray] = {}
        #: block -> (byte offset, number of doubles)
        self._blocks: dict[str, tuple[int, int]] = {}
        for block, values in sentinels.items():
            if not values:
                raise ValueError(f"{self.type_name}: block {block!r} has no values")
            offsets = [
                self._find(struct.pack("<d", v), f"{block}[{i}]") for i, v in enumerate(values)
            ]
            if offsets != list(range(offsets[0], offsets[0] + 8 * len(offsets), 8)):
                raise ValueError(f"{self.type_name}: block {block!r} is not consecutive doubles")
            self._blocks[block] = (offsets[0], len(values))
            self._views[block] = np.frombuffer(
                self._buffer, dtype="<f8", count=len(values), offset=offsets[0]
            )
        written = sorted(
            [(self._stamp_offset, self._stamp_offset + self._stamp_size)]
            + [(offset, offset + 8 * count) for offset, count in self._blocks.values()]
        )
        edges = [0, *(edge for span in written for edge in span), len(self._buffer)]
        #: (start, end, bytes): what a message of this layout has as the template, padding too
        self._constant = [
            (a, b, bytes(self._buffer[a:b]))
            for a, b in zip(edges[::2], edges[1::2], strict=True)
            if b > a
        ]
        self.serialize(0, **{block: np.zeros(len(v)) for block, v in self._views.items()})

    def _find(self, pattern: bytes, what: str) -> int:
        first = self._buffer.find(pattern)
        if first < 0 or self._buffer.find(pattern, first + 1) >= 0:
            raise ValueError(f"{self.type_name}: the sentinel of {what} is not found exactly once")
        return first

    def serialize(self, ns: int, **blocks: np.ndarray) -> bytes:
        """The message at stamp ``ns`` with every block's values (all blocks, each in full)."""
        if blocks.keys() != self._views.keys():
            raise ValueError(
                f"{self.type_name}: blocks {sorted(blocks)}, expected {sorted(self._views)}"
            )
        for block, values in blocks.items():
            self._views[block][:] = values
        if self._tagged:
            digits = b"%0*d" % (TAG_DIGITS, ns)
            if len(digits) != TAG_DIGITS:
                raise ValueError(f"stamp {ns} does not fit {TAG_DIGITS} digits")
            self._buffer[self._stamp_offset : self._stamp_offset + TAG_DIGITS] = digits
        else:
            _STAMP.pack_into(self._buffer, self._stamp_offset, *split_ns(ns))
        return bytes(self._buffer)

    def read(self, raw: bytes) -> tuple[int, dict[str, np.ndarray]] | None:
        """(stamp in ns, each block's values) of a message with this template's layout, or
        None when ``raw`` differs from the template anywhere but the stamp and the blocks."""
        if len(raw) != len(self._buffer) or any(
            raw[a:b] != constant for a, b, constant in self._constant
        ):
            return None
        if self._tagged:
            digits = raw[self._stamp_offset : self._stamp_offset + TAG_DIGITS]
            if not digits.isdigit():
                return None
            ns = int(digits)
        else:
            sec, nanosec = _STAMP.unpack_from(raw, self._stamp_offset)
            ns = sec * NS_PER_S + nanosec
        return ns, {
            block: np.frombuffer(raw, dtype="<f8", count=count, offset=offset).copy()
            for block, (offset, count) in self._blocks.items()
        }

    def read_all(
        self, raws: Sequence[bytes]
    ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """``read`` of many messages at once (a bag's topic): (which of ``raws`` have this
        layout, their stamps [ns], each block's values as one row per such message). The
        same bytes decide as in ``read``; the others are the caller's to deserialize."""
        size = len(self._buffer)
        matched = np.fromiter((len(raw) == size for raw in raws), dtype=bool, count=len(raws))
        rows = np.frombuffer(b"".join(itertools.compress(raws, matched)), dtype=np.uint8)
        rows = rows.reshape(-1, size)
        same = np.ones(len(rows), dtype=bool)
        for a, b, constant in self._constant:
            same &= (rows[:, a:b] == np.frombuffer(constant, dtype=np.uint8)).all(axis=1)
        stamp = rows[:, self._stamp_offset : self._stamp_offset + self._stamp_size]
        if self._tagged:
            same &= ((stamp >= ord("0")) & (stamp <= ord("9"))).all(axis=1)
            tags = [int(bytes(digits)) for digits in stamp[same]]
            fits = np.array([tag <= _INT64_MAX for tag in tags], dtype=bool)
            same[np.flatnonzero(same)[~fits]] = False
            ns = np.array([tag for tag in tags if tag <= _INT64_MAX], dtype=np.int64)
        else:
            sec = np.ascontiguousarray(stamp[same, :4]).view("<i4")[:, 0].astype(np.int64)
            ns = sec * NS_PER_S + np.ascontiguousarray(stamp[same, 4:]).view("<u4")[:, 0]
        matched[np.flatnonzero(matched)[~same]] = False
        rows = rows[same]
        return (
            matched,
            ns,
            {
                block: np.ascontiguousarray(rows[:, offset : offset + 8 * count]).view("<f8")
                for block, (offset, count) in self._blocks.items()
            },
        )


def _xyz(path: str) -> list[str]:
    return [f"{path}.{axis}" for axis in "xyz"]


def _header(frame: str) -> Any:
    return make_message("std_msgs/msg/Header", frame_id=frame)


def odometry_template(frame: str, child: str) -> MessageTemplate:
    """nav_msgs/Odometry of ``child`` in ``frame``; blocks ``pose`` (position, quaternion
    x, y, z, w) and ``twist`` (linear, angular), as
    :func:`~space_robot_impedance.ros.conversions.odometry_fields`."""
    message = make_message("nav_msgs/msg/Odometry", header=_header(frame), child_frame_id=child)
    pose = [*_xyz("pose.pose.position"), *_xyz("pose.pose.orientation"), "pose.pose.orientation.w"]
    twist = [*_xyz("twist.twist.linear"), *_xyz("twist.twist.angular")]
    return MessageTemplate(message, {"pose": pose, "twist": twist})


def joint_state_template(names: Sequence[str]) -> MessageTemplate:
    """sensor_msgs/JointState of ``names``; blocks ``position``, ``velocity``, ``effort``."""
    fields = ("position", "velocity", "effort")
    message = make_message(
        "sensor_msgs/msg/JointState",
        name=list(names),
        **{field: np.zeros(len(names)) for field in fields},
    )
    return MessageTemplate(message, {field: [field] for field in fields})


def wrench_template(frame: str) -> MessageTemplate:
    """geometry_msgs/WrenchStamped in ``frame``; block ``wrench`` (force, torque)."""
    message = make_message("geometry_msgs/msg/WrenchStamped", header=_header(frame))
    return MessageTemplate(message, {"wrench": [*_xyz("wrench.force"), *_xyz("wrench.torque")]})


def pose_stamped_template(frame: str) -> MessageTemplate:
    """geometry_msgs/PoseStamped in ``frame``; block ``pose`` (position, quaternion x, y, z,
    w)."""
    message = make_message("geometry_msgs/msg/PoseStamped", header=_header(frame))
    pose = [*_xyz("pose.position"), *_xyz("pose.orientation"), "pose.orientation.w"]
    return MessageTemplate(message, {"pose": pose})


def twist_stamped_template(frame: str) -> MessageTemplate:
    """geometry_msgs/TwistStamped in ``frame``; block ``twist`` (linear, angular)."""
    message = make_message("geometry_msgs/msg/TwistStamped", header=_header(frame))
    return MessageTemplate(message, {"twist": [*_xyz("twist.linear"), *_xyz("twist.angular")]})


def clock_template() -> MessageTemplate:
    """rosgraph_msgs/Clock; no blocks."""
    return MessageTemplate(make_message("rosgraph_msgs/msg/Clock"), {}, stamp="clock")


def command_template(n: int) -> MessageTemplate:
    """std_msgs/Float64MultiArray of ``n`` torques tagged with the stamp they answer
    (:func:`~space_robot_impedance.ros.conversions.command_message`); block ``data``. The
    tag's fixed width gives every command one layout."""
    dimension = make_message(
        "std_msgs/msg/MultiArrayDimension", label=command_label(0), size=n, stride=n
    )
    message = make_message(
        "std_msgs/msg/Float64MultiArray",
        layout=make_message("std_msgs/msg/MultiArrayLayout", dim=[dimension]),
        data=np.zeros(n),
    )
    return MessageTemplate(message, {"data": ["data"]}, stamp="layout.dim.0.label")
