"""impedance_controller as its own process against scripted state and wrench publishers."""

from __future__ import annotations

import signal
import tempfile
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from helpers import cached_scenario
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from ros_harness import READER_QOS as QOS
from ros_harness import node_process, spin_until
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.ros import conversions as conv

pytestmark = [pytest.mark.ros, pytest.mark.usefixtures("ros")]

CONTROLLER = "space_robot_impedance.ros.impedance_controller"
CONTROLLER_NAME = "impedance_controller"
FILES = scenario_files("recommended", "case1")


@pytest.fixture(scope="module")
def reference():
    """The scenario in-process: the same files, the same state the test publishes."""
    return cached_scenario(FILES)


def _params_files(nominal_horizon: float = 1.0):
    """The scenario's files, and no pre-contact phase: these tests publish t = 0 as the
    contact (the controller then runs untared, as behind another simulator). They publish
    less than a second of states: a nominal prediction as long as that (start-up CPU). (A
    file, as -p would not override one.)"""
    no_phase = Path(tempfile.mkdtemp()) / "no_pre_contact.yaml"
    no_phase.write_text(
        f"impedance_controller:\n  ros__parameters:\n    nominal_horizon: {nominal_horizon}\n"
        "    grasp:\n      contact_time: 0.0\n"
    )
    return [arg for path in [*FILES, str(no_phase)] for arg in ("--params-file", path)]


class Peer:
    """Publishes states and wrenches like the sim; collects the controller's commands."""

    def __init__(self):
        self.node = rclpy.create_node("test_peer")
        self.joints = self.node.create_publisher(JointState, "/joint_states", QOS)
        self.base = self.node.create_publisher(Odometry, "/base/odom", QOS)
        self.wrench = self.node.create_publisher(WrenchStamped, "/ft_sensor/wrench", QOS)
        self.commands: list[Float64MultiArray] = []
        self.node.create_subscription(
            Float64MultiArray, "/effort_controller/commands", self.commands.append, QOS
        )
        self.diagnostics: list[DiagnosticStatus] = []
        self.node.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            lambda m: self.diagnostics.extend(
                s for s in m.status if s.hardware_id == CONTROLLER_NAME
            ),
            QOS,
        )

    def wait_for_controller(self, timeout=30.0):
        return spin_until(
            self.node,
            lambda: (
                self.joints.get_subscription_count() > 0
                and self.node.count_publishers("/effort_controller/commands") > 0
            ),
            timeout,
        )

    def publish(
        self,
        scenario,
        ns,
        effort,
        wrench_ee,
        parts=("joints", "base", "wrench"),
        frame="ee",
        positions=None,
    ):
        state = scenario.plant.state()
        robot = scenario.sim.robot
        if "joints" in parts:
            self.joints.publish(
                conv.joint_state_message(
                    ns,
                    robot.joint_names,
                    state.joint_positions if positions is None else positions,
                    state.joint_velocities,
                    effort,
                )
            )
        if "base" in parts:
            import pinocchio as pin

            placement = pin.XYZQUATToSE3(np.r_[state.base_position, state.base_orientation])
            self.base.publish(
                conv.odometry_message(ns, "world", "base_link", placement, state.base_twist)
            )
        if "wrench" in parts:
            msg = WrenchStamped()
            msg.header.stamp, msg.header.frame_id = conv.stamp(ns), frame
            msg.wrench = conv.wrench_message(wrench_ee)
            self.wrench.publish(msg)

    def spin(self, predicate, timeout=10.0):
        return spin_until(self.node, predicate, timeout)

    def set_parameter(self, name, values):
        client = self.node.create_client(SetParameters, "/impedance_controller/set_parameters")
        assert client.wait_for_service(timeout_sec=10.0)
        value = ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=list(values)
        )
        future = client.call_async(
            SetParameters.Request(parameters=[ParameterMsg(name=name, value=value)])
        )
        assert self.spin(future.done)
        return future.result().results[0]


@pytest.fixture
def peer():
    made = Peer()
    yield made
    made.node.destroy_node()


