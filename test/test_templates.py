"""The simulator's serialized templates give the messages conversions builds (compared after
deserializing: CDR's padding bytes are whatever the serializer's memory held)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from space_robot_impedance.protocol import templates
from space_robot_impedance.protocol.stamps import COMMAND_TAG
from space_robot_impedance.ros import conversions as conv
from space_robot_impedance.ros import inputs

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
    pose_stamped = templates.pose_stamped_template("base_link")
    twist_stamped = templates.twist_stamped_template("base_link")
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
        assert _same(  # the controller's telemetry
            pose_stamped.serialize(ns, pose=pin.SE3ToXYZQUAT(placement)),
            conv.pose_stamped_message(ns, "base_link", placement),
        )
        assert _same(
            twist_stamped.serialize(ns, twist=twist),
            conv.twist_stamped_message(ns, "base_link", twist),
        )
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
    wrench_message = templates.make_message("geometry_msgs/msg/WrenchStamped")
    with pytest.raises(ValueError, match="not consecutive"):
        templates.MessageTemplate(wrench_message, {"split": ["wrench.force.x", "wrench.torque.z"]})
    with pytest.raises(ValueError, match="no field 'wrench.force.w'"):
        templates.MessageTemplate(wrench_message, {"force": ["wrench.force.w"]})
    joints = templates.make_message("sensor_msgs/msg/JointState", name=NAMES)
    with pytest.raises(ValueError, match="name is not a float64 field"):
        templates.MessageTemplate(joints, {"names": ["name"]})
    with pytest.raises(ValueError, match="header.frame_id = '' does not end in 19 digits"):
        templates.MessageTemplate(wrench_message, {}, stamp="header.frame_id")
    with pytest.raises(ValueError, match="wrench.force.x is not a Time or a tag"):
        templates.MessageTemplate(wrench_message, {}, stamp="wrench.force.x")
    with pytest.raises(ValueError, match="block 'data' has no values"):
        templates.command_template(0)


@pytest.mark.parametrize("ns", STAMPS)
def test_the_command_template_is_the_tagged_command(ns):
    """The controller's command as bytes: the message conversions builds (tag zero-padded to
    a fixed width, so one layout for every stamp), read back by the simulator's template."""
    controller, simulator = templates.command_template(7), templates.command_template(7)
    for _ in range(5):
        tau = RNG.normal(size=7) * 50
        raw = controller.serialize(ns, data=tau)
        assert _same(raw, conv.command_message(tau, ns))
        answers_ns, blocks = simulator.read(raw)
        assert answers_ns == ns
        np.testing.assert_array_equal(blocks["data"], tau)
        assert conv.parse_command(deserialize_message(raw, Float64MultiArray))[1] == ns
    # what another serializer, another length or an untagged command sends: not this layout
    assert simulator.read(serialize_message(conv.command_message(tau))) is None
    assert simulator.read(templates.command_template(6).serialize(ns, data=tau[:6])) is None
    with pytest.raises(ValueError, match="does not fit 19 digits"):
        controller.serialize(10**19, data=tau)
    # the simulator's reader: the same torques and tag by either path; untagged -> None
    reader = inputs.CommandReader(7)
    for raw in (
        controller.serialize(ns, data=tau),
        serialize_message(conv.command_message(tau, ns)),
    ):
        got, answers_ns = reader.read(raw)
        assert answers_ns == ns
        np.testing.assert_array_equal(got, tau)
    assert reader.read(serialize_message(conv.command_message(tau)))[1] is None


def test_the_callers_message_is_left_as_it_was():
    message = templates.make_message(
        "sensor_msgs/msg/JointState",
        name=NAMES,
        position=np.ones(7),
        velocity=np.full(7, 2.0),
        effort=np.full(7, 3.0),
    )
    templates.MessageTemplate(message, {"position": ["position"]})
    assert list(message.position) == [1.0] * 7 and message.header.stamp.sec == 0


def test_a_default_message_is_the_ros_default():
    """The templates' messages start as rclpy's defaults (zeros, empty strings and sequences,
    the identity quaternion)."""
    store = templates._typestore()
    for cls in (Odometry, JointState, Float64MultiArray, Clock):
        name = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
        raw = bytes(store.serialize_cdr(templates.make_message(name), name))
        assert deserialize_message(raw, cls) == cls(), name


