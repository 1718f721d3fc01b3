"""free_floating_sim as its own process, over DDS: topics, lock-step pairing, bad input,
services, signals. A test node in this process plays the controller."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import rclpy
import rclpy.executors
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from ros_harness import READER_QOS as QOS
from ros_harness import REPO, node_diagnostics, node_process, params, spin_until
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from sim_node import FreeFloatingPlant
from space_robot_impedance.core.model import TargetParams
from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.ros import conversions as conv
from space_robot_impedance.ros.cpu_latency import DEVICE

pytestmark = [pytest.mark.ros, pytest.mark.usefixtures("ros")]

SIM = "sim_node.free_floating_sim"
RECORDER = "space_robot_impedance.ros.bag_recorder"


class Controller:
    """Collects what the sim publishes; answers states with ``policy(k, msg)`` if set."""

    def __init__(self, policy=None, tag=True):
        self.node = rclpy.create_node("test_controller")
        self.policy, self.tag = policy, tag
        self.msgs: dict[str, list] = {
            name: [] for name in ("joints", "wrench", "base", "target", "clock")
        }
        self.status: dict = {}
        self.history: list[dict] = []
        self.pub = self.node.create_publisher(
            Float64MultiArray, "/effort_controller/commands", QOS
        )
        self.node.create_subscription(JointState, "/joint_states", self._on_joints, QOS)
        for name, kind, topic in (
            ("wrench", WrenchStamped, "/ft_sensor/wrench"),
            ("base", Odometry, "/base/odom"),
            ("target", Odometry, "/target/odom"),
            ("clock", Clock, "/clock"),
        ):
            self.node.create_subscription(
                kind, topic, lambda m, n=name: self.msgs[n].append(m), QOS
            )
        self.node.create_subscription(String, "/free_floating_sim/status", self._on_status, QOS)
        self.diagnostics = node_diagnostics(self.node)

    def diagnosed(self, level, text, timeout=5.0) -> bool:
        """A /diagnostics status of this level whose message has ``text`` comes."""
        return self.spin_until(
            lambda: any(d.level == level and text in d.message for d in self.diagnostics), timeout
        )

    def _on_status(self, msg):
        self.status.update(json.loads(msg.data))
        self.history.append(json.loads(msg.data))

    def _on_joints(self, msg):
        self.msgs["joints"].append(msg)
        if self.policy is not None:
            tau = self.policy(len(self.msgs["joints"]) - 1, msg)
            if tau is not None:
                self.send(tau, conv.nanoseconds(msg.header.stamp) if self.tag else None)

    def send(self, tau, answers_ns=None):
        self.pub.publish(conv.command_message(np.asarray(tau, dtype=float), answers_ns))

    def spin_until(self, predicate, timeout=20.0):
        return spin_until(self.node, predicate, timeout)

    def call(self, service: str, timeout=10.0):
        client = self.node.create_client(Trigger, f"/free_floating_sim/{service}")
        assert client.wait_for_service(timeout_sec=timeout)
        future = client.call_async(Trigger.Request())
        assert self.spin_until(future.done, timeout)
        return future.result()

    def stamps(self, name="joints"):
        return np.array(
            [
                conv.nanoseconds(m.header.stamp if name != "clock" else m.clock)
                for m in self.msgs[name]
            ]
        )

    def close(self):
        self.node.destroy_node()


@pytest.fixture
def controller():
    made = []

    def make(policy=None, tag=True):
        made.append(Controller(policy, tag))
        return made[-1]

    yield make
    for c in made:
        c.close()


def _sine(k, _msg):
    return 2.0 * np.sin(0.01 * k + np.arange(7))


def test_lockstep_topics_frames_stamps_and_causal_wrench(controller):
    ctl = controller(_sine)
    started = time.monotonic()
    with node_process(SIM, *params(max_sim_time=0.3, clock_period=0.005)) as sim:
        assert ctl.spin_until(lambda: ctl.status.get("finished"), 30.0), sim.output()
        waited = time.monotonic() - started
        finished = len(ctl.history)
        ctl.spin_until(lambda: len(ctl.msgs["target"]) >= 31 and len(ctl.msgs["clock"]) >= 61, 5.0)
        ctl.spin_until(lambda: len(ctl.history) > finished, 5.0)  # the next 1 Hz status
    # the wall time of the stepping, from the first step to max_sim_time, frozen there
    stepping = ctl.history[finished - 1]["stepping_wall_time"]
    assert 0 < stepping < waited
    assert [h["stepping_wall_time"] for h in ctl.history[finished - 1 :]] == [stepping] * (
        len(ctl.history) - finished + 1
    )
    # states 0..300, 1 ms apart in sim time; /target/odom every target_odom_period (10 ms by
    # default), /clock every clock_period, both on the states' stamps
    periods_ms = {"joints": 1, "wrench": 1, "base": 1, "target": 10, "clock": 5}
    for name, period in periods_ms.items():
        stamps = ctl.stamps(name)
        np.testing.assert_array_equal(stamps, np.arange(0, 301, period) * 1_000_000, name)
    joints = ctl.msgs["joints"]
    assert list(joints[0].name) == [f"joint{i}" for i in range(1, 8)]
    assert ctl.msgs["wrench"][0].header.frame_id == "ee"
    base, target = ctl.msgs["base"][0], ctl.msgs["target"][0]
    assert (base.header.frame_id, base.child_frame_id) == ("world", "base_link")  # world_frame
    assert (target.header.frame_id, target.child_frame_id) == ("world", "target")
    assert ctl.status["timeouts"] == 0 and ctl.status["step"] == 300
    # lock-step pairing: the effort of state k is the command that answered state k-1
    for k in (1, 57, 300):
        np.testing.assert_allclose(joints[k].effort, _sine(k - 1, None), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(joints[0].effort, np.zeros(7))
    # the wrench of state k is the target's reaction at that state under the held torque
    from space_robot_impedance.core.model import FreeFloatingRobot

    robot = FreeFloatingRobot.from_urdf(f"{REPO}/config/chaser.urdf")
    plant = FreeFloatingPlant(robot, TargetParams(140.0, (18.0, 20.0, 22.0), (0.0, 0.0, 0.5)))
    for k in (0, 150, 300):
        plant.set_state(
            conv.robot_state_from_messages(joints[k], ctl.msgs["base"][k], robot.joint_names)
        )
        expected = plant.internal_wrench(np.asarray(joints[k].effort), frame="ee")
        np.testing.assert_allclose(
            conv.wrench_from_message(ctl.msgs["wrench"][k].wrench), expected, atol=1e-9
        )
    # base odometry twist is in the child frame (REP 105)
    state = conv.robot_state_from_messages(joints[10], ctl.msgs["base"][10], robot.joint_names)
    R = state.R_world_base
    local = conv.twist_from_message(ctl.msgs["base"][10].twist.twist)
    np.testing.assert_allclose(R @ local[3:], state.base_twist[3:])


def test_robot_description_and_markers_show_the_capture(controller):
    """/robot_description (transient local: a viewer that joins late gets it) is the URDF
    with the target as a link Pinocchio reads back; ~/markers come at markers_rate of sim
    time with the base and the target where their odometry puts them, drawn as boxes of
    the target's mass and inertia."""
    from visualization_msgs.msg import MarkerArray

    from space_robot_impedance.core.visual import equivalent_box
    from space_robot_impedance.ros.qos import LATCHED_QOS

    ctl = controller(_sine)
    markers: list = []
    ctl.node.create_subscription(MarkerArray, "/free_floating_sim/markers", markers.append, QOS)
    with node_process(SIM, *params(max_sim_time=0.3, markers_rate=50.0)) as sim:
        assert ctl.spin_until(lambda: ctl.status.get("finished"), 30.0), sim.output()
        ctl.spin_until(lambda: len(markers) >= 16, 5.0)
        late: list = []
        ctl.node.create_subscription(
            String, "/robot_description", late.append, LATCHED_QOS
        )  # after the run: only the durability delivers it
        assert ctl.spin_until(lambda: late, 10.0), sim.output()
    urdf = late[0].data
    # what scenario.launch.py gives robot_state_publisher for the same parameters
    from space_robot_impedance.params.schema import validate
    from space_robot_impedance.params.sim import SIM_PARAMETERS, SimConfig

    assert urdf == SimConfig.from_params(validate(SIM_PARAMETERS, {})).robot_description()
    model = pin.buildModelFromXML(urdf)
    assert model.existFrame("target") and model.nq == 7  # fixed base here: the 7 joints
    # every 20 ms of sim time from t = 0 to 0.3 s
    stamps = np.array([conv.nanoseconds(m.markers[0].header.stamp) for m in markers])
    np.testing.assert_array_equal(stamps, np.arange(16) * 20_000_000)
    by_stamp = {conv.nanoseconds(m.header.stamp): m for m in ctl.msgs["target"]}
    for array in markers[::5]:
        base, arm, target = array.markers
        assert (base.ns, arm.ns, target.ns) == ("base", "arm", "target")
        assert target.header.frame_id == "world" and len(arm.points) == 9  # 8 joints + ee
        odom = by_stamp[conv.nanoseconds(target.header.stamp)]
        np.testing.assert_allclose(
            conv.pose_from_message(target.pose)[0],
            conv.pose_from_message(odom.pose.pose)[0],
            atol=1e-12,
        )
    box = equivalent_box(140.0, np.array([18.0, 20.0, 22.0]))
    np.testing.assert_allclose([target.scale.x, target.scale.y, target.scale.z], box, rtol=1e-12)
    # the box has the target's moments: I_1 = m (b^2 + c^2) / 12
    assert 140.0 * (box[1] ** 2 + box[2] ** 2) / 12 == pytest.approx(18.0, rel=1e-12)


