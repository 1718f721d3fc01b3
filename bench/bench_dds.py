"""Lock-step over DDS: the two nodes as processes, with and without the recorder.

    python bench/bench_dds.py [--seconds 10]

Runs recommended/case1 with run_scenarios' machinery, without and with the bag recorder,
each twice: once alone (the real-time factor), once with a probe node in this process that
measures the time from receiving a state on /joint_states to receiving the command that
answers it (median, p99: one DDS hop, the controller's work, and a second hop). The probe
is a third and fourth reader of those topics, whose CPU the nodes share: its run's
real-time factor is shown beside.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from space_robot_impedance.ros import conversions as conv
    from space_robot_impedance.ros.qos import STATE_QOS
    from space_robot_impedance.tools.run_scenarios import run_one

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


if __name__ == "__main__":
    main()