def _expected(reference, effort, wrench_ee, gains=None):
    """The core controller's answer to the same inputs (a fresh controller, like the node's)."""
    scenario = cached_scenario(FILES, gains or {})
    state = reference.plant.state()
    return scenario.controller.step(state, scenario.plan.reference(0.0), wrench_ee, effort).tau


def test_command_equals_the_core_and_waits_for_a_complete_state(peer, reference):
    effort = np.linspace(-0.3, 0.3, 7)
    wrench_ee = reference.plant.internal_wrench(effort, frame="ee")
    with node_process(CONTROLLER, *_params_files()) as ctl:
        assert peer.wait_for_controller(), ctl.output()
        peer.publish(reference, 0, effort, wrench_ee, parts=("joints", "base"))
        assert not peer.spin(lambda: peer.commands, 1.0), "commanded without the wrench"
        peer.publish(reference, 0, effort, wrench_ee, parts=("wrench",))
        assert peer.spin(lambda: peer.commands), ctl.output()
        tau, answers = conv.parse_command(peer.commands[0])
        assert answers == 0
        np.testing.assert_allclose(
            tau, _expected(reference, effort, wrench_ee), rtol=1e-12, atol=1e-12
        )
        assert ctl.stop(signal.SIGTERM) == 0 and "Traceback" not in ctl.output()


@pytest.mark.parametrize(
    "bad, warning",
    [
        ({"frame": "tool0"}, "wrench in frame 'tool0' rejected"),
        ({"positions": np.full(7, np.nan)}, "non-finite joint state"),
        ({"wrench_ee": np.full(6, np.inf)}, "non-finite wrench"),
    ],
)
def test_bad_inputs_are_dropped_and_warned(peer, reference, bad, warning):
    effort, wrench_ee = np.zeros(7), np.zeros(6)
    kwargs = {"wrench_ee": wrench_ee, **bad}
    with node_process(CONTROLLER, *_params_files()) as ctl:
        assert peer.wait_for_controller(), ctl.output()
        peer.publish(reference, 0, effort, **kwargs)
        assert not peer.spin(lambda: peer.commands, 1.5)
        assert peer.spin(lambda: warning in ctl.output(), 5.0), ctl.output()
        peer.publish(reference, 1_000_000, effort, wrench_ee)  # a good state is answered
        assert peer.spin(lambda: peer.commands), ctl.output()
        # /diagnostics: the drop counted and warned, or a non-finite state an error while it
        # lasts; then, with good states only, back to OK
        level = DiagnosticStatus.ERROR if "state" in warning else DiagnosticStatus.WARN
        assert peer.spin(
            lambda: any(
                d.level == level and "dropped inputs" in d.message for d in peer.diagnostics
            ),
            5.0,
        ), [(d.level, d.message) for d in peer.diagnostics]
        seen = len(peer.diagnostics)
        peer.publish(reference, 2_000_000, effort, wrench_ee)
        assert peer.spin(lambda: peer.commands and len(peer.commands) == 2), ctl.output()

        def values(d) -> dict[str, str]:
            return {kv.key: kv.value for kv in d.values}

        # a report may fall between the state and its command: wait for one after both
        assert peer.spin(
            lambda: any(
                d.level == DiagnosticStatus.OK and values(d)["commands"] == "2"
                for d in peer.diagnostics[seen:]
            ),
            5.0,
        ), [(d.level, d.message, values(d)) for d in peer.diagnostics]
        assert values(peer.diagnostics[-1])["dropped_inputs"] == "1"


def test_joint_state_with_missing_fields_is_dropped(peer, reference):
    with node_process(CONTROLLER, *_params_files()) as ctl:
        assert peer.wait_for_controller(), ctl.output()
        msg = conv.joint_state_message(
            0, reference.sim.robot.joint_names, np.zeros(7), np.zeros(7), np.zeros(7)
        )
        msg.velocity = []
        peer.joints.publish(msg)
        peer.publish(reference, 0, np.zeros(7), np.zeros(6), parts=("base", "wrench"))
        assert not peer.spin(lambda: peer.commands, 1.5)
        assert peer.spin(lambda: "JointState.velocity has 0 values" in ctl.output(), 5.0), (
            ctl.output()
        )