def test_tf_gives_the_base_pose_where_tf2_msgs_exists(controller):
    """world -> base_link on /tf at markers_rate, the base odometry's pose (runs only where
    tf2_msgs is importable: a full ROS install)."""
    TFMessage = pytest.importorskip("tf2_msgs.msg").TFMessage
    ctl = controller(_sine)
    received: list = []
    ctl.node.create_subscription(TFMessage, "/tf", received.append, QOS)
    with node_process(SIM, *params(max_sim_time=0.1, markers_rate=50.0)) as sim:
        assert ctl.spin_until(lambda: ctl.status.get("finished"), 30.0), sim.output()
        ctl.spin_until(lambda: len(received) >= 6, 5.0)
    base = {conv.nanoseconds(m.header.stamp): m.pose.pose for m in ctl.msgs["base"]}
    assert len(received) == 6  # t = 0, 20, ..., 100 ms
    for message in received:
        (transform,) = message.transforms
        assert (transform.header.frame_id, transform.child_frame_id) == ("world", "base_link")
        pose = base[conv.nanoseconds(transform.header.stamp)]
        assert transform.transform.translation.x == pose.position.x
        assert transform.transform.rotation == pose.orientation


def test_a_namespace_moves_every_topic_but_the_clock():
    """``-r __ns:=/robot1``: the state, command and private topics move under /robot1 (two
    robots can share a graph); /clock and /diagnostics stay global; the simulator answers its own
    namespace's commands only."""
    node = rclpy.create_node("namespace_probe")
    try:
        with node_process(SIM, "-r", "__ns:=/robot1", *params(max_sim_time=0.05)) as sim:
            wanted = {
                "/robot1/joint_states",
                "/robot1/base/odom",
                "/robot1/ft_sensor/wrench",
                "/robot1/free_floating_sim/status",
                "/robot1/robot_description",
                "/clock",
                "/diagnostics",
            }
            assert spin_until(
                node, lambda: wanted <= {n for n, _ in node.get_topic_names_and_types()}, 20.0
            ), (node.get_topic_names_and_types(), sim.output())
            names = {n for n, _ in node.get_topic_names_and_types()}
            assert "/joint_states" not in names and "/robot1/clock" not in names
            assert "/robot1/diagnostics" not in names
            # its subscription is discovered on its own schedule, maybe after the topics
            assert spin_until(
                node, lambda: node.count_subscribers("/robot1/effort_controller/commands"), 20.0
            ), sim.output()
            assert node.count_subscribers("/robot1/effort_controller/commands") == 1
            assert node.count_subscribers("/effort_controller/commands") == 0
    finally:
        node.destroy_node()


