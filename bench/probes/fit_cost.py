"""What does the identification's fit cost, per update and per share of the loop, and how
often does Levenberg-Marquardt reach its step limit?

    python bench/probes/fit_cost.py [--duration 30] [--case case1]

Runs recommended/<case> with the realistic profile in-process (the nodes' sessions, fits
inline) and times, with ``perf_counter`` around the estimator's methods, each update's
``_solve`` (the extra variances re-estimated and the posterior fitted), the evaluations of
the residuals with and without their Jacobian, and counts the Jacobian evaluations of each
fit (``ITERATIONS`` + 1 = the fit stopped at its step limit, not at convergence).
"""

from __future__ import annotations

import argparse
import collections
import time

from space_robot_impedance import Scenario, scenario_files
from space_robot_impedance.core import estimation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--case", default="case1")
    args = parser.parse_args()
    spent: dict[str, float] = collections.defaultdict(float)
    calls: collections.Counter = collections.Counter()
    jacobians_per_fit: list[int] = []
    cls = estimation.GraspedInertiaEstimator

    def timed(name: str):
        method = getattr(cls, name)

        def wrapper(self, *a, **k):
            if name == "_evaluate" and a[-1]:
                calls["jacobian"] += 1
            start = time.perf_counter()
            try:
                return method(self, *a, **k)
            finally:
                spent[name] += time.perf_counter() - start
                calls[name] += 1

        setattr(cls, name, wrapper)

    for name in ("_solve", "_fit", "_reweight", "_evaluate"):
        timed(name)
    fit = cls._fit

    def counted(self, problem):
        before = calls["jacobian"]
        try:
            return fit(self, problem)
        finally:
            jacobians_per_fit.append(calls["jacobian"] - before)

    cls._fit = counted
    scenario = Scenario.from_files(scenario_files("recommended", args.case, "realistic"))
    start = time.perf_counter()
    scenario.run(args.duration)
    wall = time.perf_counter() - start
    estimator = scenario.controller.estimator
    print(
        f"recommended/{args.case}, realistic, {args.duration:g} s in-process: {wall:.1f} s "
        f"wall, {estimator.windows} windows, {estimator.updates} updates"
    )
    print("| method | calls | total [s] | per call [ms] | share of the loop |")
    print("|---|---:|---:|---:|---:|")
    for name in ("_solve", "_fit", "_reweight", "_evaluate"):
        per = 1e3 * spent[name] / max(calls[name], 1)
        share = spent[name] / wall
        print(f"| {name} | {calls[name]} | {spent[name]:.2f} | {per:.2f} | {share:.0%} |")
    capped = sum(n == estimation.ITERATIONS + 1 for n in jacobians_per_fit)
    print(
        f"\n{len(jacobians_per_fit)} fits; {capped} stopped at the step limit "
        f"({estimation.ITERATIONS} steps), the rest converged"
    )


if __name__ == "__main__":
    main()
