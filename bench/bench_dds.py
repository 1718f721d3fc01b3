"""Lock-step over DDS with the recorder, this tree's nodes beside a baseline's.

    python bench/bench_dds.py [--seconds 8] [--rounds 3] [--baseline REV]

recommended/case1, the simulator, the controller and the recorder as processes started by
the runner (``ros.runner.run_one``), and this tree's three composed in one process
(``composed``). The nodes of the baseline (its ``git archive`` first on
the children's ``PYTHONPATH``; the runner and the parameter files are this tree's) and of this
tree are alternated ``--rounds`` times after one warm-up run of each: each run's real-time
factor and the three processes' CPU per simulated step. The machine's real-time factor moves
by a quarter between runs; alternating is what makes the comparison.
"""

from __future__ import annotations

import argparse

import numpy as np
from harness import add_baseline_argument, commit_of, write_result
from lockstep import against, own_domain


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0, help="simulated seconds a run")
    parser.add_argument("--rounds", type=int, default=3)
    add_baseline_argument(parser)
    args = parser.parse_args()
    own_domain()
    runs = against(args.baseline, args.seconds, args.rounds)
    print(
        f"\nlock-step with the recorder, recommended/case1, {args.seconds:g} s, the nodes of "
        f"{args.baseline} and of this tree alternated {args.rounds} times"
    )
    print("| nodes | real-time factor per run | median | CPU per step, median [ms] |")
    print("|---|---|---:|---:|")
    found = []
    for name, samples in runs.items():
        rtf, cpu = (float(np.median([run[i] for run in samples])) for i in (0, 1))
        listed = " / ".join(f"{run[0]:.2f}" for run in samples)
        found.append(
            {
                "nodes": name,
                "real-time factor per run": listed,
                "median real-time factor": rtf,
                "CPU per step [ms]": 1e3 * cpu,
            }
        )
        print(f"| {name} | {listed} | {rtf:.2f} | {1e3 * cpu:.2f} |")
    median = [row["median real-time factor"] for row in found]
    ratio, composed = median[1] / median[0], median[2] / median[1]
    print(f"\nthis tree / {args.baseline}: real-time factor {ratio:.2f}x")
    print(f"composed / separate processes: real-time factor {composed:.2f}x")
    write_result(
        "lockstep",
        "Lock-step over DDS with the recorder",
        f"recommended/case1, {args.seconds:g} s runs, the simulator, the controller and the "
        f"recorder as processes, and this tree's composed in one process (`composed`, "
        f"`run_scenarios --composed`); the baseline is `{commit_of(args.baseline)}`. This "
        f"tree's real-time factor is {ratio:.2f}x the baseline's; composed, it is "
        f"{composed:.2f}x this tree's as separate processes.",
        f"python bench/bench_dds.py --seconds {args.seconds:g} --rounds {args.rounds} "
        f"--baseline {args.baseline}",
        list(found[0]),
        found,
    )


if __name__ == "__main__":
    main()
