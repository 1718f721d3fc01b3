"""The simulator's serialized templates give the messages conversions builds (compared after
deserializing: CDR's padding bytes are whatever the serializer's memory held)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from space_robot_impedance.ros import conversions as conv
from space_robot_impedance.ros import templates

RNG = np.random.default_rng(3)
NAMES = [f"joint_{i}" for i in range(7)]
STAMPS = [0, 1_000_000, 59_999_000_000, 2**31 * 1_000_000_000 - 1]


def _same(raw: bytes, message) -> bool:
    """Every field equal, and the same length on the wire."""
    expected = serialize_message(message)
    return deserialize_message(raw, type(message)) == message and len(raw) == len(expected)


@pytest.mark.parametrize("ns", STAMPS)
def test_each_template_serializes_the_message_conversions_builds(ns):
    odometry = templates.odometry_template("world", "base_link")
    joints = templates.joint_state_template(NAMES)
    wrench = templates.wrench_template("ee")
    clock = templates.clock_template()
    for _ in range(20):  # the buffer is reused: nothing of the last step may remain
        placement, twist = pin.SE3.Random(), RNG.normal(size=6)
        pose, child_twist = conv.odometry_fields(placement, twist)
        assert _same(
            odometry.serialize(ns, pose=pose, twist=child_twist),
            conv.odometry_message(ns, "world", "base_link", placement, twist),
        )
        q, v, tau = RNG.normal(size=(3, 7))
        assert _same(
            joints.serialize(ns, position=q, velocity=v, effort=tau),
            conv.joint_state_message(ns, NAMES, q, v, tau),
        )
        w = RNG.normal(size=6) * 100
        assert _same(wrench.serialize(ns, wrench=w), conv.wrench_stamped_message(ns, "ee", w))
        assert _same(clock.serialize(ns), Clock(clock=conv.stamp(ns)))
    back = deserialize_message(odometry.serialize(ns, pose=pose, twist=child_twist), Odometry)
    assert conv.nanoseconds(back.header.stamp) == ns and back.child_frame_id == "base_link"
    np.testing.assert_array_equal(conv.twist_from_message(back.twist.twist), child_twist)
    back = deserialize_message(
        joints.serialize(ns, position=q, velocity=v, effort=tau), JointState
    )
    assert list(back.name) == NAMES and np.array_equal(back.effort, tau)


def test_template_refuses_missing_or_partial_blocks():
    wrench = templates.wrench_template("ee")
    with pytest.raises(ValueError, match="blocks"):
        wrench.serialize(0)
    with pytest.raises(ValueError, match="could not broadcast|shape"):
        wrench.serialize(0, wrench=np.zeros(5))
    # a block that is not consecutive doubles in the bytes
    with pytest.raises(ValueError, match="not consecutive"):
        templates.MessageTemplate(
            WrenchStamped(), {"split": ["wrench.force.x", "wrench.torque.z"]}
        )
    with pytest.raises(ValueError, match="no field 'wrench.force.w'"):
        templates.MessageTemplate(WrenchStamped(), {"force": ["wrench.force.w"]})
    with pytest.raises(ValueError, match="name is not a float64 field"):
        templates.MessageTemplate(JointState(name=NAMES), {"names": ["name"]})
    with pytest.raises(ValueError, match="header.frame_id is not a Time"):
        templates.MessageTemplate(WrenchStamped(), {}, stamp="header.frame_id")


def test_the_callers_message_is_left_as_it_was():
    message = JointState(name=NAMES, position=[1.0] * 7, velocity=[2.0] * 7, effort=[3.0] * 7)
    templates.MessageTemplate(message, {"position": ["position"]})
    assert list(message.position) == [1.0] * 7 and message.header.stamp.sec == 0
