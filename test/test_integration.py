"""The two nodes and the recorder as separate processes over DDS, as the main job runs them:
recorded bags read back with rosbags, determinism, a controller restart, and equality with
the in-process closed loop."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from geometry_msgs.msg import InertiaStamped
from helpers import assert_rel_close, cached_scenario
from ros_harness import READER_QOS as QOS
from ros_harness import (
    SHORT_NOMINAL,
    collect_joints,
    node_process,
    sim_and_controller,
    sim_status,
    spin_until,
)
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from space_robot_impedance.core.grasp import pre_contact_steps
from space_robot_impedance.core.model import RobotState
from space_robot_impedance.core.planner import predict_nominal
from space_robot_impedance.params.resources import (
    FASTDDS_PROFILE,
    PROFILE_DRAIN_TIME,
    PROFILES_VARIABLE,
    config_path,
    dds_environment,
    recorder_environment,
)
from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.params.schema import load_parameter_files
from space_robot_impedance.ros import conversions as conv
from space_robot_impedance.ros.impedance_controller import NOMINAL_DT
from space_robot_impedance.ros.qos import subscription
from space_robot_impedance.ros.runner import UNCLEAN, run_all, run_one
from space_robot_impedance.study.runs.bag_analysis import SERIES, read_run, task_errors
from space_robot_impedance.tools.run_scenarios import build_parser, request_from_args
from space_robot_impedance.topics import ESTIMATED_INERTIA, TELEMETRY_TOPICS

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION = 2.0
# states of the pre-contact phase (common.yaml's grasp.contact_time) before the contact
CONTACT_STEPS = pre_contact_steps(
    load_parameter_files([config_path("common.yaml")], "free_floating_sim")["grasp.contact_time"],
    1e-3,
)


def _drain(node, *collections, quiet: float = 1.0, timeout: float = 30.0) -> None:
    """Spin until no collection has grown for ``quiet`` seconds (all sent was received)."""
    sizes, deadline = None, time.monotonic() + timeout
    while time.monotonic() < deadline:
        spin_until(node, lambda: False, quiet)
        now = [len(c) for c in collections]
        if now == sizes:
            return
        sizes = now


_recorded: dict = {}


def recorded(
    node, tmp_path_factory, scenario: str, force_feedback: bool, tag: str = "", composed=False
):
    key = (scenario, force_feedback, tag, composed)
    if key not in _recorded:
        out = str(tmp_path_factory.mktemp("runs"))
        started = time.monotonic()
        result, run = run_one(
            scenario, out, DURATION, force_feedback, True, node, composed=composed
        )
        # the real-time factor is the simulator's own clock of its stepping: all the
        # simulated time (the pre-contact phase, then the run) over less than the runner's
        # whole wait
        assert 0 < result["wall_time"] < time.monotonic() - started
        assert result["stepped_time"] == pytest.approx(result["contact_time"] + DURATION, abs=1e-9)
        assert result["real_time_factor"] == result["stepped_time"] / result["wall_time"]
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
    # the ideal sensor: the encoders are the ground truth, which is not sent twice
    assert not run.counts.get("/free_floating_sim/ground_truth/joint_states")
    # on a loaded machine state 0 may be offered again (no answer within 10 x command_timeout,
    # a reader that missed it): the recorder then has it twice, counted by the simulator
    repeated = result["repeated_states"]
    for topic in ("/joint_states", "/ft_sensor/wrench", "/base/odom"):
        assert run.repeats[topic] <= repeated, (topic, run.repeats[topic], repeated)
        # the pre-contact states, then states 0..N from the contact
        new = run.counts[topic] - run.repeats[topic]
        assert new == CONTACT_STEPS + steps + 1, (topic, run.counts[topic], repeated)
        if topic in SERIES:  # the analysis keeps the states from the contact on
            assert len(run.time[SERIES[topic]]) == steps + 1
    # ground truth and /clock every 10 ms (target_odom_period; the runner's clock_period);
    # /clock is no series, so its repeats are not told apart
    on_grid = (CONTACT_STEPS + steps) // 10 + 1
    assert run.counts["/target/odom"] - run.repeats["/target/odom"] == on_grid
    assert on_grid <= run.counts["/clock"] <= on_grid + repeated
    np.testing.assert_allclose(np.diff(run.time["target"]), 0.01, atol=1e-12)
    # the last state is answered too (a state offered again, once more)
    commands = "/effort_controller/commands"
    assert run.counts[commands] - run.repeats[commands] == CONTACT_STEPS + steps + 1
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
    # a bag like ros2 bag record's: zstd chunks, ros_distro jazzy, log time = header stamp,
    # readable by the mcap + mcap-ros2-support readers as by rosbags
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = Path(result["bag"])
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["ros_distro"] == "jazzy" and info["storage_identifier"] == "mcap"
    with open(next(bag.glob("*.mcap")), "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        assert {chunk.compression for chunk in reader.get_summary().chunk_indexes} == {"zstd"}
        decoded = list(reader.iter_decoded_messages(topics=["/base/odom"]))
    assert len(decoded) == run.counts["/base/odom"]
    for _, _, message, odom in decoded:
        assert message.log_time == conv.nanoseconds(odom.header.stamp)
    error = max(result["final_velocity_error_linear"], result["final_velocity_error_angular"])
    assert error < (1e-5 if force_feedback else 5e-3), error


def test_the_recorded_run_is_judged_by_every_criterion(node, tmp_path_factory):
    """summary.json and the results table carry the verdict of the bag: the telemetry's
    pose and twist errors, the stops and speed limits from the status, the singular-value
    ratio and the momentum from the joint states, the torque saturation from the commands;
    a run of a few seconds of the 20 s plan meets every criterion and is too short to be
    called converged."""
    from space_robot_impedance.ros.runner import results_table
    from space_robot_impedance.study.loop.verdict import VerdictBands

    result, _ = recorded(node, tmp_path_factory, "recommended/case1", True)
    verdict = result["verdict"]
    assert not verdict["converged"] and result["failed"] == []
    assert verdict["too_short"] == f"{DURATION:g} s run < the plan's 20 s + the 10 s window"
    names = ("max_pose_error_linear", "stop_contacts", "saturated_steps", "min_sigma_ratio")
    for name in (*names, "momentum_drift"):
        assert f"{name}_ok" in verdict
    assert verdict["max_pose_error_linear"] < 1e-6  # the ideal sensor tracks the plan exactly
    assert VerdictBands().sigma_ratio_margin < verdict["min_sigma_ratio"] < 0.2
    assert verdict["momentum_drift"] < 1e-9
    row = results_table([result]).splitlines()[-1]
    assert row.endswith("| too short |  |"), row
    # the estimate as recorded: 2 s is before the first update (six 0.5 s windows), so the
    # prior, 50 kg for the true 140 kg, and its error is in the summary and the table
    found = result["identification"]
    assert (
        found["mass"] == pytest.approx(50.0, rel=1e-12) and result["estimate"][0] == found["mass"]
    )
    assert found["mass_error"] == pytest.approx(50.0 / 140.0 - 1, rel=1e-12)
    assert "| 50.0 (-64.3%), 0.000 |" in row


def test_plot_figures_draws_a_recorded_run_with_the_status_it_recorded(
    node, tmp_path_factory, tmp_path
):
    """The bag carries the simulator's last status (the run's counters, for the figures'
    unclean-event notes), and plot_figures draws the run from the bag and the parameter
    files the runner used."""
    from space_robot_impedance.topics import PLANT_COUNTERS, SIM_COUNTERS

    result, run = recorded(node, tmp_path_factory, "recommended/case1", True)
    assert run.status["finished"]
    for name in (*SIM_COUNTERS, *PLANT_COUNTERS):
        assert run.status.get(name, 0) == result[name], name
    files = [arg for path in result["parameter_files"] for arg in ("--params-file", path)]
    out = _tool("plot_figures", "--case1", result["bag"], "--out", str(tmp_path), *files)
    assert out.returncode == 0, out.stderr
    assert sorted(path.name for path in tmp_path.iterdir()) == [
        "fig4_ee_velocity.png",
        "fig5_base_motion.png",
        "fig6_internal_wrench.png",
        "fig8_identification.png",  # the bag recorded the estimate
    ]


def test_dds_run_equals_the_in_process_closed_loop(node, tmp_path_factory):
    """Same files, same law: the ROS plumbing loses, reorders and distorts nothing."""
    _, run = recorded(node, tmp_path_factory, "recommended/case1", True)
    scenario = cached_scenario(scenario_files("recommended", "case1"), {"force_feedback": True})
    result = scenario.run(DURATION + 1e-3, record_every=1)
    n = scenario.sim.robot.n_joints
    joints = run.data["joints"]
    assert len(joints) == len(result.time)
    np.testing.assert_allclose(run.data["command"], result.tau, rtol=0, atol=1e-10)
    np.testing.assert_allclose(
        joints[:, 2 * n :], np.vstack([np.zeros(n), result.tau[:-1]]), rtol=0, atol=1e-10
    )
    np.testing.assert_allclose(run.data["base"][:, :3], result.base_position, rtol=0, atol=1e-12)
    # the nominal telemetry (predicted at the controller's start-up) is the planner's prediction
    config = scenario.controller_config
    nominal = predict_nominal(  # its first 2 s: samples do not depend on the horizon
        config.robot,
        config.estimated_target,
        config.grasp,
        scenario.plan,
        DURATION + NOMINAL_DT,
        NOMINAL_DT,
    )
    t = run.time["nominal_wrench"]
    assert len(t) == int(DURATION / 0.01) + 1 and np.array_equal(t, run.time["base_nominal"])
    expected = np.array([nominal.wrench_at(s) for s in t])
    np.testing.assert_allclose(run.data["nominal_wrench"], expected, rtol=0, atol=1e-12)
    # the base pose of the sample nearest to t: at the half-way times, either neighbour
    base = run.data["base_nominal"]

    def distance(k: np.ndarray) -> np.ndarray:
        k = k.astype(int)
        alignment = np.abs(np.sum(base[:, 3:] * nominal.base_orientation[k], axis=1))
        return np.linalg.norm(base[:, :3] - nominal.base_position[k], axis=1) + 1.0 - alignment

    nearest = np.minimum(
        distance(np.floor(t / NOMINAL_DT + 1e-9)), distance(np.ceil(t / NOMINAL_DT - 1e-9))
    )
    assert nearest.max() < 1e-12, nearest.max()


def _decoded(bag: str, topics: tuple[str, ...]) -> list[tuple]:
    """(topic, stamp or tag, values) of every message: what it means, not its padding bytes."""
    run = read_run(bag)
    rows = []
    for topic in topics:
        kind = SERIES[topic]
        rows += [
            (topic, t, tuple(row)) for t, row in zip(run.time[kind], run.data[kind], strict=True)
        ]
    return rows


def test_two_lockstep_runs_give_identical_payloads(node, tmp_path_factory):
    topics = ("/joint_states", "/ft_sensor/wrench", "/base/odom", "/effort_controller/commands")
    runs = []
    for tag in ("first", "second"):
        result, _ = recorded(node, tmp_path_factory, "recommended/case2", True, tag)
        runs.append(_decoded(result["bag"], topics))
    assert len(runs[0]) == 4 * (CONTACT_STEPS + int(DURATION * 1000) + 1)
    assert runs[0] == runs[1]


def test_a_composed_run_records_what_separate_processes_record(node, tmp_path_factory):
    """The three nodes in one process (``composed``): every series the bag has -- states,
    wrench, odometry, commands, telemetry, the estimate -- equals the separate processes'
    to the bit, stamp for stamp, the answer to the last state too."""
    separate, _ = recorded(node, tmp_path_factory, "recommended/case2", True, "first")
    composed, _ = recorded(node, tmp_path_factory, "recommended/case2", True, composed=True)
    log = Path(composed["folder"], "composed.log").read_text()
    assert "bag closed" in log and "FASTDDS_BUILTIN_TRANSPORTS is not" not in log, log
    assert not os.path.exists(os.path.join(composed["folder"], "sim.log"))
    kinds = [set(read_run(result["bag"]).data) for result in (separate, composed)]
    assert kinds[0] == kinds[1] and {"joints", "command", "estimate"} <= kinds[0], kinds
    every = tuple(topic for topic, kind in SERIES.items() if kind in kinds[0])
    runs = [_decoded(result["bag"], every) for result in (separate, composed)]
    assert len(runs[0]) > 4 * (CONTACT_STEPS + int(DURATION * 1000) + 1)
    assert runs[0] == runs[1]


def test_controller_killed_and_restarted_mid_run(node, tmp_path):
    layer = tmp_path / "short_timeout.yaml"  # a file: -p would not override common.yaml's
    layer.write_text("free_floating_sim:\n  ros__parameters:\n    command_timeout: 0.2\n")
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
        "--params-file",
        str(layer),
        "-p",
        "max_sim_time:=1.5",
    ) as sim:
        with node_process(
            "space_robot_impedance.ros.impedance_controller",
            *files,
            *SHORT_NOMINAL,
            name="controller1",
        ) as first:
            assert spin_until(node, lambda: max(seen["joints"], default=0) > 500_000_000, 60.0), (
                sim.output()
            )
            first.stop(signal.SIGKILL)
            _drain(node, seen["joints"])  # the sim stalls: it waits for an answer
            killed_at = max(seen["joints"])
        assert sim.alive()
        # the restarted controller answers only once this test's readers of its telemetry are
        # matched (wait_for_subscribers), so that this test sees its answers from the first:
        # without, a loaded machine ran 0.3 s to all of the remaining 1 s before it saw one
        for topic in TELEMETRY_TOPICS:
            subscription(node, topic, lambda m: None, QOS)
        with node_process(
            "space_robot_impedance.ros.impedance_controller",
            *files,
            *SHORT_NOMINAL,
            *("-p", "wait_for_subscribers:=1"),
            name="controller2",
        ) as second:
            assert spin_until(node, lambda: "reached max_sim_time" in sim.output(), 90.0), (
                sim.output() + second.output()
            )
            _drain(node, seen["joints"], seen["commands"])
        assert sim.alive()
    stamps = sorted(seen["joints"])
    assert stamps[-1] == 1_500_000_000 and np.all(np.diff(stamps) == 1_000_000)
    unseen = []
    for previous, current in zip(stamps, stamps[1:], strict=False):
        effort = seen["joints"][current]
        if previous in seen["commands"]:
            assert np.array_equal(effort, seen["commands"][previous]), (
                f"state {current} paired with another command"
            )
        elif not np.array_equal(effort, np.zeros(7)):  # zero: DDS saw the controller gone
            unseen.append(current)
    # answers this test never saw can only be the killed writer's last samples (a SIGKILLed
    # DDS writer's queue is lost to some readers); the second controller's are all seen, from
    # its answer to the state the simulator stalled at on
    assert killed_at in seen["commands"], (killed_at, sorted(seen["commands"])[-3:])
    assert all(stamp <= killed_at for stamp in unseen), (unseen, killed_at)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_closes_the_bag_on_signals(node, tmp_path, sig):
    bag = tmp_path / "bag"
    with _recorder(
        *("-p", f"output:={bag}", "-p", f"drain_time:={PROFILE_DRAIN_TIME}"),
    ) as recorder:
        with node_process(
            "sim_node.free_floating_sim", "-p", "mode:=free_running", "-p", "control_period:=0.01"
        ) as sim:
            assert spin_until(node, lambda: "recording" in recorder.output(), 30.0), (
                recorder.output()
            )
            # a loaded machine discovers late: the recorder's reader and the sim's writer
            # both on the graph before the 4 s it records. Both on this test's graph is not
            # both matched with each other: two clean runs recorded 0 states in 2 s (most
            # likely a missed participant announcement, which Fast DDS repeats every 3 s)
            assert spin_until(
                node,
                lambda: (
                    node.count_publishers("/joint_states") > 0
                    and node.count_subscribers("/joint_states") > 0
                ),
                30.0,
            )
            spin_until(node, lambda: False, 4.0)
            assert recorder.stop(sig) == 0, recorder.output()
            assert sim.alive()
    assert "Traceback" not in recorder.output() and "bag closed" in recorder.output()
    assert (bag / "metadata.yaml").is_file()
    run = read_run(bag)
    if run.counts["/joint_states"] <= 20:  # the whole logs (an assertion's message is cut)
        print(f"recorder:\n{recorder.output()}\nsimulator:\n{sim.output()}")
    assert run.counts["/joint_states"] > 20, run.counts
    assert run.msgtypes["/clock"] == "rosgraph_msgs/msg/Clock"
    np.testing.assert_allclose(np.diff(run.time["joints"]), 0.01, atol=1e-12)


def _recorder(*ros_args: str):
    """The package's recorder as its own process, over the transport the runner and the
    launch file give it (``recorder_environment``): the recorder these tests check is the
    one the package runs."""
    return node_process(
        "space_robot_impedance.ros.bag_recorder",
        *ros_args,
        env=recorder_environment(os.environ),
    )


def test_a_recorder_started_without_its_transport_says_how_to_get_it(tmp_path):
    """Started by hand over shared memory, the recorder warns that a stall would lose the
    rest of the bag, and names the variable; started as the package starts it, it does not."""
    warning = "FASTDDS_BUILTIN_TRANSPORTS is not UDPv4"
    for env, warned in (({"FASTDDS_BUILTIN_TRANSPORTS": "DEFAULT"}, True), (None, False)):
        bag = tmp_path / f"bag_{warned}"
        started = (
            node_process("space_robot_impedance.ros.bag_recorder", "-p", f"output:={bag}", env=env)
            if warned
            else _recorder("-p", f"output:={bag}")
        )
        with started as recorder:
            deadline = time.monotonic() + 30.0
            while "recording" not in recorder.output() and time.monotonic() < deadline:
                time.sleep(0.1)
            assert "recording" in recorder.output(), recorder.output()
            assert (warning in recorder.output()) is warned, recorder.output()


def _call(node, service: str) -> None:
    client = node.create_client(Trigger, f"/free_floating_sim/{service}")
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(Trigger.Request())
    assert spin_until(node, future.done, 10.0) and future.result().success


def _run_with_services(node, disturbed: bool) -> dict[int, np.ndarray]:
    seen, status = collect_joints(node), sim_status(node)
    with sim_and_controller(node, "-p", "max_sim_time:=0.6") as (sim, ctl):
        if disturbed:
            assert spin_until(node, lambda: len(seen) > 100, 60.0), sim.output() + ctl.output()
            _call(node, "pause")
            _call(node, "reset")
            _call(node, "reset")
            _call(node, "resume")
            assert spin_until(node, lambda: status.get("step", 0) > 100, 30.0), sim.output()
            _call(node, "pause")  # and a plain pause/resume mid-run
            spin_until(node, lambda: False, 0.3)
            _call(node, "resume")
        assert spin_until(node, lambda: status.get("finished"), 90.0), sim.output() + ctl.output()
        spin_until(node, lambda: len(seen) >= 601, 5.0)
    assert status["timeouts"] == 0, status
    return dict(seen)


def test_pause_reset_reset_resume_with_the_real_controller_neither_freezes_nor_loses_a_step(node):
    """pause -> reset -> reset -> resume used to leave the sim at step 0 forever, and every
    pause/resume cost a zero-torque step. The run after it equals an undisturbed one."""
    undisturbed = _run_with_services(node, disturbed=False)
    disturbed = _run_with_services(node, disturbed=True)
    assert sorted(undisturbed) == sorted(disturbed) == [k * 1_000_000 for k in range(601)]
    for stamp, row in undisturbed.items():
        np.testing.assert_array_equal(disturbed[stamp], row, err_msg=f"t = {stamp} ns")


@pytest.mark.timeout(400)  # a loaded machine runs the free-running sim below real time
@pytest.mark.parametrize("sync", ["exact", "latest"])
def test_free_running_at_1_khz_applies_the_real_controllers_commands(node, sync, tmp_path):
    """The simulator free-running at real time; the controller with exact stamps, or with
    sync: latest on the simulator's clock (a timer every control period of simulation time,
    the newest inputs within their ages), whose identification fits in a worker thread and
    still publishes its updates. The overrides are a parameter file layered last:
    with Jazzy's rcl a ``-p`` does not override what a ``--params-file`` sets."""
    layer = tmp_path / "free_running.yaml"
    layer.write_text(
        "free_floating_sim:\n  ros__parameters:\n    mode: free_running\n"
        "    max_sim_time: 120.0\n"  # this test ends the run once it has seen enough
        f"impedance_controller:\n  ros__parameters:\n    sync: {sync}\n"
        f"    use_sim_time: {'true' if sync == 'latest' else 'false'}\n"
    )
    seen = collect_joints(node)
    commanded = [0]  # joint states carrying a (non-zero) command
    node.create_subscription(
        JointState,
        "/joint_states",
        lambda m: commanded.__setitem__(0, commanded[0] + any(m.effort)),
        QOS,
    )
    estimates: list[float] = []  # the estimated mass: at the contact, then each update
    node.create_subscription(
        InertiaStamped, ESTIMATED_INERTIA.name, lambda m: estimates.append(m.inertia.m), QOS
    )
    with sim_and_controller(
        node, "--params-file", str(layer), controller_args=("--params-file", str(layer))
    ) as (sim, ctl):
        # however long the controller takes to start beside the running simulator: seconds
        # of simulation on a loaded machine (8 s once in CI, with a 10 s run)
        assert spin_until(node, lambda: commanded[0] >= 1500, 240.0), sim.output() + ctl.output()
        assert "free_running" in sim.output()
        if sync == "latest":  # the fits in a worker thread: their estimates still come
            assert spin_until(node, lambda: len(estimates) >= 2, 120.0), ctl.output()[-2000:]
            assert estimates[-1] != estimates[0]
    _drain(node, seen)
    efforts = np.array([seen[t][7:] for t in sorted(seen)])
    applied = np.any(efforts != 0.0, axis=1)
    first = int(np.argmax(applied))  # the controller's first command (it starts after the sim)
    fraction = applied[first:].mean()
    assert len(applied) - first > 1000, (first, len(applied))
    # a step the controller answered too late for is a zero-torque step: how many is the
    # machine's real-time capability, not the mode's (exact pairing also waits for a stamp
    # whose messages were overwritten). Measured: exact 0.89, latest 0.94-0.99 on a machine
    # that runs the loop at 1.8x real time; 0.14 on one 3x slower with another suite running.
    # What must hold anywhere: the controller's commands reach the plant and are applied
    assert applied[first:].sum() >= 500, fraction


