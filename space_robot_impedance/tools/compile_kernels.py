"""Compile (or load from the on-disk cache) every numba kernel of the package.

    compile_kernels

Run once after installing (``make setup`` does), so that no node compiles at start-up; it
prints the time taken. The kernels are compiled through their real call sites (each law and
task frame with both sensor profiles, the forward chain, the planner, the plant), so every
argument layout they see at run time is in the cache. See
:mod:`space_robot_impedance.core.kernels`.
"""

from __future__ import annotations

import time

from ..core.dynamics import forward_chain
from ..params.scenarios import scenario_files
from ..study.loop.closed_loop import Scenario
from .cli import tool_parser


def compile_all() -> float:
    """Run every kernel once through its real call sites; returns the wall time [s]."""
    start = time.perf_counter()
    for sensor in ("ideal", "realistic"):
        for frame in ("base", "inertial"):
            scenario = Scenario.from_files(
                scenario_files("recommended", "case1", sensor), {"task_frame": frame}
            )
            scenario.run(0.005)  # the pre-contact phase (tare), then 5 steps in contact
    forward_chain(scenario.controller.robot, scenario.plant.state())
    return time.perf_counter() - start


def main() -> None:
    tool_parser("compile_kernels", __doc__).parse_args()
    print(f"kernels compiled or loaded in {compile_all():.1f} s")


if __name__ == "__main__":
    main()
