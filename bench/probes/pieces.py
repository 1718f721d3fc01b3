"""Where one period of the in-process loop goes, in this tree (timeit, one process).

    python bench/probes/pieces.py [--number 2000]

Each piece of a period of recommended/case1 with the realistic sensor, at its contact state:
the plant's state and step, the reference, the wrist sensor's true wrench and readings, the
controller step; and, for scale, the bare Pinocchio calls the recommended step makes (one
forward-kinematics pass of the arm with its Jacobians, the frame placement, Jacobian and drift,
crba and rnea of the inverted model). Best of five repeats of ``--number`` calls, µs per call.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np
import pinocchio as pin

from space_robot_impedance.core.model import RobotState
from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.study.loop.closed_loop import Scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--number", type=int, default=2000)
    args = parser.parse_args()
    scenario = Scenario.from_files(scenario_files("recommended", "case1", "realistic"))
    scenario.run(0.05)  # compiled kernels loaded, the estimator and filters warm
    plant, controller, plan = scenario.plant, scenario.controller, scenario.plan
    sensor, robot = scenario.sim.sensor, controller.robot
    state, tau = plant.state(), np.zeros(robot.n_joints)
    reference = plan.reference(0.5)
    wrench = plant.internal_wrench(tau, frame="ee")

    def measured() -> RobotState:
        return RobotState(
            state.base_position,
            state.base_orientation,
            state.base_twist,
            *sensor.joints(state.joint_positions, state.joint_velocities),
        )

    model, data = robot.model, robot.data
    inverted_model, inverted_data = robot.inverted_model, robot.inverted_data
    q, v = robot.q_forward(state), robot.v_forward(state)
    q_inv, v_inv, _, _ = robot.inverted_configuration(state)
    zero = np.zeros(model.nv)
    frame = robot.ee_frame_id

    def pinocchio_calls() -> None:
        pin.forwardKinematics(model, data, q, v, zero)
        pin.computeJointJacobians(model, data)
        pin.updateFramePlacement(model, data, frame)
        pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        pin.crba(inverted_model, inverted_data, q_inv)
        pin.rnea(inverted_model, inverted_data, q_inv, v_inv, zero)

    reading = measured()
    pieces = {
        "plant state": plant.state,
        "reference": lambda: plan.reference(0.5),
        "true wrist wrench": lambda: plant.internal_wrench(tau, frame="ee"),
        "encoders (sensor model) + RobotState": measured,
        "wrist reading (sensor model)": lambda: sensor.wrench(wrench, 1e-3),
        "controller step (recommended, base frame)": lambda: controller.step(
            reading, reference, wrench, tau
        ),
        "plant step (+ set back)": lambda: (plant.step(tau), plant.set_state(state)),
        "bare Pinocchio calls of the controller step": pinocchio_calls,
    }
    print(
        f"one period's pieces, recommended/case1, realistic sensor, µs (best of 5 × {args.number})"
    )
    print("| piece | µs |")
    print("|---|---:|")
    for name, call in pieces.items():
        best = min(timeit.repeat(call, number=args.number, repeat=5)) / args.number
        print(f"| {name} | {1e6 * best:.1f} |")


if __name__ == "__main__":
    main()