def _wait_until_written(bag: Path, quiet: float = 2.0, timeout: float = 60.0) -> None:
    """Until the bag's file has not grown for ``quiet`` seconds."""
    last, since, deadline = -1, time.monotonic(), time.monotonic() + timeout
    while time.monotonic() < deadline:
        size = sum(p.stat().st_size for p in bag.glob("*.mcap"))
        if size != last:
            last, since = size, time.monotonic()
        elif time.monotonic() - since >= quiet:
            return
        time.sleep(0.2)


def test_a_recorder_interrupted_while_subscribing_closes_its_bag(ros, tmp_path, monkeypatch):
    """SIGINT between opening the bag and the first message (the recorder is still making its
    subscriptions): the bag is closed all the same, readable, with its metadata."""
    from rclpy.parameter import Parameter

    from space_robot_impedance.ros.bag_recorder import BagRecorderNode

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(BagRecorderNode, "_subscribe", interrupted)
    bag = tmp_path / "bag"
    with pytest.raises(KeyboardInterrupt):
        BagRecorderNode(parameter_overrides=[Parameter("output", value=str(bag))])
    assert "ros_distro: jazzy" in (bag / "metadata.yaml").read_text()
    with AnyReader([bag]) as reader:
        assert reader.message_count == 0


def test_the_nodes_a_tool_starts_have_the_package_dds_profile_unless_one_is_named():
    """run_scenarios' children get config/fastdds.xml and their recorder the short drain the
    profile's heartbeat allows; a profile of the user's own is kept, with the default drain.
    The recorder talks UDP."""
    import xml.etree.ElementTree as ElementTree

    env, drain_time = dds_environment({"ROS_DOMAIN_ID": "7"})
    assert env == {"ROS_DOMAIN_ID": "7", PROFILES_VARIABLE: config_path(FASTDDS_PROFILE)}
    assert drain_time == PROFILE_DRAIN_TIME
    own = {PROFILES_VARIABLE: "/etc/dds/profiles.xml"}
    assert dds_environment(own) == (own, None)
    # the recorder on UDP (a stopped one is not given up on), unless a transport is named
    assert recorder_environment(env) == {**env, "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    assert (
        recorder_environment({"FASTDDS_BUILTIN_TRANSPORTS": "SHM"})["FASTDDS_BUILTIN_TRANSPORTS"]
        == "SHM"
    )
    # the default writer profile's heartbeat, which the drain relies on: five in a drain
    (period,) = ElementTree.parse(config_path(FASTDDS_PROFILE)).iter(
        "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}heartbeatPeriod"
    )
    seconds = sum(float(e.text) * scale for e, scale in zip(period, (1.0, 1e-9), strict=True))
    assert seconds == pytest.approx(0.1) and PROFILE_DRAIN_TIME >= 5 * seconds


