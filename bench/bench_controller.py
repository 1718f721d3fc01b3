"""Cost of one controller step, this tree beside a baseline.

    python bench/bench_controller.py [--repeats 3000] [--baseline REV]

A controller step is state in, torque out (ImpedanceController.step) at the contact state
of recommended/case1, for each law and task frame; the recommended law with each sensor
profile: ``ideal`` uses the reading at full rate, ``realistic`` the estimated body's wrench
with the inertia estimate updating (an iterated EKF step every 0.5 s of control periods: the
p99 shows it). Each case runs in a worker for this tree and one for the baseline, asked in
turn (:mod:`harness`).
"""

from __future__ import annotations

import argparse

from harness import add_baseline_argument, commit_of, compare, table, write_comparison
from worker import LAWS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3000)
    add_baseline_argument(parser)
    args = parser.parse_args()
    steps = [f"controller: {law}, {frame}" for frame in ("base", "inertial") for law in LAWS]
    results = compare(steps, args.repeats, args.baseline)
    print(f"controller step (state in, torque out), {args.repeats} calls each, µs")
    print(table(results))
    write_comparison(
        "controller_step",
        "Controller step",
        "One controller step (state in, torque out) per law and task frame, µs; the speed-up "
        f"is against `{commit_of(args.baseline)}`.",
        f"python bench/bench_controller.py --repeats {args.repeats} --baseline {args.baseline}",
        results,
    )


if __name__ == "__main__":
    main()
