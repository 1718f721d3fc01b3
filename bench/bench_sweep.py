"""Sweep throughput: points per minute of one fixed small sweep, serial in this process
against a Dask LocalCluster of 1, 2, ... single-threaded workers, in one run.

    python bench/bench_sweep.py [--points 8] [--duration 2.0] [--workers 1 2]

The sweep: recommended/case1 with the realistic sensor, the target mass over ``--points``
values (10-2000 kg, inertia scaled with it), ``--duration`` seconds per point. Each
configuration runs the same points from scratch; the rows are checked equal (wall time
aside) so the table compares equal work. A point's cost is its plan (the planner's
feasibility prediction, about 3 s here) plus the run (about 1.5-2 s per simulated second
with the realistic sensor), so points per minute scale with the workers up to the cores;
on a cluster (``sweep --scheduler tcp://...``) with the number of workers.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from harness import write_result

from space_robot_impedance.study.sweep.client import run_sweep
from space_robot_impedance.study.sweep.spec import load_sweep

SWEEP = """
sweep:
  name: bench
  duration: {duration}
  seed: 1
  grid:
    factors:
      target.mass: {{geomspace: [10.0, 2000.0, {points}], scale_with: [target.inertia]}}
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=8)
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, os.cpu_count() or 1])
    args = parser.parse_args()
    directory = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    path = directory / "bench.yaml"
    path.write_text(SWEEP.format(duration=args.duration, points=args.points))
    spec = load_sweep(path)
    configurations = [("serial", None), *(("LocalCluster", n) for n in args.workers)]
    results = []
    reference = None
    for name, workers in configurations:
        started = time.perf_counter()
        run = run_sweep(
            spec,
            directory / f"{name}_{workers}.csv",
            serial=workers is None,
            workers=workers,
            progress=False,
        )
        wall = time.perf_counter() - started
        rows = [{k: v for k, v in r.items() if k != "wall_time"} for r in run.rows]
        if reference is None:
            reference = rows
        elif rows != reference:
            print(f"{name} {workers}: rows differ from the serial ones", file=sys.stderr)
            return 1
        point_times = [r["wall_time"] for r in run.rows]
        results.append((name, workers, wall, float(np.median(point_times))))
    serial_rate = 60.0 * len(reference) / results[0][2]
    print(
        f"sweep of {len(reference)} points x {args.duration:g} s, {os.cpu_count()} cores "
        "(wall time includes starting the cluster)"
    )
    print("| run | workers | wall [s] | median point [s] | points/min | vs serial |")
    print("|---|---:|---:|---:|---:|---:|")
    found = []
    for name, workers, wall, median in results:
        rate = 60.0 * len(reference) / wall
        print(
            f"| {name} | {workers or 1} | {wall:.1f} | {median:.2f} | {rate:.1f} | "
            f"{rate / serial_rate:.2f}x |"
        )
        found.append(
            {
                "run": name,
                "workers": workers or 1,
                "wall [s]": wall,
                "median point [s]": median,
                "points/min": rate,
                "vs serial": rate / serial_rate,
            }
        )
    write_result(
        "sweep",
        "Sweep throughput",
        f"A sweep of {len(reference)} points of {args.duration:g} s (recommended/case1, "
        "realistic, target mass 10-2000 kg), serial and on a Dask LocalCluster; the wall time "
        "includes starting the cluster.",
        f"python bench/bench_sweep.py --points {args.points} --duration {args.duration:g} "
        f"--workers {' '.join(map(str, args.workers))}",
        list(found[0]),
        found,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