def test_a_recorder_stopped_while_behind_takes_what_is_queued_for_it(node, tmp_path):
    """SIGINT reaches a recorder that is behind (frozen with SIGSTOP while 3000 joint states
    were published, 3 s at 1 kHz: more than its transport's queue holds, so most are lost in
    transport and must be sent again): it takes everything its publisher still holds for it
    within the ``drain_time`` the runner gives it, then closes the bag with all of them.
    Checked: with Fast DDS's default 3 s heartbeat instead of the package's profile, the bag
    had 2 of the 3001; the recorder without a drain kept only the first."""
    from space_robot_impedance.ros.qos import STATE_QOS

    bag = tmp_path / "bag"
    states = node.create_publisher(JointState, "/joint_states", STATE_QOS)

    def state(k: int) -> JointState:
        msg = JointState(name=["j"], position=[float(k)])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
        return msg

    with _recorder(
        *("-p", f"output:={bag}", "-p", "flush_period:=0.1"),
        *("-p", f"drain_time:={PROFILE_DRAIN_TIME}"),
    ) as rec:
        assert spin_until(node, lambda: "recording" in rec.output(), 30.0), rec.output()
        assert spin_until(node, lambda: states.get_subscription_count() >= 1, 30.0)
        # matched both ways: a first state has reached the bag's file
        size = sum(p.stat().st_size for p in bag.glob("*.mcap"))
        states.publish(state(0))
        grown = lambda: sum(p.stat().st_size for p in bag.glob("*.mcap")) > size  # noqa: E731
        assert spin_until(node, grown, 30.0)
        os.kill(rec.process.pid, signal.SIGSTOP)
        for k in range(1, 3001):
            states.publish(state(k))
            time.sleep(0.001)
        os.kill(rec.process.pid, signal.SIGINT)  # pending until it runs again
        os.kill(rec.process.pid, signal.SIGCONT)
        assert rec.process.wait(30.0) == 0, rec.output()
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == "/joint_states"]
        stamps = [t for _, t, _ in reader.messages(connections=connections)]
    assert stamps == [k * 1_000_000 for k in range(3001)], len(stamps)