def test_waits_for_a_late_controller_then_pairs_every_step(controller):
    """State 0 is held until a controller answers it, and offered again while unanswered
    (every 10 x command_timeout), so a reader that joins late gets it too."""
    ctl = controller()
    with node_process(SIM, *params(max_sim_time=0.05, command_timeout=0.3)) as sim:
        assert ctl.spin_until(lambda: len(ctl.msgs["joints"]) >= 1 and ctl.status, 20.0), (
            sim.output()
        )
        ctl.spin_until(lambda: False, 1.0)
        assert ctl.status.get("waiting_for_first_command") and ctl.status["step"] == 0
        assert set(ctl.stamps()) == {0}  # nothing integrated without a controller
        late = controller()  # a second reader joins: it is offered state 0 too
        assert late.spin_until(lambda: len(late.msgs["joints"]) >= 1, 20.0), sim.output()
        assert late.stamps()[0] == 0
        ctl.policy = lambda k, m: np.full(7, 0.1)
        ctl.send(np.full(7, 0.1), 0)
        assert ctl.spin_until(lambda: ctl.status.get("finished"), 20.0), sim.output()
        output = sim.output()
    assert ctl.status["timeouts"] == 0
    # every offer after the first is counted and said: a bag's reader tells it from a loss
    assert ctl.status["repeated_states"] >= 1 and "state 0 offered again" in output
    assert np.count_nonzero(ctl.stamps() == 0) == 1 + ctl.status["repeated_states"]


