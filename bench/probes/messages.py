"""What one message costs over DDS on this machine: the floor under lock-step's speed.

    python bench/probes/messages.py [--messages 3000]

A publisher in this process sends a serialized JointState (the simulator's template, 7
joints) at 1 kHz to 0, 1 and 2 subscriber processes; each subscriber is a node spun as the
package's nodes are (``node_main.spin``: the EventsExecutor) and takes the message as a
Python object (what the controller does) or as bytes (``raw=True``). Printed: the
publisher's time in ``publish`` (median, p90) and each subscriber's CPU time per message
received (process time over the messages, so it includes the middleware's threads).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

WARMUP = 300


def subscriber(raw: bool, messages: int) -> None:
    """Spin a node until ``messages`` arrive after the warm-up; print the CPU per message."""
    import rclpy
    from sensor_msgs.msg import JointState

    from space_robot_impedance import topics
    from space_robot_impedance.ros.node_main import spin
    from space_robot_impedance.ros.qos import INPUT_QOS

    rclpy.init()
    node = rclpy.create_node(f"bench_subscriber_{os.getpid()}")
    seen = {"count": 0, "cpu": 0.0}

    def on_message(_) -> None:
        seen["count"] += 1
        if seen["count"] == WARMUP:
            seen["cpu"] = time.process_time()

    node.create_subscription(JointState, topics.JOINT_STATES.name, on_message, INPUT_QOS, raw=raw)
    spin(node, stop=lambda: seen["count"] >= WARMUP + messages)
    cpu = (time.process_time() - seen["cpu"]) / messages
    print(json.dumps({"raw": raw, "cpu_us": 1e6 * cpu}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def publish_to(readers: list[bool], messages: int) -> tuple[np.ndarray, list[dict]]:
    """Publish to one subscriber process per entry (raw or not); (publish times, reports)."""
    import rclpy

    from space_robot_impedance import topics
    from space_robot_impedance.protocol.templates import joint_state_template
    from space_robot_impedance.ros.qos import publisher

    procs = [
        subprocess.Popen(
            [
                sys.executable,
                __file__,
                "--subscriber",
                "raw" if raw else "object",
                "--messages",
                str(messages),
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        for raw in readers
    ]
    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    pub = publisher(node, topics.JOINT_STATES)
    names = [f"joint_{i}" for i in range(7)]
    template = joint_state_template(names)
    deadline = time.monotonic() + 60
    while pub.get_subscription_count() < len(readers) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)  # discovery settles
    zeros = np.zeros(7)
    seconds = []
    for k in range(WARMUP + messages + 200):  # a margin for messages the readers lose
        payload = template.serialize(
            k * 1_000_000, position=zeros + k, velocity=zeros, effort=zeros
        )
        start = time.perf_counter()
        pub.publish(payload)
        seconds.append(time.perf_counter() - start)
        time.sleep(0.001)
        if readers and all(p.poll() is not None for p in procs):
            break
    reports = [json.loads(p.communicate(timeout=60)[0]) for p in procs]
    node.destroy_node()
    rclpy.try_shutdown()
    return 1e6 * np.array(seconds[WARMUP:]), reports


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=3000)
    parser.add_argument("--subscriber", choices=("raw", "object"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(200 + os.getppid() % 30))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.subscriber:
        subscriber(args.subscriber == "raw", args.messages)
        return
    print(f"a JointState (7 joints) at 1 kHz, {args.messages} messages, µs")
    print("| subscribers | publish median | publish p90 | receive CPU per message |")
    print("|---|---:|---:|---|")
    for readers in ([], [False], [False, True]):
        seconds, reports = publish_to(readers, args.messages)
        received = ", ".join(
            f"{r['cpu_us']:.0f} ({'bytes' if r['raw'] else 'object'})" for r in reports
        )
        print(
            f"| {len(readers)} | {np.median(seconds):.0f} | {np.percentile(seconds, 90):.0f} | "
            f"{received or '—'} |"
        )


if __name__ == "__main__":
    main()
