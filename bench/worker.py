"""The benchmark cases, run for :mod:`harness` in the tree named on the command line.

    python bench/worker.py TREE   (then one JSON request per line on stdin)

Each request ``{"case": name, "repeats": n}`` is answered with ``{"seconds": [...]}``, the
wall time of each repeat. Cases use only the public functions both trees have.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable

if __name__ == "__main__":
    sys.path.insert(0, sys.argv[1])  # the tree under test, ahead of any installed copy

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from space_robot_impedance import (  # noqa: E402 - the public names both trees have
    RobotState,
    Scenario,
    forward_chain,
    inverted_chain,
    scenario_files,
)

#: law name -> (sensor profile, controller overrides) of recommended/case1
LAWS = {
    "(16)-(18), no force feedback": (
        "ideal",
        {"force_feedback": False, "wrench_prediction": False},
    ),
    "(21)-(23), sensor as read (paper)": (
        "ideal",
        {"force_feedback": True, "wrench_prediction": False},
    ),
    "recommended, ideal profile": ("ideal", {}),
    "recommended, realistic profile": ("realistic", {}),
}
CLOSED_LOOP_SECONDS = 1.0


def _controller_case(sensor: str, overrides: dict, frame: str) -> Callable[[], None]:
    scenario = Scenario.from_files(
        scenario_files("recommended", "case1", sensor), {**overrides, "task_frame": frame}
    )
    state = scenario.plant.state()
    reference = scenario.plan.reference(0.5)
    wrench = scenario.plant.internal_wrench(np.zeros(7), frame="ee")
    held = np.zeros(7)
    return lambda: scenario.controller.step(state, reference, wrench, held)


def _random_states(robot, count: int = 500) -> list:
    rng = np.random.default_rng(0)
    states = []
    for _ in range(count):
        quat = pin.Quaternion(rng.normal(size=4))
        quat.normalize()
        states.append(
            RobotState(
                rng.normal(size=3),
                quat.coeffs(),
                0.5 * rng.normal(size=6),
                rng.uniform(-2.0, 2.0, robot.n_joints),
                0.5 * rng.normal(size=robot.n_joints),
            )
        )
    return states


def _chain_case(route) -> Callable[[], None]:
    robot = Scenario.from_files(scenario_files("recommended", "case1")).controller.robot
    states = _random_states(robot)
    index = iter(range(10**9))
    return lambda: route(robot, states[next(index) % len(states)])


def _plant_case() -> tuple[Callable[[], None], Callable[[], None]]:
    """A step from the contact state (back there every 200 steps, before the free arm
    reaches a joint stop: the stop's substeps are another case)."""
    plant = Scenario.from_files(scenario_files("recommended", "case1")).plant
    contact, tau, count = plant.state(), np.zeros(7), iter(range(10**9))

    def back_to_contact() -> None:
        if next(count) % 200 == 0:
            plant.set_state(contact)

    return lambda: plant.step(tau), back_to_contact


def make_case(name: str) -> tuple[Callable[[], None], Callable[[], None] | None]:
    """(timed call, untimed set-up before each call or None)."""
    if name.startswith("controller: "):
        law, frame = name.removeprefix("controller: ").rsplit(", ", 1)
        return _controller_case(*LAWS[law], frame), None
    if name == "inverted chain, eqs (1)-(4)":
        return _chain_case(inverted_chain), None
    if name == "forward chain, eqs (5)-(11)":
        return _chain_case(forward_chain), None
    if name == "plant step":
        return _plant_case()
    if name.startswith("closed loop"):
        holder = {}

        def fresh() -> None:
            holder["scenario"] = Scenario.from_files(
                scenario_files("recommended", "case1", "realistic")
            )

        return lambda: holder["scenario"].run(CLOSED_LOOP_SECONDS), fresh
    raise ValueError(f"unknown case {name!r}")


def main() -> None:
    cases: dict[str, tuple] = {}
    for line in sys.stdin:
        request = json.loads(line)
        try:
            if request["case"] not in cases:
                call, setup = cases[request["case"]] = make_case(request["case"])
                for _ in range(0 if request["case"].startswith("closed loop") else 20):
                    if setup is not None:  # warm-up
                        setup()
                    call()
            call, setup = cases[request["case"]]
            seconds = []
            for _ in range(request["repeats"]):
                if setup is not None:
                    setup()
                start = time.perf_counter()
                call()
                seconds.append(time.perf_counter() - start)
            reply = {"seconds": seconds}
        except Exception as error:  # reported to the driver, which names the tree
            reply = {"error": f"{type(error).__name__}: {error}"}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
