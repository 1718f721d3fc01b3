"""Speed of the in-process closed loop, this tree beside a baseline.

    python bench/bench_loop.py [--loops 6] [--baseline REV]

The closed loop is plant + controller + the realistic sensor at 1 kHz for 1 s of
recommended/case1 (Scenario.run, diagnostics at the telemetry rate), in a worker for this
tree and one for the baseline, asked in turn (:mod:`harness`).
"""

from __future__ import annotations

import argparse

import numpy as np
from harness import add_baseline_argument, commit_of, compare, write_result
from worker import CLOSED_LOOP_SECONDS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loops", type=int, default=6, help="closed-loop runs per tree")
    add_baseline_argument(parser)
    args = parser.parse_args()
    loop = compare(["closed loop"], args.loops, args.baseline, batches=args.loops)
    print(
        f"in-process closed loop, recommended/case1, realistic sensor, "
        f"{CLOSED_LOOP_SECONDS:g} s at 1 kHz per run, {args.loops} runs each"
    )
    print("| tree | median wall [s] | real-time factor |")
    print("|---|---:|---:|")
    found = []
    for tree, seconds in loop["closed loop"].items():
        wall = float(np.median(seconds))
        found.append(
            {"tree": tree, "median wall [s]": wall, "real-time factor": CLOSED_LOOP_SECONDS / wall}
        )
        print(f"| {tree} | {wall:.3f} | {CLOSED_LOOP_SECONDS / wall:.2f} |")
    ratio = found[0]["median wall [s]"] / found[1]["median wall [s]"]
    print(f"\nthis tree / baseline: {ratio:.2f}x the speed")
    write_result(
        "closed_loop",
        "In-process closed loop",
        "Plant, sensor model and controller in one process (recommended/case1, realistic "
        f"profile, 1 s at 1 kHz per run); `baseline` is `{commit_of(args.baseline)}`. This "
        f"tree runs {ratio:.2f}x the baseline's speed.",
        f"python bench/bench_loop.py --loops {args.loops} --baseline {args.baseline}",
        ["tree", "median wall [s]", "real-time factor"],
        found,
    )


if __name__ == "__main__":
    main()