def test_live_gain_change_is_validated_and_applied(peer, reference):
    effort, wrench_ee = np.zeros(7), reference.plant.internal_wrench(np.zeros(7), frame="ee")
    with node_process(CONTROLLER, *_params_files()) as ctl:
        assert peer.wait_for_controller(), ctl.output()
        refused = peer.set_parameter("gains.K_d", [100.0, 100.0, -1.0, 500.0, 500.0, 500.0])
        assert not refused.successful and "gains.K_d" in refused.reason and "> 0" in refused.reason
        stiff = [400.0, 400.0, 400.0, 900.0, 900.0, 900.0]
        assert peer.set_parameter("gains.K_d", stiff).successful
        # off the plan, so that the stiffness matters
        positions = reference.plant.state().joint_positions + 0.01
        peer.publish(reference, 0, effort, wrench_ee, positions=positions)
        assert peer.spin(lambda: peer.commands), ctl.output()
    scenario = cached_scenario(FILES, {"gains.K_d": stiff})
    state = reference.plant.state()
    state.joint_positions = positions
    expected = scenario.controller.step(state, scenario.plan.reference(0.0), wrench_ee, effort).tau
    np.testing.assert_allclose(
        conv.parse_command(peer.commands[0])[0], expected, rtol=1e-12, atol=1e-12
    )


def test_bad_parameter_exits_2(tmp_path):
    # a node's own section in a file wins over -p (which acts as /**): override with a file
    bad = tmp_path / "bad.yaml"
    bad.write_text("impedance_controller:\n  ros__parameters:\n    task_frame: body\n")
    with node_process(CONTROLLER, *_params_files(), "--params-file", str(bad)) as ctl:
        ctl.process.wait(60)
        assert ctl.process.returncode == 2
        assert "parameter 'task_frame' = 'body'" in ctl.output()


def test_effort_is_reordered_by_name_and_bad_samples_never_stick(peer, reference):
    """A joint state in another order is the same state; a NaN or absurd effort, or an
    absurd wrench, costs at most that one sample: the estimate is not poisoned, and every
    later command equals the core's for the samples that were used."""
    robot = reference.sim.robot
    state = reference.plant.state()
    effort = np.linspace(-0.3, 0.3, 7)
    wrench_ee = reference.plant.internal_wrench(effort, frame="ee")
    core = cached_scenario(FILES)

    def core_answer(t, held):
        return core.controller.step(state, core.plan.reference(t), wrench_ee, held).tau

    order = np.arange(7)[::-1]
    with node_process(CONTROLLER, *_params_files()) as ctl:
        assert peer.wait_for_controller(), ctl.output()
        reversed_state = conv.joint_state_message(
            0,
            [robot.joint_names[i] for i in order],
            state.joint_positions[order],
            state.joint_velocities[order],
            effort[order],
        )
        peer.joints.publish(reversed_state)
        peer.publish(reference, 0, effort, wrench_ee, parts=("base", "wrench"))
        assert peer.spin(lambda: len(peer.commands) == 1), ctl.output()
        expected = [core_answer(0.0, effort)]
        for k, bad_effort in ((1, np.full(7, np.nan)), (2, np.full(7, 1e300))):
            peer.publish(reference, k * 1_000_000, bad_effort, wrench_ee)
            assert peer.spin(lambda k=k: len(peer.commands) == k + 1), ctl.output()
            expected.append(core_answer(k * 1e-3, expected[-1]))  # held = its own last command
        peer.publish(reference, 3_000_000, effort, np.full(6, 1e300))  # absurd wrench: dropped
        assert not peer.spin(lambda: len(peer.commands) == 4, 1.0)
        assert "beyond wrench_limit" in ctl.output()
        peer.publish(reference, 4_000_000, effort, wrench_ee)
        assert peer.spin(lambda: len(peer.commands) == 4), ctl.output()
        expected.append(core_answer(4e-3, effort))
    assert "is not a plausible torque" in ctl.output()
    for command, tau in zip(peer.commands, expected, strict=True):
        np.testing.assert_allclose(conv.parse_command(command)[0], tau, rtol=1e-12, atol=1e-12)


