"""The controller node's answer path in-process: its three input callbacks fed the
simulator's bytes for each step (no DDS peer: publishing reaches no reader), beside the core
controller's step on the same states, both timed in this process.

    python bench/probes/node_answer.py [--steps 3000] [--repeats 5]

What the node adds to a step beyond the control law: reading and checking the inputs, pairing
them by stamp, the state, the plan's reference, the command's serialization and publication,
and the telemetry every ``telemetry_period``. A lock-step run pays this on its critical path
(``bench_dds.py --floor``) with its share of the cores on top.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import pinocchio as pin


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy

    from space_robot_impedance.params.scenarios import scenario_files
    from space_robot_impedance.protocol import templates
    from space_robot_impedance.ros import conversions as conv
    from space_robot_impedance.ros.impedance_controller import ImpedanceControllerNode
    from space_robot_impedance.study.loop.closed_loop import Scenario

    files = scenario_files("recommended", "case1", "realistic")
    rclpy.init(args=["bench", "--ros-args", *[a for f in files for a in ("--params-file", f)]])
    node = ImpedanceControllerNode()
    node._matched = True  # as if the simulator and the recorder were matched
    scenario = Scenario.from_files(files)
    state = scenario.plant.state()
    effort = np.zeros(node.robot.n_joints)
    wrench = scenario.plant.internal_wrench(effort, frame="ee")
    placement = pin.XYZQUATToSE3(np.concatenate([state.base_position, state.base_orientation]))
    pose, twist = conv.odometry_fields(placement, state.base_twist)
    joints_template = templates.joint_state_template(node.robot.joint_names)
    base_template = templates.odometry_template(node.world_frame, node.robot.base_link)
    wrench_template = templates.wrench_template(node.ee_frame)
    period_ns = round(scenario.sim.values["control_period"] * 1e9)

    def inputs(k: int) -> tuple[bytes, bytes, bytes]:
        ns = k * period_ns
        return (
            joints_template.serialize(
                ns,
                position=state.joint_positions,
                velocity=state.joint_velocities,
                effort=effort,
            ),
            wrench_template.serialize(ns, wrench=wrench),
            base_template.serialize(ns, pose=pose, twist=twist),
        )

    first = round(scenario.sim.values["grasp.contact_time"] * 1e9) // period_ns + 1
    k = 0
    for k in range(first):  # the pre-contact phase: the node tares
        raw = inputs(k)
        node._on_joints(raw[0])
        node._on_wrench(raw[1])
        node._on_base(raw[2])
    node_times, core_times = [], []
    for _ in range(args.repeats):
        batch = [inputs(k + 1 + i) for i in range(args.steps)]
        k += args.steps
        start = time.process_time()
        for joints, wrench_raw, base in batch:
            node._on_joints(joints)
            node._on_wrench(wrench_raw)
            node._on_base(base)
        node_times.append((time.process_time() - start) / args.steps)
        start = time.process_time()
        for i in range(args.steps):
            scenario.controller.step(state, scenario.plan.reference(i * 1e-3), wrench, effort)
        core_times.append((time.process_time() - start) / args.steps)
    commands = node.counts["commands"]
    node.destroy_node()
    rclpy.try_shutdown()
    assert commands == first + args.repeats * args.steps, commands
    node_us, core_us = 1e6 * np.median(node_times), 1e6 * np.median(core_times)
    print(
        f"the controller node's answer path fed in-process, recommended/case1, realistic sensor, "
        f"{args.steps} steps x {args.repeats}"
    )
    print("| what | CPU per step, median [µs] |")
    print("|---|---:|")
    print(f"| node: three input callbacks -> command (+ telemetry every 20 ms) | {node_us:.0f} |")
    print(f"| core: ImpedanceController.step + the plan's reference | {core_us:.0f} |")
    print(f"| the node's own part | {node_us - core_us:.0f} |")


if __name__ == "__main__":
    main()
