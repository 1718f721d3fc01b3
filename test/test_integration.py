"""The two nodes and the recorder as separate processes over DDS, as the main job runs them:
recorded bags read back with rosbags, determinism, a controller restart, and equality with
the in-process closed loop."""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import node_process, spin_until
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.ros import conversions as conv
from space_robot_impedance.study.bag_analysis import read_run
from space_robot_impedance.study.closed_loop import Scenario
from space_robot_impedance.tools.run_scenarios import run_one

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION = 2.0
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope="module")
def node():
    rclpy.init()
    made = rclpy.create_node("test_integration")
    yield made
    made.destroy_node()
    rclpy.try_shutdown()


_recorded: dict = {}


def recorded(node, tmp_path_factory, scenario: str, force_feedback: bool, tag: str = ""):
    key = (scenario, force_feedback, tag)
    if key not in _recorded:
        out = str(tmp_path_factory.mktemp("runs"))
        result, run = run_one(scenario, out, DURATION, force_feedback, True, node)
        _recorded[key] = (result, run)
    return _recorded[key]


@pytest.mark.parametrize(
    "scenario, force_feedback", [("paper/case1", False), ("recommended/case1", True)]
)
def test_recorded_bag_has_every_message_in_sim_time(
    node, tmp_path_factory, scenario, force_feedback
):
    result, run = recorded(node, tmp_path_factory, scenario, force_feedback)
    steps = int(DURATION * 1000)
    assert result["timeouts"] == 0
    expected_types = {
        "/joint_states": "sensor_msgs/msg/JointState",
        "/ft_sensor/wrench": "geometry_msgs/msg/WrenchStamped",
        "/base/odom": "nav_msgs/msg/Odometry",
        "/target/odom": "nav_msgs/msg/Odometry",
        "/clock": "rosgraph_msgs/msg/Clock",
        "/effort_controller/commands": "std_msgs/msg/Float64MultiArray",
        "/impedance/twist": "geometry_msgs/msg/TwistStamped",
    }
    for topic, msgtype in expected_types.items():
        assert run.msgtypes[topic] == msgtype
    for topic in ("/joint_states", "/ft_sensor/wrench", "/base/odom", "/target/odom", "/clock"):
        assert run.counts[topic] == steps + 1, (topic, run.counts[topic])  # states 0..N
    assert run.counts["/effort_controller/commands"] == steps + 1  # the last state is answered too
    assert run.counts["/impedance/twist"] == int(DURATION / 0.01) + 1
    np.testing.assert_allclose(np.diff(run.time["joints"]), 1e-3, atol=1e-12)
    np.testing.assert_allclose(
        run.time["command"], run.time["joints"], atol=0
    )  # each state answered once
    with AnyReader([Path(result["bag"])]) as reader:
        frames = {}
        for connection, _, raw in reader.messages():
            if connection.topic in (
                "/ft_sensor/wrench",
                "/base/odom",
                "/target/odom",
                "/impedance/twist",
            ):
                msg = reader.deserialize(raw, connection.msgtype)
                frames.setdefault(
                    connection.topic, (msg.header.frame_id, getattr(msg, "child_frame_id", None))
                )
    assert frames == {
        "/ft_sensor/wrench": ("ee", None),
        "/base/odom": ("world", "base_link"),
        "/target/odom": ("world", "target"),
        "/impedance/twist": ("base_link", None),
    }
    assert result["momentum_drift"] < 1e-10
    error = max(result["final_velocity_error_linear"], result["final_velocity_error_angular"])
    assert error < (1e-5 if force_feedback else 5e-3), error


def test_dds_run_equals_the_in_process_closed_loop(node, tmp_path_factory):
    """Same files, same law: the ROS plumbing loses, reorders and distorts nothing."""
    _, run = recorded(node, tmp_path_factory, "recommended/case1", True)
    scenario = Scenario.from_files(
        scenario_files("recommended", "case1"), {"force_feedback": True}
    )
    result = scenario.run(DURATION + 1e-3)
    n = scenario.sim.robot.n_joints
    joints = run.data["joints"]
    assert len(joints) == len(result.time)
    np.testing.assert_allclose(run.data["command"], result.tau, rtol=0, atol=1e-10)
    np.testing.assert_allclose(
        joints[:, 2 * n :], np.vstack([np.zeros(n), result.tau[:-1]]), rtol=0, atol=1e-10
    )
    np.testing.assert_allclose(run.data["base"][:, :3], result.base_position, rtol=0, atol=1e-12)


