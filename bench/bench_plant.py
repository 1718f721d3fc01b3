"""Real-time factor of the plant: the core alone (against the baseline commit), and the
node in lock-step.

    python bench/bench_plant.py [--seconds 5] [--repeats 5000] [--baseline REV]

Core: RK4 steps of the 13-DOF compound (7 joints + free base) at 1 ms, in worker processes
for this tree and the baseline, asked in turn (:mod:`harness`).
Node: free_floating_sim of this tree as its own process in lock-step against a minimal
responder that answers every state with zero torque (this process), over DDS on localhost.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np
from harness import add_baseline_argument, commit_of, compare, table, write_comparison


def node_rate(seconds: float) -> float:
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from space_robot_impedance.ros import conversions as conv
    from space_robot_impedance.ros.qos import STATE_QOS

    sim = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sim_node.free_floating_sim",
            "--ros-args",
            "-p",
            f"max_sim_time:={seconds + 1.0}",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    rclpy.init()
    node = rclpy.create_node("bench_responder")
    publisher = node.create_publisher(Float64MultiArray, "/effort_controller/commands", STATE_QOS)
    received = []

    def answer(msg: JointState) -> None:
        received.append(time.perf_counter())
        publisher.publish(conv.command_message(np.zeros(7), conv.nanoseconds(msg.header.stamp)))

    node.create_subscription(JointState, "/joint_states", answer, STATE_QOS)
    try:
        deadline = time.monotonic() + 60 + 10 * seconds
        while len(received) < 1000 * seconds + 500 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        sim.terminate()
        sim.wait(10)
        node.destroy_node()
        rclpy.try_shutdown()
    steady = np.array(received[500:])  # skip start-up
    return (len(steady) - 1) / (steady[-1] - steady[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seconds", type=float, default=5.0, help="simulated seconds of the node measurement"
    )
    parser.add_argument("--repeats", type=int, default=5000, help="core steps per tree")
    add_baseline_argument(parser)
    args = parser.parse_args()
    core = compare(["plant step"], args.repeats, args.baseline)
    print("plant core, 13-DOF compound, one RK4 step of 1 ms, µs")
    print(table(core))
    lockstep = node_rate(args.seconds)
    us = 1e6 * float(np.median(core["plant step"]["new"]))
    print("\n| what (this tree) | steps per wall second | real-time factor | µs per step |")
    print("|---|---:|---:|---:|")
    print(f"| core (FreeFloatingPlant.step) | {1e6 / us:.0f} | {1e3 / us:.1f} | {us:.0f} |")
    print(
        f"| node, lock-step vs zero-torque responder | {lockstep:.0f} | {lockstep / 1000:.2f} "
        f"| {1e6 / lockstep:.0f} |"
    )
    write_comparison(
        "plant",
        "Plant step",
        "One RK4 step of 1 ms of the 13-DOF compound (7 joints and the free base), µs; the "
        f"speed-up is against `{commit_of(args.baseline)}`. The simulator node of this tree in "
        f"lock-step against a zero-torque responder ran at {lockstep / 1000:.2f}x real time.",
        f"python bench/bench_plant.py --seconds {args.seconds:g} --repeats {args.repeats} "
        f"--baseline {args.baseline}",
        core,
    )


if __name__ == "__main__":
    main()