def test_a_recorder_killed_with_sigkill_loses_at_most_one_chunk(node, tmp_path):
    from mcap.reader import make_reader

    bag = tmp_path / "bag"
    chunk = 200
    with _recorder(
        "-p",
        f"output:={bag}",
        "-p",
        f"chunk_messages:={chunk}",
        "-p",
        "flush_period:=30.0",
    ) as recorder:
        assert spin_until(node, lambda: "recording" in recorder.output(), 30.0), recorder.output()
        status = sim_status(node)
        with sim_and_controller(node, "-p", "max_sim_time:=1.5") as (sim, ctl):
            assert spin_until(node, lambda: status.get("finished"), 90.0), (
                sim.output() + ctl.output()
            )
            _wait_until_written(bag)  # the recorder has taken everything it will get
            recorder.stop(signal.SIGKILL)
    assert not (bag / "metadata.yaml").exists()
    out = subprocess.run(
        [sys.executable, "-m", "space_robot_impedance.tools.bag_reindex", str(bag)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    run = read_run(bag)  # rosbags reads it
    states = run.counts["/joint_states"]
    assert 1501 - chunk <= states <= 1501, states
    stamps = np.round(run.time["joints"] * 1e9).astype(np.int64)
    np.testing.assert_array_equal(np.diff(stamps), np.full(states - 1, 1_000_000))  # no gap
    with open(next(bag.glob("*.mcap")), "rb") as handle:  # and so does the mcap reader
        topics = [channel.topic for _, channel, _ in make_reader(handle).iter_messages()]
    assert topics.count("/joint_states") == states


def test_a_foreign_clock_does_not_retime_the_bag(node, tmp_path):
    from rosgraph_msgs.msg import Clock

    bag = tmp_path / "bag"
    foreign = node.create_publisher(Clock, "/clock", QOS)
    with _recorder(
        *("-p", f"output:={bag}", "-p", f"drain_time:={PROFILE_DRAIN_TIME}"),
    ) as rec:
        assert spin_until(node, lambda: "recording" in rec.output(), 30.0), rec.output()
        status = sim_status(node)
        with sim_and_controller(node, "-p", "max_sim_time:=0.5") as (sim, ctl):
            while not status.get("finished"):
                foreign.publish(Clock(clock=conv.stamp(985_068_550 * 1_000_000_000)))
                assert spin_until(node, lambda: status.get("finished"), 0.05) or sim.alive(), (
                    sim.output() + ctl.output()
                )
            spin_until(node, lambda: False, 1.0)
    with AnyReader([bag]) as reader:
        assert reader.duration <= 0.5e9 + 1, reader.duration
        assert reader.end_time <= 0.5e9 + 1


def test_two_runs_at_once_are_the_in_process_loop(tmp_path):
    """--jobs 2: each run in its own ROS domain (ROS_DOMAIN_ID and the next), and lock-step
    makes the load irrelevant: the commands of two runs going at once are the in-process
    loop's, sample for sample, and none was late or answered the other run's states."""
    duration = 0.6
    args = build_parser().parse_args(
        ["--out", str(tmp_path), "--duration", str(duration), "--jobs", "2"]
        + ["--capture-frames", "0", "--scenarios"]
        + ["paper/case1", "recommended/case1"]
    )
    results, runs = run_all(request_from_args(args))
    assert [r["scenario"] for r in results] == args.scenarios
    for result, (name, run) in zip(results, runs.items(), strict=True):
        assert all(result[counter] == 0 for counter in UNCLEAN), result
        family, case = name.split("/")
        scenario = cached_scenario(scenario_files(family, case, args.sensor))
        expected = scenario.run(duration + 1e-3, record_every=1)
        np.testing.assert_allclose(run.data["command"], expected.tau, rtol=0, atol=1e-10)


@pytest.mark.xfail(
    reason="known defect: in about 1 run of 3 one publisher's streams to the stalled recorder "
    "stop for good at the SIGSTOP (every topic of that process, the other's complete); "
    "docs/reliability.md",
    strict=False,
)
def test_a_recorder_that_stalls_for_seconds_loses_nothing(node, tmp_path):
    """The recorder stopped for 4 s (SIGSTOP: a loaded machine, a disk that blocks its writes)
    in the middle of a lock-step run: the run goes on, the reliable queues (QUEUE_DEPTH deep)
    hold what it missed, and its bag has every message of every step. With 1000-deep queues
    a main job's bag lost 370 odometry messages, and this test about 2000 per topic; with the
    recorder on shared memory (not UDP) it lost all after the stall in 2 runs of 5 under load."""
    stalled: list[float] = []

    def stall() -> None:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            pids = {_cmdline(pid): pid for pid in _children_of(os.getpid())}
            recorder = next((pid for cmd, pid in pids.items() if "bag_recorder" in cmd), None)
            sim = next((pid for cmd, pid in pids.items() if "free_floating_sim" in cmd), None)
            bags = list((tmp_path / "recommended_case1" / "bag").glob("*.mcap"))
            if recorder and sim and bags and bags[0].stat().st_size > 500_000:  # recording
                break
            time.sleep(0.1)
        else:
            return
        before = _cpu_seconds(sim)
        os.kill(recorder, signal.SIGSTOP)
        time.sleep(4.0)
        stalled.append(_cpu_seconds(sim) - before)
        os.kill(recorder, signal.SIGCONT)

    staller = threading.Thread(target=stall, daemon=True)
    staller.start()
    result, run = run_one("recommended/case1", str(tmp_path), 10.0, None, True, node)
    staller.join(timeout=10.0)
    assert stalled and stalled[0] > 0.5, f"the simulator ran {stalled} s of CPU in the stall"
    assert result["lost_messages"] == 0, result["messages"]
    for topic in (
        "/joint_states",
        "/ft_sensor/wrench",
        "/base/odom",
        "/effort_controller/commands",
    ):
        assert run.counts[topic] == 10_201, (topic, run.counts)  # 0.2 s before contact, 10 s


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as handle:
        fields = handle.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


TWO_RUNS = ("recommended/case1", "paper/case2")


@contextmanager
def _two_run_job(tmp_path):
    """``run_scenarios --jobs 2`` on :data:`TWO_RUNS` as a process, once its six children (two
    simulators, controllers and recorders) have run for a few seconds: (runner, children)."""
    runner = subprocess.Popen(
        [sys.executable, "-m", "space_robot_impedance.tools.run_scenarios"]
        + ["--out", str(tmp_path / "out"), "--jobs", "2", "--duration", "60"]
        + ["--scenarios", *TWO_RUNS],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60.0
        children = []
        while len(children) < 6 and time.monotonic() < deadline:
            time.sleep(0.5)
            children = _children_of(runner.pid)
        assert len(children) == 6, children
        time.sleep(3.0)  # both running
        yield runner, children
    finally:
        if runner.poll() is None:
            runner.kill()


def _assert_stopped_with_their_bags_closed(children: list[int], tmp_path) -> None:
    deadline = time.monotonic() + 30.0
    while any(_alive(pid) for pid in children) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(pid) for pid in children), children
    for scenario in TWO_RUNS:
        folder = scenario.replace("/", "_")
        assert (tmp_path / "out" / folder / "bag" / "metadata.yaml").exists(), folder


@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 130), (signal.SIGKILL, -9)])
def test_the_runner_takes_its_children_with_it(tmp_path, sig, status):
    """Two runs at once (six children): all of them stop with the runner, bags closed."""
    with _two_run_job(tmp_path) as (runner, children):
        runner.send_signal(sig)
        output, _ = runner.communicate(timeout=60)
        assert runner.returncode == status, output
        if sig == signal.SIGTERM:
            assert "Traceback" not in output and "interrupted" in output
        _assert_stopped_with_their_bags_closed(children, tmp_path)


