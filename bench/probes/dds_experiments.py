"""What bounds lock-step's speed over DDS: experiments around the two nodes as processes.

    python bench/probes/dds_experiments.py [--seconds 10]
        [--floor [--work 0,100,200]] [--cpu-latency] [--rounds 3]

Without a flag: recommended/case1 without and with the bag recorder, each twice: once alone
(the real-time factor), once with a probe node in this process that measures the time from
receiving a state on /joint_states to receiving the command that answers it (one DDS hop,
the controller's work, a second hop).

``--floor``: the simulator against ``floor_responder.py`` in the controller's place (it
answers each complete state with zero torque at once) and against the real controller, with
and without the recorder, alternated: what lock-step costs without the controller's work.
``--work 0,100,200`` makes one responder for each of those amounts of CPU work per answer
[µs]: the real-time factor as a function of the controller's own work.

``--cpu-latency``: the nodes holding the CPUs' wake-up latency at 0 µs and not holding it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # bench/: the shared harness
from lockstep import alternated, nodes_started_as, own_domain, rounds_cell  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument(
        "--floor", action="store_true", help="only the floor: a zero-torque responder's place"
    )
    parser.add_argument(
        "--work",
        default="0",
        help="--floor: the responders' CPU work per answer, comma-separated µs (default 0)",
    )
    parser.add_argument(
        "--cpu-latency",
        action="store_true",
        help="only the nodes holding the CPUs' wake-up latency at 0 µs against not holding it",
    )
    args = parser.parse_args()
    own_domain()
    if args.floor:
        floor(args)
        return
    if args.cpu_latency:
        cpu_latency(args)
        return
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from space_robot_impedance.ros import conversions as conv
    from space_robot_impedance.ros.qos import STATE_QOS
    from space_robot_impedance.ros.runner import run_one

    rclpy.init()
    status_node = rclpy.create_node("bench_status")
    probe_context = rclpy.Context()
    rclpy.init(context=probe_context)
    probe = rclpy.create_node("bench_probe", context=probe_context)
    arrivals: dict[str, dict[int, float]] = {"state": {}, "command": {}}

    def probe_subscriptions() -> list:
        return [
            probe.create_subscription(
                JointState,
                "/joint_states",
                lambda m: arrivals["state"].setdefault(
                    conv.nanoseconds(m.header.stamp), time.perf_counter()
                ),
                STATE_QOS,
            ),
            probe.create_subscription(
                Float64MultiArray,
                "/effort_controller/commands",
                lambda m: arrivals["command"].setdefault(
                    conv.parse_command(m)[1], time.perf_counter()
                ),
                STATE_QOS,
            ),
        ]

    executor = SingleThreadedExecutor(context=probe_context)
    executor.add_node(probe)
    spinning = threading.Thread(target=executor.spin, daemon=True)
    spinning.start()
    rows = []
    with tempfile.TemporaryDirectory() as out:
        for record in (False, True):
            # unprobed first: the probe's two subscriptions cost CPU the nodes share
            result, _ = run_one("recommended/case1", out, args.seconds, True, record, status_node)
            for kind in arrivals.values():
                kind.clear()
            subscriptions = probe_subscriptions()
            probed, _ = run_one("recommended/case1", out, args.seconds, True, record, status_node)
            for subscription in subscriptions:
                probe.destroy_subscription(subscription)
            common = sorted(set(arrivals["state"]) & set(arrivals["command"]))[500:]
            latency = 1e6 * np.array(
                [arrivals["command"][t] - arrivals["state"][t] for t in common]
            )
            rows.append((record, result["real_time_factor"], probed["real_time_factor"], latency))
    executor.shutdown()
    probe.destroy_node()
    status_node.destroy_node()
    rclpy.try_shutdown(context=probe_context)
    rclpy.try_shutdown()
    print(
        f"lock-step over DDS, recommended/case1, {args.seconds:g} s at 1 kHz, 2 nodes (+ recorder)"
    )
    print(
        "| recorder | steps per wall second | real-time factor | with the probe | "
        "state -> command median µs | p99 µs |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for record, rtf, probed_rtf, latency in rows:
        print(
            f"| {'on' if record else 'off'} | {1000 * rtf:.0f} | {rtf:.2f} | {probed_rtf:.2f} | "
            f"{np.median(latency):.0f} | {np.percentile(latency, 99):.0f} |"
        )
    print(f"\nratio without / with recorder: {rows[0][1] / rows[1][1]:.2f}")


def floor(args) -> None:
    """The simulator against the zero-torque responder and against the controller, with and
    without the recorder, alternated."""
    from space_robot_impedance import topics

    responder = [sys.executable, str(Path(__file__).with_name("floor_responder.py"))]
    works = [float(us) for us in args.work.split(",")]

    def in_place_of_the_controller(work: float | None):
        commands = (
            {} if work is None else {topics.CONTROLLER_NODE: [*responder, "--work", f"{work:g}"]}
        )
        return lambda: nodes_started_as(commands)

    names = {
        **{work: f"zero-torque responder, {work:g} µs of work" for work in works},
        None: "controller",
    }
    variants = {
        (names[work], record): in_place_of_the_controller(work)
        for record in (False, True)
        for work in names
    }
    rows = alternated(args, variants, lambda key: {"record": key[1]})
    print(
        f"lock-step floor, recommended/case1, {args.seconds:g} s, the simulator against a "
        f"zero-torque responder and against the controller, alternated {args.rounds} times"
    )
    print(
        "| in the controller's place | recorder | real-time factor per run | median | "
        "µs per step |"
    )
    print("|---|---|---|---:|---:|")
    for (name, record), runs in rows.items():
        print(f"| {name} | {'on' if record else 'off'} | {rounds_cell(runs)}")


def cpu_latency(args) -> None:
    """Lock-step with the recorder, the nodes holding the CPUs' wake-up latency at 0 µs
    (the runner's default) and not holding it, alternated."""
    from space_robot_impedance.ros.cpu_latency import DEVICE

    if not os.access(DEVICE, os.W_OK):  # nothing to compare (make bench goes on)
        print(f"bench_dds --cpu-latency: {DEVICE} is not writable here: no comparison")
        return
    names = {0: "0 µs (the runner's)", -1: "-1 (none)"}
    variants = dict.fromkeys(names, contextlib.nullcontext)
    rows = alternated(args, variants, lambda value: {"cpu_dma_latency": value})
    print(
        f"lock-step with the recorder, recommended/case1, {args.seconds:g} s, the nodes' "
        f"cpu_dma_latency alternated {args.rounds} times"
    )
    print("| cpu_dma_latency | real-time factor per run | median | µs per step |")
    print("|---|---|---:|---:|")
    for value, runs in rows.items():
        print(f"| {names[value]} | {rounds_cell(runs)}")


if __name__ == "__main__":
    main()