def test_a_late_answer_is_waited_for_and_stale_ones_never_shift_the_pairing(controller):
    def policy(k, msg):
        t = conv.nanoseconds(msg.header.stamp)
        return None if t == 5_000_000 else np.full(7, t * 1e-9)  # step 5: answered late

    ctl = controller(policy)
    with node_process(SIM, *params(max_sim_time=0.02, command_timeout=0.1)) as sim:
        assert ctl.spin_until(
            lambda: "still waiting for the answer to t = 0.005" in sim.output(), 20.0
        ), sim.output()
        assert ctl.stamps()[-1] == 5_000_000  # it waits while this controller is matched
        ctl.send(np.full(7, 7.0), 3_000_000)  # stale: answers an older state
        ctl.send(np.full(7, 9.0), 5_000_000)  # the late answer to step 5
        assert ctl.spin_until(lambda: ctl.status.get("finished"), 20.0), sim.output()
    assert ctl.status["timeouts"] == 0 and ctl.status["late_answers"] >= 1
    assert ctl.status["stale_commands"] >= 1
    by_stamp = {conv.nanoseconds(m.header.stamp): np.array(m.effort) for m in ctl.msgs["joints"]}
    np.testing.assert_array_equal(by_stamp[6_000_000], np.full(7, 9.0))  # step 5: the late answer
    np.testing.assert_allclose(by_stamp[7_000_000], np.full(7, 0.006))  # step 6 got its own
    assert not any(np.any(e == 7.0) for e in by_stamp.values())


@pytest.mark.parametrize(
    "bad, counter, expected_effort",
    [
        (np.zeros(6), "rejected_commands", np.full(7, 0.2)),
        (np.r_[np.nan, np.zeros(6)], "rejected_commands", np.full(7, 0.2)),
        (np.full(7, 1e4), "saturated_commands", None),
    ],
)
def test_bad_commands_are_rejected_or_saturated_and_counted(
    controller, bad, counter, expected_effort
):
    def policy(k, msg):
        return bad if conv.nanoseconds(msg.header.stamp) == 3_000_000 else np.full(7, 0.2)

    ctl = controller(policy)
    with node_process(SIM, *params(max_sim_time=0.01)) as sim:
        assert ctl.spin_until(lambda: ctl.status.get("finished"), 20.0), sim.output()
        assert ctl.spin_until(lambda: ctl.status.get(counter, 0) == 1, 5.0), ctl.status
        if counter == "rejected_commands":
            assert "command rejected" in sim.output()
        assert ctl.diagnosed(DiagnosticStatus.WARN, f"1 {counter.replace('_', ' ')}"), [
            (d.level, d.message) for d in ctl.diagnostics
        ]

        def last() -> dict[str, str]:
            return {kv.key: kv.value for kv in ctl.diagnostics[-1].values}

        # the WARN may be a report from before the run finished; a later one must say both
        assert ctl.spin_until(lambda: last()["finished"] == "true", 5.0), last()
        assert int(last()[counter]) == 1, last()
    effort = np.array(
        next(m.effort for m in ctl.msgs["joints"] if conv.nanoseconds(m.header.stamp) == 4_000_000)
    )
    if expected_effort is None:  # saturated at the URDF effort limits
        np.testing.assert_allclose(effort, [170.0, 170.0, 100.0, 100.0, 50.0, 50.0, 50.0])
    else:
        np.testing.assert_allclose(effort, expected_effort)


def test_zero_torque_only_once_no_controller_is_matched(controller):
    ctl = controller(
        lambda k, m: np.full(7, 0.3) if conv.nanoseconds(m.header.stamp) < 2_000_000 else None
    )
    with node_process(SIM, *params(max_sim_time=0.004, command_timeout=0.1)) as sim:
        assert ctl.spin_until(lambda: ctl.status.get("step") == 2, 20.0), sim.output()
        ctl.spin_until(lambda: False, 0.5)
        assert ctl.status["step"] == 2 and ctl.status["timeouts"] == 0  # matched: it waits
        ctl.node.destroy_publisher(ctl.pub)  # the controller is gone
        assert ctl.spin_until(lambda: ctl.status.get("finished"), 20.0), sim.output()
        assert "zero torque" in sim.output()
    assert ctl.status["timeouts"] == 2
    np.testing.assert_array_equal(ctl.msgs["joints"][-1].effort, np.zeros(7))