def test_a_failed_run_stops_the_one_beside_it(tmp_path):
    """--jobs 2, one simulator killed: the runner names that run, stops the other (all six
    children gone, both bags closed) and exits 1."""
    with _two_run_job(tmp_path) as (runner, children):
        sims = [pid for pid in children if "free_floating_sim" in _cmdline(pid)]
        assert len(sims) == 2, [_cmdline(pid) for pid in children]
        killed = sims[0]
        scenario = next(s for s in TWO_RUNS if s.replace("/", "_") in _cmdline(killed))
        os.kill(killed, signal.SIGKILL)
        output, _ = runner.communicate(timeout=60)
        assert runner.returncode == 1, output
        assert f"FAILED: {scenario}: free_floating_sim exited with status -9" in output, output
        assert "Traceback" not in output
        _assert_stopped_with_their_bags_closed(children, tmp_path)


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as handle:
            return handle.read().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _children_of(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as handle:
                    fields = handle.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry))
    return found


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _tool(name: str, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """A command-line tool of the package, run as a process."""
    return subprocess.run(
        [sys.executable, "-m", f"space_robot_impedance.tools.{name}", *args],
        capture_output=True,
        text=True,
        timeout=180,  # a bound, not a measure: a tool reading a bag beside a busy suite is slow
        cwd=cwd,
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (["--duration", "-5"], "--duration -5: must be a positive number of seconds"),
        (["--duration", "0"], "--duration 0: must be a positive number of seconds"),
        (["--scenarios", "paper/case9"], "case = 'case9'"),
        (["--jobs", "0"], "--jobs 0: must be 1 to 8"),
        (["--capture-frames", "-1"], "--capture-frames -1: must be >= 0"),
    ],
)
def test_the_runner_refuses_bad_arguments_at_once(tmp_path, args, message):
    out = _tool("run_scenarios", "--out", str(tmp_path / "out"), *args)
    assert out.returncode == 2 and message in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