@pytest.mark.parametrize("ns", STAMPS)
def test_the_input_reader_reads_any_publishers_message_as_the_templates(ns):
    """The controller's inputs: the simulator's bytes read at the template's offsets, any
    other layout (joints in another order, no efforts, another frame, a foreign serializer's
    padding) deserialized; the same numbers either way, with the checks of conversions."""
    reader = inputs.InputReader(NAMES, "world", "base_link", "ee")
    sim = {
        "joints": templates.joint_state_template(NAMES),
        "base": templates.odometry_template("world", "base_link"),
        "wrench": templates.wrench_template("ee"),
    }
    q, v, tau = RNG.normal(size=(3, 7))
    placement, twist = pin.SE3.Random(), RNG.normal(size=6)
    pose, child_twist = conv.odometry_fields(placement, twist)
    w = RNG.normal(size=6) * 100
    fast = {
        "joints": reader._joints.read(
            sim["joints"].serialize(ns, position=q, velocity=v, effort=tau)
        ),
        "base": reader._base.read(sim["base"].serialize(ns, pose=pose, twist=child_twist)),
        "wrench": reader._wrench.read(sim["wrench"].serialize(ns, wrench=w)),
    }
    assert all(value is not None for value in fast.values())  # the simulator's layout
    got_ns, joints = reader.joints(sim["joints"].serialize(ns, position=q, velocity=v, effort=tau))
    assert got_ns == ns
    for got, expected in zip(joints, (q, v, tau), strict=True):
        np.testing.assert_array_equal(got, expected)
    # the same joints in reverse order, from rclpy's serializer: deserialized and reordered
    message = conv.joint_state_message(ns, NAMES[::-1], q[::-1], v[::-1], tau[::-1])
    raw = serialize_message(message)
    assert reader._joints.read(raw) is None
    got_ns, joints = reader.joints(raw)
    assert got_ns == ns
    for got, expected in zip(joints, (q, v, tau), strict=True):
        np.testing.assert_array_equal(got, expected)
    message.effort = []  # a driver without torques
    assert reader.joints(serialize_message(message))[1].efforts is None
    message.velocity = []
    with pytest.raises(ValueError, match="JointState.velocity has 0 values"):
        reader.joints(serialize_message(message))
    # the base from the template and from a message object; the state from either
    base_ns, base = reader.base(sim["base"].serialize(ns, pose=pose, twist=child_twist))
    raw = serialize_message(conv.odometry_message(ns, "world", "base_link", placement, twist))
    other_ns, other = reader.base(raw)
    assert base_ns == other_ns == ns
    for got, expected in zip(other, base, strict=True):
        np.testing.assert_array_equal(got, expected)
    state = conv.robot_state(q, v, *base)
    np.testing.assert_allclose(state.base_twist, twist, atol=1e-12)  # world axes again
    np.testing.assert_allclose(state.R_world_base, placement.rotation, atol=1e-12)
    with pytest.raises(ValueError, match="not a unit quaternion"):
        conv.robot_state(q, v, base.position, 2 * base.orientation, base.twist)
    # a wrench in another frame is read with its frame (the controller rejects it)
    assert reader.wrench(sim["wrench"].serialize(ns, wrench=w)) == (ns, ("ee", pytest.approx(w)))
    frame, wrench = reader.wrench(serialize_message(conv.wrench_stamped_message(ns, "tool0", w)))[
        1
    ]
    assert frame == "tool0"
    np.testing.assert_array_equal(wrench, w)
    # a padding byte that is not the template's: not this layout, deserialized
    raw = bytearray(sim["wrench"].serialize(ns, wrench=w))
    pad = len(raw) - 6 * 8 - 1  # the last byte before the doubles (the frame id's padding)
    raw[pad] ^= 0xFF
    assert reader._wrench.read(bytes(raw)) is None