def _first_of_each_stamp(msgs: list) -> list:
    seen, first = set(), []
    for m in msgs:
        if conv.nanoseconds(m.header.stamp) not in seen:
            seen.add(conv.nanoseconds(m.header.stamp))
            first.append(m)
    return first


def test_a_slow_controller_gives_the_same_run_as_a_fast_one(controller):
    """Lock-step is deterministic whatever the load: answers delayed past 2 x the timeout
    on some steps change nothing in what the sim publishes (the states offered again while
    it waits carry the same readings)."""

    def answer(delayed):
        late = {3_000_000, 7_000_000} if delayed else set()

        def policy(_k, msg):
            t = conv.nanoseconds(msg.header.stamp)
            if t in late:
                late.remove(t)
                time.sleep(0.25)  # command_timeout 0.1 s: offered again twice meanwhile
            return 2.0 * np.sin(0.3 * t * 1e-6 + np.arange(7))

        return policy

    runs = []
    for delayed in (False, True):
        ctl = controller(answer(delayed))
        with node_process(SIM, *params(max_sim_time=0.012, command_timeout=0.1)) as sim:
            assert ctl.spin_until(lambda c=ctl: c.status.get("finished"), 30.0), sim.output()
            ctl.spin_until(lambda c=ctl: len(c.msgs["joints"]) >= 13, 5.0)
        runs.append(ctl)
    fast, slow = runs
    assert slow.status["late_answers"] >= 2 and slow.status["timeouts"] == 0
    assert slow.status["duplicate_answers"] == 0  # answers to the offers again are expected
    assert len(slow.msgs["joints"]) == 13 + slow.status["repeated_states"]
    assert len(fast.msgs["joints"]) == len(_first_of_each_stamp(slow.msgs["joints"])) == 13
    for a, b in zip(fast.msgs["joints"], _first_of_each_stamp(slow.msgs["joints"]), strict=True):
        assert a.header.stamp == b.header.stamp
        np.testing.assert_array_equal(a.position, b.position)
        np.testing.assert_array_equal(a.velocity, b.velocity)
        np.testing.assert_array_equal(a.effort, b.effort)
    for a, b in zip(fast.msgs["wrench"], _first_of_each_stamp(slow.msgs["wrench"]), strict=True):
        assert a.wrench == b.wrench


def test_pause_resume_reset(controller):
    ctl = controller(lambda k, m: np.full(7, 0.1))
    with node_process(SIM, *params(max_sim_time=5.0)) as sim:
        assert ctl.spin_until(lambda: ctl.status.get("step", 0) > 50, 20.0), sim.output()
        assert ctl.call("pause").success
        ctl.spin_until(lambda: ctl.status.get("paused"), 5.0)
        paused_at = ctl.status["step"]
        ctl.spin_until(lambda: False, 0.5)
        assert ctl.status["step"] == paused_at
        assert ctl.call("resume").success
        assert ctl.spin_until(lambda: ctl.status.get("step", 0) > paused_at + 20, 10.0)
        first = ctl.msgs["joints"][0]
        before = len(ctl.msgs["joints"])
        assert ctl.call("reset").success
        assert ctl.spin_until(lambda: 0 in ctl.stamps()[before:], 10.0)
        again = [m for m in ctl.msgs["joints"][before:] if conv.nanoseconds(m.header.stamp) == 0][
            0
        ]
        np.testing.assert_array_equal(again.position, first.position)
        np.testing.assert_array_equal(again.velocity, first.velocity)


def test_free_running_paces_in_real_time(controller):
    """... and a /clock slower than the steps is said at start-up (timers on sim time)."""
    ctl = controller()
    with node_process(
        SIM, *params(mode="free_running", control_period=0.01, clock_period=0.05)
    ) as sim:
        assert ctl.spin_until(lambda: len(ctl.msgs["joints"]) >= 5, 20.0), sim.output()
        start = len(ctl.msgs["joints"])
        ctl.spin_until(lambda: False, 2.0)
        count = len(ctl.msgs["joints"]) - start
        output = sim.output()
    assert 100 <= count <= 260, count  # 200 expected at 100 Hz, loose for a loaded machine
    np.testing.assert_array_equal(np.diff(ctl.stamps()), 10_000_000)
    assert "free-running with clock_period = 0.05 s" in output
    clock = ctl.stamps("clock")
    assert len(clock) >= 2 and np.all(clock % 50_000_000 == 0), clock