def test_the_runner_refuses_a_used_output_folder(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "summary.json").write_text("[]")
    out = _tool("run_scenarios", "--out", str(tmp_path / "out"))
    assert out.returncode == 2 and "exists and is not empty" in out.stderr, out.stderr


def test_a_parameter_file_of_the_users_is_layered_checked_and_kept(node, tmp_path):
    """--params-file: the user's file comes after the scenario's (its target mass is the one
    simulated), is copied into the run's folder beside the package's files under a name of its
    own, and a bad one stops the runner at once with exit 2 naming it."""
    mine = tmp_path / "case1.yaml"  # the name of a package file: both are kept
    mine.write_text("free_floating_sim:\n  ros__parameters:\n    target:\n      mass: 90.0\n")
    result, _ = run_one(
        "recommended/case1", str(tmp_path / "out"), 0.2, None, True, node, params_files=[mine]
    )
    copies = [Path(p) for p in result["parameter_files"]]
    names = [p.name for p in copies][-3:]
    assert names == ["sensor_ideal.yaml", "4_case1.yaml", "overrides.yaml"]
    assert copies[-2].read_text() == mine.read_text()
    layered = load_parameter_files([str(p) for p in copies], "free_floating_sim")
    assert layered["target.mass"] == 90.0
    assert "target 90 kg" in (tmp_path / "out" / "recommended_case1" / "sim.log").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text("free_floating_sim:\n  ros__parameters:\n    target:\n      mas: 90.0\n")
    out = _tool("run_scenarios", "--out", str(tmp_path / "x"), "--params-file", str(bad))
    assert out.returncode == 2 and "'target.mas'" in out.stderr, out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "x").exists()


