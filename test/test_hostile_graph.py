"""The nodes on a graph they share with strangers: stray publishers on every input and on the
command topic, a second simulator, signals, a disk that refuses writes. The simulator and
the controller run as their own processes in this worker's ROS domain; a stray node in this
process reacts to the simulator's messages within a window of the run, where a stray can do
the most harm (right after the state the simulator waits on). Each disturbed run must end
identical to an undisturbed one, to the bit, with the counters naming what was dropped."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time
from collections import deque

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from ros_harness import READER_QOS as QOS
from ros_harness import (
    collect_joints,
    diagnosed,
    node_diagnostics,
    node_process,
    sim_and_controller,
    sim_status,
    spin_until,
)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from space_robot_impedance.params.resources import recorder_environment
from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.ros import conversions as conv
from space_robot_impedance.study.runs.bag_analysis import read_run

pytestmark = [pytest.mark.ros, pytest.mark.slow]

MS = 1_000_000
#: 0.2 s of pre-contact phase, then 0.25 s of the run; the strays act from 0.25 to 0.35 s
MAX_SIM_TIME = 0.45
STEPS = int(round(MAX_SIM_TIME * 1e3))
WINDOW = range(250 * MS, 350 * MS)
SIM_ARGS = ("-p", f"max_sim_time:={MAX_SIM_TIME}", "-p", "command_timeout:=0.2")


class Stray:
    """Publishers on the run's topics that are not the run's, and what they sent."""

    def __init__(self, node) -> None:
        self.node = node
        self.sent = 0
        self.joints = node.create_publisher(JointState, "/joint_states", QOS)
        self.base = node.create_publisher(Odometry, "/base/odom", QOS)
        self.wrench = node.create_publisher(WrenchStamped, "/ft_sensor/wrench", QOS)
        self.commands = node.create_publisher(
            Float64MultiArray, "/effort_controller/commands", QOS
        )

    def on(self, topic: str, kind: type, react) -> None:
        """``react(msg)`` for each of the simulator's messages on ``topic`` in WINDOW."""

        def callback(msg) -> None:
            if conv.nanoseconds(msg.header.stamp) in WINDOW:
                react(msg)

        self.node.create_subscription(kind, topic, callback, QOS)

    def publish(self, publisher, msg) -> None:
        publisher.publish(msg)
        self.sent += 1


def _nan_joint_state(stray: Stray) -> None:
    def react(msg: JointState) -> None:
        if np.isfinite(msg.position).all():  # the simulator's, not our own
            msg.position = [float("nan")] * len(msg.position)
            stray.publish(stray.joints, msg)

    stray.on("/joint_states", JointState, react)


def _future_joint_state(stray: Stray) -> None:
    def react(msg: JointState) -> None:
        msg.header.stamp = conv.stamp(conv.nanoseconds(msg.header.stamp) + 10**15)  # +1e6 s
        stray.publish(stray.joints, msg)

    stray.on("/joint_states", JointState, react)


def _huge_wrench(stray: Stray) -> None:
    def react(msg: WrenchStamped) -> None:
        if abs(msg.wrench.force.x) < 1e299:
            msg.wrench.force.x = 1e300
            stray.publish(stray.wrench, msg)

    stray.on("/ft_sensor/wrench", WrenchStamped, react)


def _copies_of(topic: str, kind: type, attribute: str):
    """Each of the simulator's messages re-published with the four before it: a flood of
    copies of its own messages, old states among them."""

    def disturb(stray: Stray) -> None:
        last: deque = deque(maxlen=5)
        publisher = getattr(stray, attribute)

        def react(msg) -> None:
            stamp = conv.nanoseconds(msg.header.stamp)
            if last and stamp <= conv.nanoseconds(last[-1].header.stamp):
                return  # one of ours, or the simulator's state offered again
            last.append(msg)
            for copy in last:
                stray.publish(publisher, copy)

        stray.on(topic, kind, react)

    return disturb