def test_divergence_stops_stepping_and_keeps_services(controller):
    """Huge steps with torques at the limits on a 10 rad/s tumble blow the integrator up on
    purpose (within ten control periods; at Table I's rate it takes 490, too slow for a
    loaded machine)."""
    ctl = controller(
        lambda k, m: (-1.0) ** k * np.array([170.0, 170.0, 100.0, 100.0, 50.0, 50.0, 50.0])
    )
    with node_process(
        SIM, *params(control_period=0.1, physics_dt=0.01, grasp__tumble_rate=10.0)
    ) as sim:
        assert ctl.spin_until(lambda: ctl.status.get("diverged"), 30.0), (ctl.status, sim.output())
        assert "the plant diverged" in sim.output()
        assert ctl.diagnosed(DiagnosticStatus.ERROR, "the plant diverged")
        step = ctl.status["step"]
        ctl.spin_until(lambda: False, 0.5)
        assert ctl.status["step"] == step
        before = len(ctl.history)
        assert ctl.call("reset").success
        assert ctl.spin_until(
            lambda: any(not h["diverged"] and h["step"] == 0 for h in ctl.history[before:]), 5.0
        )


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_clean_exit_on_signals(controller, sig):
    ctl = controller(lambda k, m: np.zeros(7))
    with node_process(SIM) as sim:
        assert ctl.spin_until(lambda: len(ctl.msgs["joints"]) > 10, 20.0), sim.output()
        assert sim.stop(sig) == 0
        assert "Traceback" not in sim.output()


@pytest.mark.parametrize(
    "args, message",
    [
        (params(target__mass=-1.0), "parameter 'target.mass' = -1.0: must be > 0"),
        (params(target__mass=140), "parameter 'target.mass' has the wrong type"),
        (params(mode="turbo"), "parameter 'mode' = 'turbo'"),
        (params(control_period=0.0015), "whole multiple of physics_dt"),
        (params(urdf_path="missing.urdf"), "URDF not found"),
        (params(bogus=1.0), "unknown parameter 'bogus'"),
        (params(**{"grasp__joint_positions": "[0.1, 0.2]"}), "must have 7 elements"),
        (params(physics_dt=1e-9), "parameter 'physics_dt' = 1e-09: must be >= 1e-05"),
        (params(physics_dt=0.001, control_period=1.0), "'control_period' = 1.0: must be <= 0.1"),
        (params(control_period=1e-10), "'control_period' = 1e-10: must be >= 1e-05"),
        (params(command_timeout=1e-9), "'command_timeout' = 1e-09: must be >= 0.01"),
        (params(cpu_dma_latency=-5), "'cpu_dma_latency' = -5: must be -1 or 0..2e9 µs"),
        (params(target__mass=1e300), "'target.mass' = 1e+300: must be within +-1e+06"),
        (params(grasp__contact_time=1e300), "'grasp.contact_time' = 1e+300: must be <= 60.0"),
        (
            params(**{"grasp__joint_positions": "[0.2, 0.5, 0.3, 1.5, -0.3, -0.5, 4.0]"}),
            "joint 'joint7' at 4.0 rad is outside its URDF limits",
        ),
        (
            params(**{"grasp__base_orientation": "[0.0, 0.0, 0.0, 1e-6]"}),
            "must be a unit quaternion",
        ),
    ],
)
def test_bad_parameters_exit_2_naming_the_parameter(args, message):
    with node_process(SIM, *args) as sim:
        sim.process.wait(30)
        assert sim.process.returncode == 2
        assert message in sim.output()
        assert "Traceback" not in sim.output()


def _holds_the_device(pid: int) -> bool:
    fds = Path(f"/proc/{pid}/fd")
    return any(os.path.realpath(fd) == DEVICE for fd in fds.iterdir())


@pytest.mark.skipif(not os.access(DEVICE, os.W_OK), reason=f"{DEVICE} is not writable here")
def test_cpu_dma_latency_is_held_while_the_node_runs_and_only_when_asked(controller):
    """cpu_dma_latency: 0 keeps the PM QoS device open while the node runs (the value written
    is test_node_main's: the device reads the minimum over every holder, and the runner's runs
    of other tests hold one too); the node's default, -1, leaves the device alone."""
    ctl = controller()
    with node_process(SIM, *params(cpu_dma_latency=0)) as asked:
        held = "holding the CPUs' wake-up latency at 0 µs"
        assert ctl.spin_until(lambda: held in asked.output(), 30.0), asked.output()
        assert _holds_the_device(asked.process.pid)
    with node_process(SIM) as default:
        started = "lockstep, control period"
        assert ctl.spin_until(lambda: started in default.output(), 30.0), default.output()
        assert not _holds_the_device(default.process.pid)
        assert "wake-up latency" not in default.output()
        hint = "cpu_dma_latency is -1: idle CPUs may sleep between lock-step steps"
        assert ctl.spin_until(lambda: hint in default.output(), 10.0), default.output()
        assert "set cpu_dma_latency: 0" in default.output()
    assert hint not in asked.output()


