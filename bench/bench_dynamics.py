"""Median cost of the paper's two operational-space formulations, measured side by side.

    python bench/bench_dynamics.py [--repeats 2000]

Each route is timed at the same random states, interleaved so that both see the same
machine load. Prints a table (µs per call) and the forward/inverted ratio.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

from space_robot_impedance.core.dynamics import (
    forward_chain,
    inverted_chain,
    world_mass_matrix_and_bias,
)
from space_robot_impedance.core.model import FreeFloatingRobot, RobotState
from space_robot_impedance.params.resources import default_urdf


def random_state(rng: np.random.Generator, n: int) -> RobotState:
    quat = pin.Quaternion(rng.normal(size=4))
    quat.normalize()
    return RobotState(
        rng.normal(size=3),
        quat.coeffs(),
        0.5 * rng.normal(size=6),
        rng.uniform(-2.0, 2.0, n),
        0.5 * rng.normal(size=n),
    )


def _inverted_mass_matrix_only(robot: FreeFloatingRobot, state: RobotState) -> None:
    q, v = robot.inverted_configuration(state)
    world_mass_matrix_and_bias(robot.inverted_model, robot.inverted_data, q, v)


def _forward_mass_matrix_only(robot: FreeFloatingRobot, state: RobotState) -> None:
    world_mass_matrix_and_bias(
        robot.model, robot.data, robot.q_forward(state), robot.v_forward(state)
    )


def _time_call(function, robot, state) -> float:
    start = time.perf_counter()
    function(robot, state)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args()
    robot = FreeFloatingRobot.from_urdf(default_urdf())
    rng = np.random.default_rng(0)
    states = [random_state(rng, robot.n_joints) for _ in range(args.repeats)]
    routes = {
        "inverted chain, eqs (1)-(4)": inverted_chain,
        "forward chain, eqs (5)-(11)": forward_chain,
        "  of which: inverted model pose + M, c": _inverted_mass_matrix_only,
        "  of which: forward model M, c": _forward_mass_matrix_only,
    }
    for function in routes.values():  # warm-up
        for state in states[:50]:
            function(robot, state)
    samples = {name: [] for name in routes}
    for state in states:
        for name, function in routes.items():
            samples[name].append(_time_call(function, robot, state))
    medians = {name: 1e6 * float(np.median(values)) for name, values in samples.items()}
    p90 = {name: 1e6 * float(np.percentile(values, 90)) for name, values in samples.items()}
    print(
        f"operational-space dynamics of the {robot.n_joints}-joint chaser, "
        f"{args.repeats} random states, interleaved"
    )
    print("| route | median µs/call | p90 µs/call |")
    print("|---|---:|---:|")
    for name in routes:
        print(f"| {name} | {medians[name]:.1f} | {p90[name]:.1f} |")
    inverted, forward = list(medians.values())[:2]
    print(f"\nratio forward / inverted (medians): {forward / inverted:.2f}")


if __name__ == "__main__":
    main()