def _mixed_messages() -> dict[str, list[bytes]]:
    """Per kind, the nodes' layout at several stamps (NaN values too) among other layouts:
    another frame, joint order or joint count, a foreign serializer's padding, an untagged
    command and a tag past int64."""
    ns = [0, 1_000_000, 2**31 * 1_000_000_000 - 1, 59_999_000_000]
    joints, odometry = (
        templates.joint_state_template(NAMES),
        templates.odometry_template("world", "base_link"),
    )
    wrench, command = templates.wrench_template("ee"), templates.command_template(7)
    q, v, tau = RNG.normal(size=(3, 7))
    q[2] = np.nan
    placement, twist = pin.SE3.Random(), RNG.normal(size=6)
    pose, child_twist = conv.odometry_fields(placement, twist)
    w = RNG.normal(size=6)
    padded = bytearray(wrench.serialize(5, wrench=w))
    padded[len(padded) - 6 * 8 - 1] ^= 0xFF
    long_tag = conv.command_message(tau, 1)
    long_tag.layout.dim[0].label = f"{COMMAND_TAG}{10**19 - 1}"  # past int64
    return {
        "joints": [joints.serialize(t, position=q + t, velocity=v, effort=tau) for t in ns]
        + [
            serialize_message(conv.joint_state_message(7, NAMES[::-1], q, v, tau)),
            serialize_message(JointState(name=NAMES[:6], position=q, velocity=v, effort=tau)),
        ],
        "base": [odometry.serialize(t, pose=pose, twist=child_twist) for t in ns]
        + [serialize_message(conv.odometry_message(9, "map", "base_link", placement, twist))],
        "wrench": [wrench.serialize(t, wrench=w * t) for t in ns] + [bytes(padded)],
        "command": [command.serialize(t, data=tau + t) for t in ns]
        + [
            serialize_message(conv.command_message(tau, 3)),
            serialize_message(long_tag),
            serialize_message(Float64MultiArray(data=list(tau))),
        ],
    }


def test_reading_all_at_once_is_reading_each():
    """read_all (a bag's topic at once) decides and reads as read, message by message."""
    layouts = {
        "joints": templates.joint_state_template(NAMES),
        "base": templates.odometry_template("world", "base_link"),
        "wrench": templates.wrench_template("ee"),
        "command": templates.command_template(7),
    }
    for kind, raws in _mixed_messages().items():
        template = layouts[kind]
        each = [template.read(raw) for raw in raws]
        matched, ns, blocks = template.read_all(raws)
        assert matched.tolist() == [one is not None and one[0] < 2**63 for one in each], kind
        assert 0 < matched.sum() < len(raws), kind  # both kinds of message are in the mix
        kept = [one for one in each if one is not None and one[0] < 2**63]
        assert ns.tolist() == [one[0] for one in kept]
        for block, values in blocks.items():
            np.testing.assert_array_equal(values, [one[1][block] for one in kept])


def test_a_bag_reads_the_same_at_the_offsets_as_deserialized(tmp_path, monkeypatch):
    """read_run with the templates' fast path gives the RunData of deserializing every
    message (stamps, rows in the bag's order, NaN included)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from space_robot_impedance import topics
    from space_robot_impedance.study.runs import bag_analysis

    store = get_typestore(Stores.ROS2_JAZZY)
    topic_of = {
        "joints": topics.JOINT_STATES,
        "base": topics.BASE_ODOM,
        "wrench": topics.WRIST_WRENCH,
        "command": topics.COMMANDS,
    }
    with Writer(tmp_path / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        for kind, raws in _mixed_messages().items():
            topic = topic_of[kind]
            connection = writer.add_connection(topic.name, topic.type, typestore=store)
            for k, raw in enumerate(raws):
                writer.write(connection, k, raw)
    read_all, fast_reads = templates.MessageTemplate.read_all, []

    def counted(self, raws):
        matched, *rest = read_all(self, raws)
        fast_reads.append(0 < matched.sum() < len(raws))
        return matched, *rest

    monkeypatch.setattr(templates.MessageTemplate, "read_all", counted)
    fast = bag_analysis.read_run(tmp_path / "bag")
    assert fast_reads == [True] * 4  # each topic read at the offsets and deserialized
    # a topic whose first message no template fits (no joints) is deserialized
    with Writer(tmp_path / "empty", version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        topic = topics.COMMANDS
        connection = writer.add_connection(topic.name, topic.type, typestore=store)
        for k, stamp in enumerate((0, 1, 2, 2)):  # the last a stamp twice (a re-offer's answer)
            message = conv.command_message(np.zeros(0), stamp)
            writer.write(connection, k, serialize_message(message))
    empty = bag_analysis.read_run(tmp_path / "empty")
    assert empty.data["command"].shape == (4, 0)
    assert empty.time["command"].tolist() == [0, 1e-9, 2e-9, 2e-9]
    assert empty.repeats == {topic.name: 1} and empty.counts == {topic.name: 4}
    monkeypatch.setattr(bag_analysis, "_layout", lambda kind, first: None)
    slow = bag_analysis.read_run(tmp_path / "bag")
    assert fast.data.keys() == slow.data.keys() == set(topic_of)
    assert fast.repeats == slow.repeats
    for kind in topic_of:
        np.testing.assert_array_equal(fast.time[kind], slow.time[kind])
        np.testing.assert_array_equal(fast.data[kind], slow.data[kind])