def test_overwrite_removes_only_a_folder_the_runner_made(tmp_path):
    """--overwrite never removes what the runner did not make: the working directory, a
    folder above it, or a folder without its mark; a file given as --out is refused too. All
    exit 2 with the reason, and everything is still there."""
    from space_robot_impedance.tools.run_scenarios import STUDY_MARK, refusal_to_remove

    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "thesis.tex").write_text("years of work")
    cases = {
        str(theirs): "run_scenarios did not make it",
        ".": "the working directory or a folder above it",
        str(tmp_path): "the working directory or a folder above it",
    }
    for given, why in cases.items():
        out = _tool("run_scenarios", "--out", given, "--overwrite", cwd=tmp_path)
        assert out.returncode == 2 and why in out.stderr and "Traceback" not in out.stderr, (
            given,
            out.stderr,
        )
    assert (theirs / "thesis.tex").read_text() == "years of work"
    out = _tool("run_scenarios", "--out", str(theirs / "thesis.tex"))
    assert out.returncode == 2 and "is a file" in out.stderr, out.stderr
    ours = tmp_path / "ours"
    ours.mkdir()
    (ours / STUDY_MARK).write_text("")
    assert refusal_to_remove(str(ours)) is None
    assert "home directory" in refusal_to_remove(str(Path.home()))


@pytest.mark.parametrize("which", ["missing", "run_folder", "crashed"])
def test_plot_figures_explains_a_bad_bag(tmp_path, which):
    path = tmp_path / "thing"
    if which == "run_folder":
        (path / "bag").mkdir(parents=True)
    elif which == "crashed":
        path.mkdir()
        (path / "thing.mcap").write_bytes(b"\x89MCAP0\r\n")
    out = _tool("plot_figures", "--case1", str(path), "--out", str(tmp_path / "figures"))
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    expected = {
        "missing": "no such bag directory",
        "run_folder": "a run folder? its bag is",
        "crashed": "run bag_reindex on it",
    }[which]
    assert expected in out.stderr, out.stderr


def test_dds_run_equals_the_in_process_loop_with_a_realistic_sensor(node, tmp_path):
    """One measurement path: the simulator node and the in-process runner read the same
    sensor model in the same order, so with noise, bias, drift, filter, delay, encoder
    quantization and navigation errors on, the commands over DDS are the in-process ones,
    and so is the identified body the controller publishes."""
    duration = 3.6
    result, run = run_one(
        "recommended/case1", str(tmp_path), duration, None, True, node, sensor="realistic"
    )
    assert result["timeouts"] == 0
    scenario = cached_scenario(scenario_files("recommended", "case1", "realistic"))
    assert not scenario.sim.sensor.ideal
    expected = scenario.run(duration + 1e-3, record_every=1)
    # the tare of the pre-contact phase, the predictor's sensor replica and the estimate's
    # updates (every 0.5 s) are the same on both paths
    assert scenario.controller.estimator.samples == len(expected.time)
    np.testing.assert_allclose(run.data["command"], expected.tau, rtol=0, atol=1e-10)
    # and the wrist readings are the runner's, sample for sample (sensor frame over DDS)
    robot, n = scenario.sim.robot, scenario.sim.robot.n_joints
    for k in (0, 1, 2, 250, 500):
        joints, base = run.data["joints"][k], run.data["base"][k]
        R_world_base = pin.Quaternion(base[3:7]).normalized().toRotationMatrix()
        state = RobotState(
            base[:3],
            base[3:7],
            np.r_[R_world_base @ base[7:10], R_world_base @ base[10:13]],
            joints[:n],
            joints[n : 2 * n],
        )
        R_world_ee = robot.ee_placement(state).rotation
        reading = expected.F_measured[k]
        np.testing.assert_allclose(
            run.data["wrench"][k],
            np.r_[R_world_ee.T @ reading[:3], R_world_ee.T @ reading[3:]],
            rtol=0,
            atol=1e-9,
        )
    # the ground truth beside the encoders: the plant's joint state, and the task errors
    # the bag is judged by are the in-process run's true ones at the telemetry's stamps
    # (every ground_truth_period, 10 ms)
    truth = run.data["true_joints"]
    steps = np.round(run.time["true_joints"] / 1e-3).astype(int)
    assert len(steps) >= duration / 0.01 and np.all(np.diff(steps) == 10)
    np.testing.assert_allclose(
        truth[:, n : 2 * n], expected.joint_velocities[steps], rtol=0, atol=1e-9
    )
    encoders = run.data["joints"][steps, n : 2 * n]
    assert np.max(np.abs(encoders - truth[:, n : 2 * n])) > 1e-5
    time, twist_error, pose_error = task_errors(run, robot, "base")
    k = np.round(time / 1e-3).astype(int)
    assert len(k) >= duration / 0.01 - 1
    np.testing.assert_allclose(twist_error, expected.true_twist_error[k], rtol=0, atol=1e-9)
    np.testing.assert_allclose(pose_error, expected.true_pose_error[k], rtol=0, atol=1e-9)
    # the base's navigation is noisy on /base/odom, exact on the ground truth's topic
    true_base = run.data["true_base"]
    np.testing.assert_allclose(true_base[:, :3], expected.base_position[steps], rtol=0, atol=1e-12)
    assert 1e-5 < np.max(np.abs(run.data["base"][steps, :3] - true_base[:, :3])) < 1e-2
    # the estimate: the prior at the contact, then one message a window once identified
    estimator = scenario.controller.estimator
    assert estimator.updates >= 1
    assert (
        len(run.data["estimate"]) == len(run.data["estimate_covariance"]) == estimator.updates + 1
    )
    np.testing.assert_allclose(run.time["estimate"], run.time["estimate_covariance"], rtol=0)
    np.testing.assert_allclose(
        run.data["estimate"][0],
        scenario.controller_config.estimated_target.inertia_in_ee().toDynamicParameters(),
        rtol=1e-12,
        atol=1e-12,
    )
    assert_rel_close(run.data["estimate"][-1], estimator.parameters, 1e-10, "estimate")
    assert_rel_close(
        run.data["estimate_covariance"][-1].reshape(10, 10), estimator.covariance, 1e-10
    )
    assert_rel_close(expected.estimate[-1], estimator.parameters, 1e-15, "in-process rows")


