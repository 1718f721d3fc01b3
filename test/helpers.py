"""Helpers shared by the tests: the chaser URDF, seeded random states, a relative-error check."""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin

from space_robot_impedance.core.model import RobotState
from space_robot_impedance.params.controller import PlanCache

#: the plans of this test process: scenarios that differ only in the plant share one
PLANS = PlanCache()

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHASER_URDF = os.path.join(REPO, "config", "chaser.urdf")


def random_state(rng: np.random.Generator, n: int = 7, speed: float = 0.5) -> RobotState:
    """A random state with non-zero base twist and joint rates (so non-zero momentum)."""
    quat = pin.Quaternion(rng.normal(size=4))
    quat.normalize()
    return RobotState(
        base_position=rng.normal(size=3),
        base_orientation=quat.coeffs(),
        base_twist=speed * rng.normal(size=6),
        joint_positions=rng.uniform(-2.0, 2.0, n),
        joint_velocities=speed * rng.normal(size=n),
    )


def assert_rel_close(actual, expected, rtol: float, what: str = "") -> None:
    """Relative error in the Frobenius norm, with both arrays in the failure message."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    scale = max(np.linalg.norm(expected), np.finfo(float).tiny)
    error = np.linalg.norm(actual - expected) / scale
    assert error <= rtol, (
        f"{what}: relative error {error:.3e} > {rtol:.1e}\n"
        f"actual=\n{actual}\nexpected=\n{expected}"
    )


class ParallelRuns:
    """Long in-process runs computed on every core while the tests that need them wait.

    The first :meth:`get` submits ``function(*key)`` for every key, in order, to a pool of
    *spawned* processes (a fork of a process with DDS threads could inherit a held lock);
    tests asking in the same order wait at most about one run. :meth:`close` cancels what
    no test asked for (a ``-k`` selection) and waits for the pool, so no run outlives its
    module and loads the machine under the next module's timing-sensitive tests."""

    def __init__(self, function, keys, workers: int | None = None) -> None:
        self.function, self.keys = function, list(keys)
        self.workers = workers or min(2, os.cpu_count() or 1)
        self._pool = None
        self._futures: list = []  # by position in keys (a key need not be hashable)

    def get(self, key):
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=multiprocessing.get_context("spawn")
            )
            self._futures = [self._pool.submit(self.function, *wanted) for wanted in self.keys]
        if key not in self.keys:
            self.keys.append(key)
            self._futures.append(self._pool.submit(self.function, *key))
        return self._futures[self.keys.index(key)].result()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def scenario_run(family: str, case: str, duration: float, sensor: str, overrides: tuple):
    """(scenario after the run, result, stability report at the contact configuration) of
    one of the paper's scenarios in-process (a :class:`ParallelRuns` function)."""
    from space_robot_impedance.params.scenarios import scenario_files

    scenario = cached_scenario(scenario_files(family, case, sensor), dict(overrides))
    report = scenario.stability()
    return scenario, scenario.run(duration), report


def cached_scenario(files, controller_overrides=None, sim_overrides=None):
    """:meth:`Scenario.from_files` with this process's :data:`PLANS`."""
    from space_robot_impedance.study.loop.closed_loop import Scenario

    return Scenario.from_files(files, controller_overrides, sim_overrides, PLANS)