def test_two_lockstep_runs_give_identical_payloads(node, tmp_path_factory):
    payloads = []
    for tag in ("first", "second"):
        result, _ = recorded(node, tmp_path_factory, "recommended/case2", True, tag)
        with AnyReader([Path(result["bag"])]) as reader:
            wanted = [
                c
                for c in reader.connections
                if c.topic
                in (
                    "/joint_states",
                    "/ft_sensor/wrench",
                    "/base/odom",
                    "/effort_controller/commands",
                )
            ]
            payloads.append(
                {
                    (c.topic, i): bytes(raw)
                    for i, (c, _, raw) in enumerate(reader.messages(connections=wanted))
                }
            )
    assert len(payloads[0]) == 4 * (int(DURATION * 1000) + 1)
    assert sorted(payloads[0].values()) == sorted(payloads[1].values())


def test_controller_killed_and_restarted_mid_run(node):
    files = [
        arg for path in scenario_files("recommended", "case1") for arg in ("--params-file", path)
    ]
    seen = {"joints": {}, "commands": {}}
    node.create_subscription(
        JointState,
        "/joint_states",
        lambda m: seen["joints"].__setitem__(conv.nanoseconds(m.header.stamp), np.array(m.effort)),
        QOS,
    )
    node.create_subscription(
        Float64MultiArray,
        "/effort_controller/commands",
        lambda m: seen["commands"].__setitem__(conv.parse_command(m)[1], conv.parse_command(m)[0]),
        QOS,
    )
    with node_process(
        "sim_node.free_floating_sim",
        *files,
        "-p",
        "command_timeout:=0.2",
        "-p",
        "max_sim_time:=1.5",
    ) as sim:
        with node_process(
            "space_robot_impedance.ros.impedance_controller", *files, name="controller1"
        ) as first:
            assert spin_until(node, lambda: max(seen["joints"], default=0) > 500_000_000, 60.0), (
                sim.output()
            )
            first.stop(signal.SIGKILL)
        assert spin_until(node, lambda: "zero torque" in sim.output(), 10.0)
        assert sim.alive()
        with node_process(
            "space_robot_impedance.ros.impedance_controller", *files, name="controller2"
        ) as second:
            assert spin_until(node, lambda: "reached max_sim_time" in sim.output(), 90.0), (
                second.output()
            )
            spin_until(node, lambda: False, 0.5)
        assert sim.alive()
    stamps = sorted(seen["joints"])
    assert stamps[-1] == 1_500_000_000 and np.all(np.diff(stamps) == 1_000_000)
    zero_steps, unseen = [], []
    for previous, current in zip(stamps, stamps[1:], strict=False):
        effort = seen["joints"][current]
        if previous in seen["commands"]:
            assert np.array_equal(effort, seen["commands"][previous]), (
                f"state {current} paired with another command"
            )
        elif np.array_equal(effort, np.zeros(7)):
            zero_steps.append(current)
        else:
            unseen.append(current)
    assert zero_steps  # the gap while no controller ran
    # answers this test never saw can only be the killed writer's last samples (a SIGKILLed
    # DDS writer's queue is lost to some readers); every answer of the second controller is seen
    assert all(stamp < zero_steps[0] for stamp in unseen), (unseen, zero_steps[0])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_closes_the_bag_on_signals(node, tmp_path, sig):
    bag = tmp_path / "bag"
    with node_process(
        "space_robot_impedance.ros.bag_recorder", "-p", f"output:={bag}"
    ) as recorder:
        with node_process(
            "sim_node.free_floating_sim", "-p", "mode:=free_running", "-p", "control_period:=0.01"
        ) as sim:
            assert spin_until(node, lambda: "recording" in recorder.output(), 30.0), (
                recorder.output()
            )
            spin_until(node, lambda: False, 2.0)
            assert recorder.stop(sig) == 0, recorder.output()
            assert sim.alive()
    assert "Traceback" not in recorder.output() and "bag closed" in recorder.output()
    assert (bag / "metadata.yaml").is_file()
    run = read_run(bag)
    assert run.counts["/joint_states"] > 20 and run.msgtypes["/clock"] == "rosgraph_msgs/msg/Clock"
    np.testing.assert_allclose(np.diff(run.time["joints"]), 0.01, atol=1e-12)