def _foreign_commands(stray: Stray) -> None:
    """After each state: an untagged zero command, one with a malformed tag, an untagged
    NaN and an untagged one of the wrong length."""

    def react(msg: JointState) -> None:
        n = len(msg.position)
        if not np.isfinite(msg.position).all():
            return
        malformed = conv.command_message(np.zeros(n))
        malformed.layout.dim = [MultiArrayDimension(label="answers_ns=garbage", size=n)]
        for command in (
            conv.command_message(np.zeros(n)),
            malformed,
            conv.command_message(np.full(n, np.nan)),
            conv.command_message(np.zeros(n + 2)),
        ):
            stray.publish(stray.commands, command)

    stray.on("/joint_states", JointState, react)


DISTURBANCES = {
    "a NaN joint state at each awaited stamp": (_nan_joint_state, "controller"),
    "a joint state 1e6 s ahead after each state": (_future_joint_state, "controller"),
    "a 1e300 wrench at each awaited stamp": (_huge_wrench, "controller"),
    "copies of the joint states": (_copies_of("/joint_states", JointState, "joints"), None),
    "copies of the base odometry": (_copies_of("/base/odom", Odometry, "base"), None),
    "copies of the wrench": (_copies_of("/ft_sensor/wrench", WrenchStamped, "wrench"), None),
    "foreign commands after each state": (_foreign_commands, "simulator"),
}


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _counted(counted_by: str | None, status: dict, diagnostics: list, sent: int) -> bool:
    """The node that drops the stray's messages has counted every one of them."""
    if counted_by == "controller":
        return bool(diagnostics) and int(_values(diagnostics[-1])["dropped_inputs"]) == sent
    if counted_by == "simulator":
        return status.get("foreign_commands") == sent
    return True


def _run(node, disturb=None, counted_by: str | None = None) -> tuple[dict, dict, list, int]:
    """(the states by stamp, the simulator's last status, the controller's diagnostics,
    what the stray sent). The stray reacts from this process, which a loaded machine may
    run late: the run is over once the stray has sent nothing for a second and the node
    that drops its messages has reported them (both bounded in time)."""
    seen, status, diagnostics = (
        collect_joints(node),
        sim_status(node),
        node_diagnostics(node, "impedance_controller"),
    )
    stray = Stray(node)
    with sim_and_controller(node, *SIM_ARGS) as (sim, ctl):
        if disturb is not None:
            disturb(stray)
        assert spin_until(node, lambda: status.get("finished"), 120.0), (
            sim.output()[-3000:] + ctl.output()[-3000:]
        )
        sent = [-1]

        def stray_done() -> bool:
            done = stray.sent == sent[0]
            sent[0] = stray.sent
            return done

        while not stray_done():
            spin_until(node, lambda: False, 1.0)
        spin_until(node, lambda: _counted(counted_by, status, diagnostics, stray.sent), 20.0)
        # the controller's report after its last answer
        spin_until(node, lambda: False, 2.5)
        assert ctl.stop(signal.SIGTERM) == 0 and "Traceback" not in ctl.output(), ctl.output()
    return dict(seen), dict(status), list(diagnostics), stray.sent


@pytest.fixture(scope="module")
def undisturbed(ros):
    made = rclpy.create_node("test_hostile_graph_reference")
    try:
        return _run(made)
    finally:
        made.destroy_node()


def _assert_identical(undisturbed: dict, disturbed: dict) -> None:
    stamps = [k * MS for k in range(STEPS + 1)]
    assert sorted(undisturbed) == stamps
    assert [s for s in sorted(disturbed) if s <= stamps[-1]] == stamps
    for stamp in stamps:
        np.testing.assert_array_equal(disturbed[stamp], undisturbed[stamp], err_msg=f"{stamp} ns")


@pytest.mark.timeout(300)
@pytest.mark.parametrize("name", list(DISTURBANCES))
def test_a_stray_publisher_neither_freezes_nor_drives_a_run(node, undisturbed, name):
    """The run ends (it used to wait forever, or step on a stranger's torque), equal to the
    undisturbed run; what the stray sent is counted by the node that dropped it."""
    disturb, counted_by = DISTURBANCES[name]
    states, status, diagnostics, sent = _run(node, disturb, counted_by)
    _assert_identical(undisturbed[0], states)
    assert sent >= 50, sent  # the stray acted on most states of its window
    assert status["timeouts"] == 0 and status["duplicate_answers"] == 0, status
    final = _values(diagnostics[-1])
    if counted_by == "controller":
        assert int(final["dropped_inputs"]) == sent, (sent, final)
    elif counted_by == "simulator":
        assert status["foreign_commands"] == sent and status["rejected_commands"] == 0, status
    else:  # copies of its own: the same numbers, nothing to drop
        assert int(final["dropped_inputs"]) == 0, final
    assert status["foreign_commands"] == (sent if counted_by == "simulator" else 0), status
    # a stray's samples that come after the run's last state are no plant running on: the
    # last state is never answered again
    assert int(final["commands"]) == int(_values(undisturbed[2][-1])["commands"]), final


