"""Cost of one controller step and the in-process closed loop, against the baseline commit.

    python bench/bench_controller.py [--repeats 3000] [--loops 6] [--baseline COMMIT]

A controller step is state in, torque out (ImpedanceController.step) at the contact state
of recommended/case1, for each law and task frame; the recommended law with each sensor
profile: ``ideal`` uses the reading at full rate, ``realistic`` the estimated body's wrench
with the inertia estimate updating (an iterated EKF step every 0.5 s of control periods: the
p99 shows it). The closed loop is plant + controller + the realistic sensor at 1 kHz for 1 s
of recommended/case1 (Scenario.run, diagnostics at the telemetry rate). Each case runs in a
worker for this tree and one for the baseline, asked in turn (bench/side_by_side.py).
"""

from __future__ import annotations

import argparse

import numpy as np
from bench_worker import CLOSED_LOOP_SECONDS, LAWS
from side_by_side import BASELINE, compare, table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3000)
    parser.add_argument("--loops", type=int, default=6, help="closed-loop runs per tree")
    parser.add_argument("--baseline", default=BASELINE)
    args = parser.parse_args()
    steps = [f"controller: {law}, {frame}" for frame in ("base", "inertial") for law in LAWS]
    results = compare(steps, args.repeats, baseline=args.baseline)
    print(f"controller step (state in, torque out), {args.repeats} calls each, µs")
    print(table(results))
    loop = compare(["closed loop"], args.loops, batches=args.loops, baseline=args.baseline)
    print(
        f"\nin-process closed loop, recommended/case1, realistic sensor, "
        f"{CLOSED_LOOP_SECONDS:g} s at 1 kHz per run, {args.loops} runs each"
    )
    print("| tree | median wall [s] | real-time factor |")
    print("|---|---:|---:|")
    for tree, seconds in loop["closed loop"].items():
        wall = float(np.median(seconds))
        print(f"| {tree} | {wall:.3f} | {CLOSED_LOOP_SECONDS / wall:.2f} |")


if __name__ == "__main__":
    main()