def test_render_animates_the_recorded_capture(node, tmp_path_factory, tmp_path):
    """The bag alone gives the animation: the target rigidly at the grasp offset from the
    end-effector in every frame, the base box of the base's inertia, one GIF frame each."""
    from PIL import Image

    from space_robot_impedance.study.pictures.animation import CaptureFrames
    from space_robot_impedance.study.runs.bag_analysis import read_description

    _, run = recorded(node, tmp_path_factory, "recommended/case1", True)
    bag = run.path
    capture = CaptureFrames(run, read_description(bag))
    for k in range(0, len(capture.states), max(1, len(capture.states) // 7)):
        t, base, arm, target = capture.at(k)
        centre = np.mean(np.vstack(target), axis=0)
        assert np.linalg.norm(centre - arm[-1]) == pytest.approx(0.5, abs=1e-9)  # grasp offset
        assert len(base) == len(target) == 12 and arm.shape == (9, 3)  # base, 7 joints, ee
    out = tmp_path / "capture.gif"
    done = _tool("render", bag, "--out", str(out), "--frames", "6", "--fps", "5")
    assert done.returncode == 0, done.stderr
    with Image.open(out) as gif:
        assert gif.n_frames == 6 and gif.size[0] > 300
    again = _tool("render", bag, "--out", str(out), "--frames", "3")
    assert again.returncode == 2 and "exists: give --overwrite" in again.stderr, again.stderr
    replaced = _tool("render", bag, "--out", str(out), "--frames", "3", "--overwrite")
    assert replaced.returncode == 0, replaced.stderr
    with Image.open(out) as gif:
        assert gif.n_frames == 3
    beside = Path(bag).parent / "capture.gif"  # the default: in the run's folder
    beside.unlink(missing_ok=True)
    done = _tool("render", bag, "--frames", "2")
    assert done.returncode == 0 and beside.is_file(), done.stderr
    bad = _tool("render", str(tmp_path), "--out", str(tmp_path / "x.gif"))
    assert bad.returncode == 2 and "not a rosbag2 directory" in bad.stderr


@pytest.mark.timeout(400)
def test_the_example_second_robot_converges_over_dds(node, tmp_path):
    """orbiter6 from run_scenarios' --params-file over DDS, with the realistic sensor: the
    three processes load its URDF, the bag holds its six joints by name, and the run is
    converged by every criterion (a 10 s plan, judged after 20 s, as in-process)."""
    short_plan = tmp_path / "short_plan.yaml"
    short_plan.write_text(
        "impedance_controller:\n  ros__parameters:\n    planner:\n      duration: 10.0\n"
    )
    result, run = run_one(
        "recommended/case1",
        str(tmp_path / "out"),
        20.0,
        None,
        True,
        node,
        sensor="realistic",
        params_files=[config_path("robots/orbiter6/orbiter6.yaml"), str(short_plan)],
    )
    folder = tmp_path / "out" / "recommended_case1"
    assert "robot 6 joints from" in (folder / "sim.log").read_text()
    assert "orbiter6.urdf" in (folder / "controller.log").read_text()
    verdict = result["verdict"]
    assert verdict["converged"] and not result["failed"], verdict
    assert all(result[counter] == 0 for counter in UNCLEAN), result
    assert run.data["joints"].shape[1] == 3 * 6
    assert abs(result["identification"]["mass_error"]) < 0.25, result["identification"]
    # Fig. 4 of it draws the plant's twist over the encoders' (faint) and the desired on top:
    # the plant's own motion lies closer to the plan than the noisy measurement of it
    from space_robot_impedance.core.model import FreeFloatingRobot
    from space_robot_impedance.study.pictures.figures import velocity_figure

    robot = FreeFloatingRobot.from_urdf(config_path("robots/orbiter6/orbiter6.urdf"), "tool0")
    fig = velocity_figure({"case1": run}, ("case1",), "Fig. 4", robot)
    assert "from the plant's state" in fig.axes[0].get_ylabel()
    desired, plant, measured = fig.axes[0].get_lines()
    assert measured.get_label() == "case (1) as measured"
    assert desired.get_zorder() > plant.get_zorder() > measured.get_zorder()

    def off_plan(line) -> float:
        on_plan = np.interp(line.get_xdata(), desired.get_xdata(), desired.get_ydata())
        return float(np.sqrt(np.mean((line.get_ydata() - on_plan)[-1000:] ** 2)))

    assert off_plan(plant) < 0.5 * off_plan(measured), (off_plan(plant), off_plan(measured))