@pytest.mark.parametrize(
    "module, args, shown",
    [
        (SIM, ["--params-file", "BINARY"], "not a text file"),
        (RECORDER, ["-p", "output:="], "the ROS arguments are refused"),
        (RECORDER, ["-p", "topics:=[]", "-p", "output:=OUT"], "an empty list has none"),
        (SIM, ["-p", "grasp.contact_time:=1e300"], "grasp.contact_time"),
    ],
    ids=["binary parameter file", "empty value", "empty list", "contact never happens"],
)
def test_a_command_line_the_node_cannot_use_exits_2_in_one_line(tmp_path, module, args, shown):
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(bytes(range(256)) * 2)
    given = [a.replace("BINARY", str(binary)).replace("OUT", str(tmp_path / "bag")) for a in args]
    with node_process(module, *given) as node:
        assert node.process.wait(60) == 2, node.output()
        output = node.output()
    assert "Traceback" not in output and shown in output, output
    (line,) = [x for x in output.splitlines() if shown in x]
    assert len(line) < 400, line


def test_exit_at_end_ends_the_process_once_the_last_state_is_delivered(controller):
    """exit_at_end: at max_sim_time the simulator exits with status 0 (what a launch file ends
    with), after its readers have the last state; without it, it stays up, stepping stopped."""
    ctl = controller(lambda k, m: np.zeros(7))
    with node_process(SIM, *params(max_sim_time=0.05, exit_at_end=True)) as sim:
        assert ctl.spin_until(lambda: sim.process.poll() is not None, 60.0), sim.output()
        assert sim.process.returncode == 0, sim.output()
        output = sim.output()
    assert "exit_at_end: the run is over, exiting" in output and "Traceback" not in output
    stamps = [conv.nanoseconds(m.header.stamp) for m in ctl.msgs["joints"]]
    assert max(stamps) == 50_000_000, stamps[-3:]
    ctl.status = {}
    with node_process(SIM, *params(max_sim_time=0.02)) as stays:
        assert ctl.spin_until(lambda: ctl.status.get("finished"), 60.0), stays.output()
        ctl.spin_until(lambda: False, 1.0)
        assert stays.alive(), stays.output()


def test_parameter_file_with_a_wrong_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("free_floating_sim:\n  ros__parameters:\n    target:\n      mas: 140.0\n")
    with node_process(
        SIM, "--params-file", f"{REPO}/config/common.yaml", "--params-file", str(bad)
    ) as sim:
        sim.process.wait(30)
        assert sim.process.returncode == 2
        (line,) = [x for x in sim.output().splitlines() if "unknown parameter" in x]
        named = f"parameter file {bad}, node 'free_floating_sim': unknown parameter 'target.mas'"
        assert named in line
        assert "did you mean 'target.mass'?" in line and len(line) < 300, line


def test_robot_description_text_instead_of_urdf_path(controller, tmp_path):
    """The URDF as text (xacro output) is simulated; with urdf_path too it is refused."""
    import yaml

    text = Path(REPO, "config", "chaser.urdf").read_text()
    for i in range(1, 8):
        text = text.replace(f'"joint{i}"', f'"arm_joint{i}"')
    section = {"robot_description": text, "max_sim_time": 0.01}
    given = tmp_path / "description.yaml"
    given.write_text(yaml.safe_dump({"free_floating_sim": {"ros__parameters": section}}))
    ctl = controller(lambda k, m: np.zeros(7))
    with node_process(SIM, "--params-file", str(given)) as sim:
        assert ctl.spin_until(lambda: ctl.status.get("finished"), 30.0), sim.output()
    assert list(ctl.msgs["joints"][0].name) == [f"arm_joint{i}" for i in range(1, 8)]
    both = tmp_path / "both.yaml"
    section["urdf_path"] = "chaser.urdf"
    both.write_text(yaml.safe_dump({"free_floating_sim": {"ros__parameters": section}}))
    with node_process(SIM, "--params-file", str(both)) as sim:
        assert sim.process.wait(30) == 2
        assert "'urdf_path' = 'chaser.urdf' and 'robot_description'" in sim.output()