def test_a_state_sent_again_gets_the_same_answer(peer, reference):
    effort, wrench_ee = np.zeros(7), reference.plant.internal_wrench(np.zeros(7), frame="ee")
    with node_process(CONTROLLER, *_params_files()) as ctl:
        assert peer.wait_for_controller(), ctl.output()
        peer.publish(reference, 0, effort, wrench_ee)
        assert peer.spin(lambda: len(peer.commands) == 1), ctl.output()
        peer.publish(reference, 0, effort, wrench_ee)  # re-offered (pause, reset)
        assert peer.spin(lambda: len(peer.commands) == 2), ctl.output()
    assert list(peer.commands[0].data) == list(peer.commands[1].data)
    assert conv.parse_command(peer.commands[1])[1] == 0


def test_the_controller_says_when_the_states_stop(peer, reference):
    with node_process(CONTROLLER, *_params_files(), "-p", "input_timeout:=0.5") as ctl:
        assert peer.wait_for_controller(), ctl.output()
        peer.publish(reference, 0, np.zeros(7), np.zeros(6))
        assert peer.spin(lambda: "no joint state for" in ctl.output(), 5.0), ctl.output()


def test_sync_latest_commands_at_its_rate_from_inputs_at_their_own(peer, reference):
    """sync: latest against separate sources: joint states at ~1 kHz with jitter, odometry at
    100 Hz, the wrench at 500 Hz, stamped on the wall clock like a driver's. Commands come at
    the control rate (200 Hz here), each answering the newest joint state, equal to the core
    controller's for those inputs at that plan time; with the inputs stopped, commands stop."""
    import time

    WINDOW = 3.0  # s: long enough that a loaded machine's one slow moment is not the count
    sync_file = Path(tempfile.mkdtemp()) / "sync_latest.yaml"
    sync_file.write_text(
        "/**:\n  ros__parameters:\n    control_period: 0.005\n"
        "impedance_controller:\n  ros__parameters:\n    sync: latest\n"
        "    use_sim_time: false\n"  # this test stamps on the wall clock, as a driver does
    )
    effort = np.linspace(-0.3, 0.3, 7)
    wrench_ee = reference.plant.internal_wrench(effort, frame="ee")
    rng = np.random.default_rng(3)
    published: list[int] = []
    with node_process(CONTROLLER, *_params_files(), "--params-file", str(sync_file)) as ctl:
        assert peer.wait_for_controller(), ctl.output()
        clock = peer.node.get_clock()
        start = due = time.monotonic()
        last = {"base": -1.0, "wrench": -1.0}
        while time.monotonic() - start < WINDOW:
            ns = clock.now().nanoseconds
            parts = ["joints"]
            for kind, period in (("base", 0.01), ("wrench", 0.002)):
                if time.monotonic() - last[kind] >= period:
                    parts.append(kind)
                    last[kind] = time.monotonic()
            peer.publish(reference, ns, effort, wrench_ee, parts=tuple(parts))
            published.append(ns)
            for _ in range(2):  # the commands since (at most one per period)
                rclpy.spin_once(peer.node, timeout_sec=0.0)
            # sleep, not spin, until the next state: a busy peer would take the controller's core
            due += rng.uniform(0.0006, 0.0012)
            time.sleep(max(0.0, due - time.monotonic()))
        peer.spin(lambda: False, 0.3)
        count = len(peer.commands)
        peer.spin(lambda: False, 0.5)  # nothing fresh any more: no command
        assert len(peer.commands) - count <= 2, "commanded on stale inputs"
        assert "Traceback" not in ctl.output()
    tags = np.array([conv.parse_command(c)[1] for c in peer.commands])
    # a period can be answered only if the peer sent a state in it, and the control timer is
    # on the wall clock: on a loaded machine it fires late and the Python peer misses periods.
    # What does not depend on the machine: never more than one command a period (nor one per
    # state, 1 ms apart), and commands at the order of the rate, not a tenth of it.
    answerable = len(np.unique(np.array(published) // 5_000_000))
    assert 0.3 * answerable <= len(tags) <= 1.2 * WINDOW / 0.005 + 5, (len(tags), answerable)
    assert set(tags) <= set(published) and np.all(np.diff(tags) >= 0)
    assert np.median(np.diff(tags)) * 1e-9 >= 0.004  # one period or more between commands
    scenario = cached_scenario(FILES)
    for command in peer.commands[:: max(1, len(peer.commands) // 20)]:
        tau, tag = conv.parse_command(command)
        expected = scenario.controller.step(
            reference.plant.state(),
            scenario.plan.reference((tag - tags[0]) * 1e-9),
            wrench_ee,
            effort,
            adapt=False,
        ).tau
        np.testing.assert_allclose(tau, expected, rtol=1e-10, atol=1e-10)


def test_world_frame_names_the_controllers_world_axes_telemetry(peer, reference):
    """One world_frame for both nodes (common.yaml's /**): the controller stamps its
    world-axes telemetry with it."""
    layer = Path(tempfile.mkdtemp()) / "map_frame.yaml"
    layer.write_text("/**:\n  ros__parameters:\n    world_frame: map\n")
    used: list[WrenchStamped] = []
    peer.node.create_subscription(WrenchStamped, "/impedance/wrench_used", used.append, QOS)
    effort = np.zeros(7)
    wrench_ee = reference.plant.internal_wrench(effort, frame="ee")
    with node_process(CONTROLLER, *_params_files(), "--params-file", str(layer)) as ctl:
        assert peer.wait_for_controller(), ctl.output()
        peer.publish(reference, 0, effort, wrench_ee)
        assert peer.spin(lambda: used), ctl.output()
    assert used[0].header.frame_id == "map"


def test_the_nominal_telemetry_spans_nominal_horizon_then_holds(peer, reference):
    """/impedance/nominal_wrench is the planner's prediction (from the contact, here t = 0)
    up to its first sample at or past ``nominal_horizon``, and that sample after it."""
    from space_robot_impedance.core.planner import predict_nominal
    from space_robot_impedance.ros.impedance_controller import NOMINAL_DT
    from space_robot_impedance.ros.qos import message_class
    from space_robot_impedance.topics import NOMINAL_WRENCH, TELEMETRY_TOPICS

    horizon, period_ns = 0.05, 10_000_000  # the telemetry's period: every 10 ms
    seen: dict[int, np.ndarray] = {}

    def on_nominal(msg: WrenchStamped) -> None:
        seen[conv.nanoseconds(msg.header.stamp)] = conv.wrench_from_message(msg.wrench)

    for topic in TELEMETRY_TOPICS:  # every one matched: the controller waits for them
        callback = on_nominal if topic is NOMINAL_WRENCH else (lambda m: None)
        peer.node.create_subscription(message_class(topic.type), topic.name, callback, QOS)
    effort = np.zeros(7)
    wrench_ee = reference.plant.internal_wrench(effort, frame="ee")
    args = ("-p", "wait_for_subscribers:=1")
    with node_process(CONTROLLER, *_params_files(horizon), *args) as ctl:
        assert peer.wait_for_controller(), ctl.output()
        stamps = [k * period_ns for k in range(11)]  # 0 to 0.1 s
        for ns in stamps:
            peer.publish(reference, ns, effort, wrench_ee)
            assert peer.spin(lambda ns=ns: ns in seen, 10.0), ctl.output()
    config = reference.controller_config
    full = predict_nominal(
        config.robot, config.estimated_target, config.grasp, reference.plan, 0.2, NOMINAL_DT
    )
    last = NOMINAL_DT * np.ceil(horizon / NOMINAL_DT - 1e-9)  # 0.06: the first at or past it
    for ns in stamps:
        t = ns * 1e-9
        np.testing.assert_allclose(
            seen[ns], full.wrench_at(min(t, last)), rtol=0, atol=1e-9, err_msg=f"t = {t}"
        )
    # the held value is not what the prediction goes on to: the test sees the horizon
    assert np.abs(full.wrench_at(0.1) - full.wrench_at(last)).max() > 1e-6