def test_a_second_simulator_refuses_to_start_and_a_running_one_says_so(node):
    """One plant per graph: a second simulator (a second source of states and of the clock)
    exits 2 with the reason before its first step, and the run goes on; a source of both
    appearing mid-run (a bag played with its clock) is an ERROR of the running one."""
    files = [
        arg for path in scenario_files("recommended", "case1") for arg in ("--params-file", path)
    ]
    diagnostics = node_diagnostics(node)
    status = sim_status(node)
    with sim_and_controller(node, "-p", "max_sim_time:=60.0") as (first, ctl):
        assert spin_until(node, lambda: status.get("step", 0) > 10, 60.0), first.output()
        with node_process("sim_node.free_floating_sim", *files, name="second_sim") as second:
            deadline = time.monotonic() + 60.0
            while second.alive() and time.monotonic() < deadline:
                spin_until(node, lambda: False, 0.2)
            assert second.process.returncode == 2, second.output()
        assert "another simulator on this graph" in second.output(), second.output()
        assert "Not starting" in second.output() and "Traceback" not in second.output()
        step = status["step"]
        assert spin_until(node, lambda: status["step"] > step + 10, 30.0), first.output()
        clock = node.create_publisher(Clock, "/clock", QOS)
        states = node.create_publisher(JointState, "/joint_states", QOS)
        assert diagnosed(node, diagnostics, DiagnosticStatus.ERROR, "another plant", 10.0), [
            (d.level, d.message) for d in diagnostics[-3:]
        ]
        assert "another simulator on this graph" in first.output()
        node.destroy_publisher(clock)
        node.destroy_publisher(states)


def test_two_publishers_of_commands_are_named(node):
    status = sim_status(node)
    stray = Stray(node)
    with sim_and_controller(node, *SIM_ARGS) as (sim, ctl):
        assert spin_until(node, lambda: status.get("finished"), 120.0), sim.output()
        assert "2 publishers of /effort_controller/commands" in sim.output(), sim.output()
    assert stray.sent == 0 and status["foreign_commands"] == 0


def test_a_plant_other_than_the_first_is_an_error_on_the_controller(node):
    """Two plants on one graph whose states differ at the same stamps: the controller says
    ERROR and drops the samples of every stamp they disagree on (it would mix them)."""
    stray = Stray(node)
    ahead = 10  # states: the other plant's sample of a stamp must come before it is answered

    def other_plant(msg: JointState) -> None:  # the same stamps, other numbers
        if np.isfinite(msg.position).all() and msg.position[0] < 10.0:
            # the other plant leads by a few states, so that a loaded test process still
            # offers its sample while the stamp is awaited; the same numbers for a stamp
            # each time, so that the only disagreement is with the simulator's
            stamp = conv.nanoseconds(msg.header.stamp)
            msg.position = [20.0] * len(msg.position)
            for k in range(1, ahead + 1):
                msg.header.stamp = conv.stamp(stamp + k * MS)
                stray.publish(stray.joints, msg)

    diagnostics = node_diagnostics(node, "impedance_controller")
    status = sim_status(node)
    with sim_and_controller(node, "-p", "max_sim_time:=60.0", "-p", "command_timeout:=0.2") as (
        sim,
        ctl,
    ):
        assert spin_until(node, lambda: status.get("step", 0) > 250, 60.0), sim.output()
        node.create_subscription(JointState, "/joint_states", other_plant, QOS)
        assert diagnosed(
            node, diagnostics, DiagnosticStatus.ERROR, "two sources of states", 40.0
        ), (stray.sent, ctl.output()[-2000:])
        # the conflicting samples are dropped, counted; a state whose other sample this
        # (loaded) process sends too late to be seen is answered: the controller cannot
        # know of a plant it has not heard yet
        spin_until(node, lambda: False, 1.5)  # the status is 1 Hz: one from after the error
        assert int(_values(diagnostics[-1])["dropped_inputs"]) > 0, _values(diagnostics[-1])