def test_another_nodes_key_in_a_shared_section_is_warned_about_not_fatal(tmp_path):
    shared = tmp_path / "shared.yaml"
    shared.write_text("/**:\n  ros__parameters:\n    sync: latest\n    max_sim_time: 0.01\n")
    warning = "parameter 'sync' is not free_floating_sim's"
    with node_process(SIM, "--params-file", str(shared)) as sim:
        deadline = time.monotonic() + 30.0
        while warning not in sim.output() and sim.alive() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert warning in sim.output() and sim.alive(), sim.output()
        assert "configuration error" not in sim.output()


@pytest.mark.parametrize(
    "later, shown",
    [
        ("physics_dt: fast", "'physics_dt' has the wrong type"),
        ("command_timeout: '0.5'", "'command_timeout' has the wrong type"),
        ("max_sim_time: true", "'max_sim_time' has the wrong type"),
        ("sensor:\n      wrench_bias: ['a', 'b', 'c', 'd', 'e', 'f']", "'sensor.wrench_bias' has"),
    ],
)
def test_a_wrong_type_in_a_later_parameter_file_exits_2_naming_it(tmp_path, later, shown):
    layer = tmp_path / "later.yaml"
    layer.write_text(f"free_floating_sim:\n  ros__parameters:\n    {later}\n")
    with node_process(
        SIM, "--params-file", f"{REPO}/config/common.yaml", "--params-file", str(layer)
    ) as sim:
        sim.process.wait(30)
        assert sim.process.returncode == 2, sim.output()
        assert f"parameter file {layer}, node 'free_floating_sim'" in sim.output()
        assert shown in sim.output() and "Traceback" not in sim.output()


def test_a_missing_parameter_file_exits_2_naming_the_node(tmp_path):
    missing = tmp_path / "nope.yaml"
    with node_process(SIM, "--params-file", str(missing)) as sim:
        sim.process.wait(30)
        assert sim.process.returncode == 2
        expected = (
            f"[free_floating_sim] configuration error: --params-file {missing}: no such file"
        )
        assert expected in sim.output()
        assert "Traceback" not in sim.output()


@pytest.mark.parametrize(
    "module, node",
    [
        (SIM, "free_floating_sim"),
        ("space_robot_impedance.ros.impedance_controller", "impedance_controller"),
        ("space_robot_impedance.ros.bag_recorder", "bag_recorder"),
    ],
)
def test_help_prints_the_usage_and_the_parameters(module, node):
    out = subprocess.run(
        [sys.executable, "-m", module, "--help"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert f"usage: ros2 run space_robot_impedance {node}" in out.stdout
    assert f"   or: .venv/bin/{node} [--ros-args" in out.stdout
    assert (
        "parameters (name = default: description):" in out.stdout and "Traceback" not in out.stderr
    )


def test_composed_says_its_option_and_refuses_a_bad_configuration_with_status_2(tmp_path):
    """``composed --help`` names ``--record`` and where the parameter tables are; a bag
    folder that exists is the recorder's configuration error, exit 2, no traceback, and no
    other node of the process is left running."""
    command = [sys.executable, "-m", "sim_node.composed"]
    out = subprocess.run(
        [*command, "--help"], cwd=REPO, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0 and "--record BAG" in out.stdout, out
    assert "free_floating_sim --help" in out.stdout
    files = [
        arg for path in scenario_files("recommended", "case1") for arg in ("--params-file", path)
    ]
    out = subprocess.run(
        [*command, "--record", str(tmp_path), "--ros-args", *files],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out
    text = out.stdout + out.stderr
    assert "[bag_recorder] configuration error: parameter 'output'" in text
    assert "already exists" in text and "Traceback" not in text


def test_use_sim_time_on_the_simulator_does_not_deadlock_it(controller):
    ctl = controller(lambda k, m: np.zeros(7))
    with node_process(SIM, *params(use_sim_time=True, max_sim_time=0.05)) as sim:
        assert ctl.spin_until(lambda: ctl.status.get("finished"), 30.0), sim.output()


def test_two_controllers_answering_are_reported(controller):
    first = controller(lambda k, m: np.zeros(7))
    second = controller(lambda k, m: np.zeros(7))
    with node_process(SIM, *params(max_sim_time=0.2)) as sim:
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(first.node)
        executor.add_node(second.node)
        deadline = time.monotonic() + 30.0
        while not first.status.get("finished") and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        assert first.status.get("finished"), sim.output()
        assert first.status["duplicate_answers"] > 0
        assert "is more than one controller publishing commands?" in sim.output()
        assert "2 publishers of /effort_controller/commands" in sim.output()
