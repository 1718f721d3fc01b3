"""Cost of one controller step, and the in-process closed loop's real-time factor.

    python bench/bench_controller.py [--repeats 2000] [--closed-loop-seconds 60]

A controller step is state in, torque out (ImpedanceController.step) at the contact state
of recommended/case1, for each law and task frame, interleaved so all see the same load; the
recommended law with each sensor profile: ``ideal`` uses the reading at full rate,
``realistic`` the estimated body's wrench with the inertia estimate updating (an iterated EKF
step every 0.5 s of control periods: p99.9 and max show it).
The closed loop is plant + controller + causal sensor at 1 kHz (Scenario.run).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.study.closed_loop import Scenario

LAWS = {
    "(16)-(18), no force feedback": (
        "ideal",
        {"force_feedback": False, "wrench_prediction": False},
    ),
    "(21)-(23), sensor as read (paper)": (
        "ideal",
        {"force_feedback": True, "wrench_prediction": False},
    ),
    "recommended, ideal profile (reading at full rate)": ("ideal", {}),
    "recommended, realistic profile (estimated body, estimate updating)": ("realistic", {}),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--closed-loop-seconds", type=float, default=60.0)
    args = parser.parse_args()
    cases = {}
    for frame in ("base", "inertial"):
        for name, (sensor, overrides) in LAWS.items():
            files = scenario_files("recommended", "case1", sensor)
            scenario = Scenario.from_files(files, {**overrides, "task_frame": frame})
            state = scenario.plant.state()
            wrench = scenario.plant.internal_wrench(np.zeros(7), frame="ee")
            cases[(name, frame)] = (scenario, state, scenario.plan.reference(0.5), wrench)
    samples = {key: [] for key in cases}
    for repeat in range(args.repeats + 100):
        for key, (scenario, state, reference, wrench) in cases.items():
            start = time.perf_counter()
            scenario.controller.step(state, reference, wrench, np.zeros(7))
            if repeat >= 100:  # warm-up
                samples[key].append(time.perf_counter() - start)
    print(f"controller step (state in, torque out), {args.repeats} calls each, interleaved")
    print("| law | task frame | median µs | p99 µs | p99.9 µs | max µs |")
    print("|---|---|---:|---:|---:|---:|")
    for (name, frame), values in samples.items():
        values = 1e6 * np.array(values)
        p99, p999 = np.percentile(values, [99, 99.9])
        print(
            f"| {name} | {frame} | {np.median(values):.0f} | {p99:.0f} | {p999:.0f} | "
            f"{values.max():.0f} |"
        )
    scenario = Scenario.from_files(scenario_files("recommended", "case1", "realistic"))
    start = time.perf_counter()
    scenario.run(args.closed_loop_seconds)
    wall = time.perf_counter() - start
    print(
        f"\nin-process closed loop, recommended/case1, realistic sensor, "
        f"{args.closed_loop_seconds:g} s at 1 kHz: "
        f"{wall:.1f} s wall, real-time factor {args.closed_loop_seconds / wall:.2f}"
    )


if __name__ == "__main__":
    main()