@pytest.mark.timeout(300)
@pytest.mark.parametrize("which", ["simulator", "controller"])
def test_a_node_stopped_and_continued_counts_nothing_false(node, undisturbed, which):
    """SIGSTOP for 3 s mid-run, then SIGCONT: the run ends equal to the undisturbed one. A
    stopped simulator counts no late answer (nobody was late); a stopped controller is late
    (counted, the state offered again) but nothing is dropped, repeated as a duplicate, or
    stepped with zero torque, and the controller does not take its own stop for a silence of
    its inputs."""
    seen, status = collect_joints(node), sim_status(node)
    diagnostics = node_diagnostics(node, "impedance_controller")
    with sim_and_controller(node, *SIM_ARGS) as (sim, ctl):
        target = sim if which == "simulator" else ctl
        assert spin_until(node, lambda: 300 * MS in seen, 120.0), sim.output()
        target.process.send_signal(signal.SIGSTOP)
        time.sleep(3.0)
        target.process.send_signal(signal.SIGCONT)
        assert spin_until(node, lambda: status.get("finished"), 60.0), sim.output()
        spin_until(node, lambda: False, 1.5)  # a report after the last answer, within the
        assert ctl.stop(signal.SIGTERM) == 0 and "Traceback" not in ctl.output()
        output = ctl.output()  # input_timeout (2 s) after which the end is a silence
    _assert_identical(undisturbed[0], dict(seen))
    assert status["timeouts"] == 0 and status["duplicate_answers"] == 0, status
    assert status["foreign_commands"] == 0 and status["stale_commands"] <= 3, status
    if which == "simulator":
        assert status["late_answers"] == 0, status
    else:
        assert 1 <= status["late_answers"] <= 4, status  # 0.2, 0.4, 0.8, 1.6 s: four offers
    final = _values(diagnostics[-1])
    assert final["dropped_inputs"] == "0" and final["stale_inputs"] == "0", final
    # the simulator's silence is said; the controller's own stop is no silence of its inputs
    assert ("no joint state for" in output) is (which == "simulator"), output


def _file_size_limit(limit: int):
    def apply() -> None:  # Python ignores SIGXFSZ: a write beyond it fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


@pytest.mark.timeout(300)
def test_a_recorder_on_a_disk_that_refuses_writes_stops_cleanly_and_is_noticed(node, tmp_path):
    """A disk that refuses a write (here a file-size limit: the same EFBIG/ENOSPC error
    path as a full disk) ends the recorder with status 1 and one line naming the bag and
    the free space, no traceback; the simulator says ERROR: a reader it waited for left;
    bag_reindex --out rebuilds what reached the disk."""
    bag = tmp_path / "bag"
    diagnostics = node_diagnostics(node)
    status = sim_status(node)
    with node_process(
        "space_robot_impedance.ros.bag_recorder",
        "-p",
        f"output:={bag}",
        "-p",
        "chunk_messages:=100",
        env=recorder_environment(os.environ),
        preexec_fn=_file_size_limit(200_000),
    ) as recorder:
        assert spin_until(node, lambda: "recording" in recorder.output(), 30.0), recorder.output()
        with sim_and_controller(
            node, "-p", "max_sim_time:=30.0", "-p", "wait_for_subscribers:=2"
        ) as (sim, ctl):
            deadline = time.monotonic() + 120.0
            while recorder.alive() and time.monotonic() < deadline:
                spin_until(node, lambda: False, 0.2)
            assert recorder.process.returncode == 1, recorder.output()
            output = recorder.output()
            assert "cannot write the bag" in output and "MiB free on its disk" in output, output
            assert str(bag) in output and "Traceback" not in output, output
            assert diagnosed(
                node, diagnostics, DiagnosticStatus.ERROR, "a reader left mid-run", 10.0
            ), [(d.level, d.message) for d in diagnostics[-3:]]
            assert not status.get("finished")
    rescued = tmp_path / "rescued"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "space_robot_impedance.tools.bag_reindex",
            str(bag),
            "--out",
            str(rescued),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert read_run(rescued / bag.name).counts["/joint_states"] > 100
