"""What the lock-step benches share: a ROS domain of the bench's own, the runner's node
commands swapped for others, variants alternated round by round, and this tree's nodes
beside a baseline's."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path

import numpy as np


def own_domain() -> None:
    """The benches' nodes in a ROS domain of this process's own (unless ROS_DOMAIN_ID is
    set), discovered on this host only."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


@contextmanager
def nodes_started_as(commands: dict[str, list[str]]) -> Iterator[None]:
    """Inside it, ``run_scenarios`` starts each node named in ``commands`` with that command
    line, the others as installed."""
    from space_robot_impedance.ros import runner

    installed = runner.executable
    runner.executable = lambda node: commands.get(node) or installed(node)
    try:
        yield
    finally:
        runner.executable = installed


def alternated(
    args,
    variants: dict[object, Callable[[], AbstractContextManager]],
    options: Callable[[object], dict],
) -> dict:
    """Each variant's real-time factor per round, the variants alternated ``rounds``
    times: each run is made inside ``variants[key]()`` (its set-up, undone after it), with
    ``run_one``'s keyword arguments ``options(key)`` (``record``, ``cpu_dma_latency``). The
    bags are not read."""
    import rclpy

    from space_robot_impedance.ros.runner import run_one

    rclpy.init()
    status_node = rclpy.create_node("bench_alternated")
    rows: dict = {key: [] for key in variants}
    try:
        with tempfile.TemporaryDirectory() as out:
            for _ in range(args.rounds):
                for key, variant in variants.items():
                    with variant():
                        result, _ = run_one(
                            "recommended/case1",
                            out,
                            args.seconds,
                            True,
                            status_node=status_node,
                            judge=False,  # the responder publishes no telemetry to judge
                            **{"record": True, **options(key)},
                        )
                    rows[key].append(result["real_time_factor"])
    finally:
        status_node.destroy_node()
        rclpy.try_shutdown()
    return rows


def rounds_cell(runs: list[float]) -> str:
    """A table row's end: each run's real-time factor, the median and its time per step."""
    median = np.median(runs)
    return f"{' / '.join(f'{rtf:.2f}' for rtf in runs)} | {median:.2f} | {1e3 / median:.0f} |"


#: the row of this tree's nodes composed in one process (``composed``)
COMPOSED_ROW = "this tree, composed"


def against(baseline: str, seconds: float, rounds: int) -> dict[str, list[tuple[float, float]]]:
    """The nodes of ``baseline`` and of this tree as separate processes, and this tree's
    composed in one (:data:`COMPOSED_ROW`), alternated ``rounds`` times after one warm-up
    run each, with the recorder: {row: [(real-time factor, CPU s per step)]}."""
    import resource

    import rclpy
    from harness import REPO, baseline_tree

    from space_robot_impedance import topics
    from space_robot_impedance.ros.cpu_latency import CpuLatencyRequest
    from space_robot_impedance.ros.runner import run_one
    from space_robot_impedance.study.runs import scenario_launch as launch
    from space_robot_impedance.study.runs.scenario_launch import RUN_CPU_DMA_LATENCY

    # the other tree's nodes refuse a parameter they do not have (this tree's clock_period)
    this_trees_overrides = launch.runner_overrides

    def known_parameters(tree) -> dict[str, set[str]]:
        """Each node's parameter names in ``tree`` (the runner's overrides are this tree's)."""
        script = (
            "import json; from space_robot_impedance.params.sim import SIM_PARAMETERS as s; "
            "from space_robot_impedance.params.controller import CONTROLLER_PARAMETERS as c; "
            "print(json.dumps([[p.name for p in s], [p.name for p in c]]))"
        )
        env = {**os.environ, "PYTHONPATH": str(tree)}
        output = subprocess.run(
            [sys.executable, "-c", script], env=env, cwd=folder, capture_output=True, check=True
        ).stdout
        sim, controller = json.loads(output)
        return {topics.SIM_NODE: set(sim), topics.CONTROLLER_NODE: set(controller)}

    def one_run(tree, out, composed: bool = False) -> tuple[float, float]:
        os.environ["PYTHONPATH"] = str(tree)  # the children's imports come from ``tree``
        declared = known[tree]
        launch.runner_overrides = lambda *a, **k: {
            node: {
                "ros__parameters": {
                    n: v for n, v in section["ros__parameters"].items() if n in declared[node]
                }
            }
            for node, section in this_trees_overrides(*a, **k).items()
        }
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        result, _ = run_one(
            "recommended/case1", out, seconds, True, True, status_node, composed=composed
        )
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        return result["real_time_factor"], cpu / ((seconds + result["contact_time"]) * 1e3)

    # a tree before cpu_dma_latency cannot hold it: this process holds it for both trees
    try:
        latency = CpuLatencyRequest(RUN_CPU_DMA_LATENCY)
    except OSError as error:
        latency = None
        print(f"bench_dds --against: the CPUs' wake-up latency is not held ({error.strerror})")
    rclpy.init()
    status_node = rclpy.create_node("bench_against")
    folder = tempfile.mkdtemp()
    try:
        trees = {baseline: baseline_tree(baseline, Path(folder)), "this tree": REPO}
        # ``python -m`` puts the working directory first on a child's path: not the repository
        os.chdir(folder)
        known = {tree: known_parameters(tree) for tree in trees.values()}
        runs = {name: (tree, False) for name, tree in trees.items()}
        runs[COMPOSED_ROW] = (REPO, True)
        rows: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
        with tempfile.TemporaryDirectory() as out:
            for tree in trees.values():
                one_run(tree, out)  # warm-up: the kernels' caches
            for _ in range(rounds):
                for name, (tree, composed) in runs.items():
                    rows[name].append(one_run(tree, out, composed))
    finally:
        shutil.rmtree(folder)
        if latency is not None:
            latency.close()
    status_node.destroy_node()
    rclpy.try_shutdown()
    return rows
