"""The paper's two operational-space formulations, side by side, and against the baseline.

    python bench/bench_dynamics.py [--repeats 4000] [--baseline REV]

Both routes are timed at the same 500 random states, in worker processes for this tree and
the baseline, asked in turn (:mod:`harness`). Each route computes what its
equation for the end-effector acceleration needs ((4): H_e^-1, Hm_hat^-1, the generalized
Jacobian, G, d; (11): H_b^-1, Hm_star^-1, J_m, Jm_star, Lambda^-1 + Lambda_b^-1, mu) and the
rest of its quantities. Below the times: what each route calls, counted by wrapping the
Pinocchio functions and the factorizations during one evaluation; the factorizations run
inside compiled kernels, so the count runs in a subprocess with numba's JIT off
(``NUMBA_DISABLE_JIT=1``: the kernels are then Python functions that call the helpers
through their module globals).
"""

from __future__ import annotations

import argparse
import functools
import os
import subprocess
import sys
from collections import Counter

import numpy as np
import pinocchio as pin
from harness import add_baseline_argument, commit_of, compare, table, write_comparison

from space_robot_impedance.core import dynamics
from space_robot_impedance.core.dynamics import forward_chain, inverted_chain
from space_robot_impedance.core.model import FreeFloatingRobot, RobotState
from space_robot_impedance.params.resources import default_urdf

ROUTES = {
    "inverted chain, eqs (1)-(4)": inverted_chain,
    "forward chain, eqs (5)-(11)": forward_chain,
}
COUNTED = {
    pin: (
        "crba",
        "rnea",
        "forwardKinematics",
        "computeJointJacobians",
        "updateFramePlacement",
        "updateFramePlacements",
        "getFrameJacobian",
        "getFrameVelocity",
        "getFrameClassicalAcceleration",
    ),
    dynamics: ("spd_inverse",),  # the Cholesky inverses of (2)-(4) and (5)-(11)
    np.linalg: ("solve", "inv", "svd"),
}


def operation_counts(route, robot: FreeFloatingRobot, state: RobotState) -> Counter:
    """The library calls of one evaluation, with the size of each factorization."""
    counts: Counter = Counter()
    originals = {}

    def counting(module, name, function):
        @functools.wraps(function)
        def wrapper(*args, **kwargs):
            size = ""
            if module is not pin and args and hasattr(args[0], "shape"):  # factorized matrix
                size = f" {args[0].shape[0]}x{args[0].shape[1]}"
            counts[f"{name}{size}"] += 1
            return function(*args, **kwargs)

        return wrapper

    for module, names in COUNTED.items():
        for name in names:
            originals[(module, name)] = getattr(module, name)
            setattr(module, name, counting(module, name, originals[(module, name)]))
    try:
        route(robot, state)
    finally:
        for (module, name), function in originals.items():
            setattr(module, name, function)
    return counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=4000)
    add_baseline_argument(parser)
    parser.add_argument("--count", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.count:
        return print_counts()
    results = compare(list(ROUTES), args.repeats, args.baseline)
    print(f"operational-space dynamics, 7-joint chaser, {args.repeats} random states, µs per call")
    print(table(results))
    medians = {name: np.median(by_tree["new"]) for name, by_tree in results.items()}
    inverted, forward = medians.values()
    print(f"\nthis tree: forward / inverted (medians) = {forward / inverted:.2f}")
    counted = subprocess.run(
        [sys.executable, __file__, "--count"],
        env={**os.environ, "NUMBA_DISABLE_JIT": "1"},
        capture_output=True,
        text=True,
        check=True,
    )
    print("\n| route | library calls of one evaluation (this tree) |")
    print("|---|---|")
    print(counted.stdout, end="")
    write_comparison(
        "dynamics",
        "Operational-space dynamics: inverted against forward chain",
        "The paper's two formulations of the end-effector dynamics at 500 random states of the "
        f"7-joint chaser, µs per call; the speed-up is against `{commit_of(args.baseline)}`. "
        f"In this tree forward / inverted = {forward / inverted:.2f} (the paper claims the "
        "inverted chain is cheaper; written lean, both cost about the same).",
        f"python bench/bench_dynamics.py --repeats {args.repeats} --baseline {args.baseline}",
        results,
        "What each route calls, one evaluation:\n\n| route | library calls |\n|---|---|\n"
        + counted.stdout,
    )


def print_counts() -> None:
    robot = FreeFloatingRobot.from_urdf(default_urdf())
    rng = np.random.default_rng(0)
    quat = pin.Quaternion(rng.normal(size=4)).normalized()
    state = RobotState(
        rng.normal(size=3),
        quat.coeffs(),
        rng.normal(size=6),
        rng.normal(size=7),
        rng.normal(size=7),
    )
    for name, route in ROUTES.items():
        counts = operation_counts(route, robot, state)
        print(f"| {name} | {', '.join(f'{k} ×{v}' for k, v in sorted(counts.items()))} |")


if __name__ == "__main__":
    main()
