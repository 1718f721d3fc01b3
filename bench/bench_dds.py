"""Lock-step over DDS: the two nodes as processes, with and without the recorder.

    python bench/bench_dds.py [--seconds 10] [--against COMMIT [--rounds 3]]

Runs recommended/case1 with run_scenarios' machinery, without and with the bag recorder,
each twice: once alone (the real-time factor), once with a probe node in this process that
measures the time from receiving a state on /joint_states to receiving the command that
answers it (median, p99: one DDS hop, the controller's work, and a second hop). The probe
is a third and fourth reader of those topics, whose CPU the nodes share: its run's
real-time factor is shown beside.

``--against COMMIT``: then the nodes of that commit (its ``git archive``, put first on the
children's ``PYTHONPATH``, started outside the repository; the runner and the parameter files
are this tree's) and of this
tree, with the recorder, alternated ``--rounds`` times after one warm-up run of each (numba
compiles the other tree's kernels there): each run's real-time factor and the three
processes' CPU per simulated step (start-up included), medians and their ratio. This
machine's real-time factor moves by ±25 % between runs; alternating is what makes the
comparison.

``--floor``: the simulator against ``bench/floor_responder.py`` in the controller's place (it
answers each complete state with zero torque at once) and against the real controller, with
and without the recorder, alternated ``--rounds`` times: what lock-step costs without the
controller's work, and what that work adds. ``--work 0,100,200`` makes one responder for each
of those amounts of CPU work per answer [µs] (a busy loop before it answers): the real-time
factor as a function of the controller's own work, i.e. the work budget real time leaves.

``--cpu-latency``: lock-step with the recorder, the nodes holding the CPUs' wake-up latency at
0 µs (``cpu_dma_latency``, the runner's default) and not holding it, alternated ``--rounds``
times: what idle CPUs sleeping between steps cost.

``--recorder-transport``: lock-step with the recorder over UDP (the package's,
``params.resources.RECORDER_TRANSPORT``) and over Fast DDS's default (shared memory),
alternated ``--rounds`` times: what the recorder's transport costs.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--against", help="a commit whose nodes to run beside this tree's")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument(
        "--floor", action="store_true", help="only the floor: a zero-torque responder's place"
    )
    parser.add_argument(
        "--work",
        default="0",
        help="--floor: the responders' CPU work per answer, comma-separated µs (default 0)",
    )
    parser.add_argument(
        "--cpu-latency",
        action="store_true",
        help="only the nodes holding the CPUs' wake-up latency at 0 µs against not holding it",
    )
    parser.add_argument(
        "--recorder-transport",
        action="store_true",
        help="only the recorder over UDP against it over shared memory",
    )
    args = parser.parse_args()
    own_domain()
    if args.floor:
        floor(args)
        return
    if args.recorder_transport:
        recorder_transport(args)
        return
    if args.cpu_latency:
        cpu_latency(args)
        return
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from space_robot_impedance.ros import conversions as conv
    from space_robot_impedance.ros.qos import STATE_QOS
    from space_robot_impedance.ros.runner import run_one

    rclpy.init()
    status_node = rclpy.create_node("bench_status")
    probe_context = rclpy.Context()
    rclpy.init(context=probe_context)
    probe = rclpy.create_node("bench_probe", context=probe_context)
    arrivals: dict[str, dict[int, float]] = {"state": {}, "command": {}}

    def probe_subscriptions() -> list:
        return [
            probe.create_subscription(
                JointState,
                "/joint_states",
                lambda m: arrivals["state"].setdefault(
                    conv.nanoseconds(m.header.stamp), time.perf_counter()
                ),
                STATE_QOS,
            ),
            probe.create_subscription(
                Float64MultiArray,
                "/effort_controller/commands",
                lambda m: arrivals["command"].setdefault(
                    conv.parse_command(m)[1], time.perf_counter()
                ),
                STATE_QOS,
            ),
        ]

    executor = SingleThreadedExecutor(context=probe_context)
    executor.add_node(probe)
    spinning = threading.Thread(target=executor.spin, daemon=True)
    spinning.start()
    rows = []
    with tempfile.TemporaryDirectory() as out:
        for record in (False, True):
            # unprobed first: the probe's two subscriptions cost CPU the nodes share
            result, _ = run_one("recommended/case1", out, args.seconds, True, record, status_node)
            for kind in arrivals.values():
                kind.clear()
            subscriptions = probe_subscriptions()
            probed, _ = run_one("recommended/case1", out, args.seconds, True, record, status_node)
            for subscription in subscriptions:
                probe.destroy_subscription(subscription)
            common = sorted(set(arrivals["state"]) & set(arrivals["command"]))[500:]
            latency = 1e6 * np.array(
                [arrivals["command"][t] - arrivals["state"][t] for t in common]
            )
            rows.append((record, result["real_time_factor"], probed["real_time_factor"], latency))
    executor.shutdown()
    probe.destroy_node()
    status_node.destroy_node()
    rclpy.try_shutdown(context=probe_context)
    rclpy.try_shutdown()
    print(
        f"lock-step over DDS, recommended/case1, {args.seconds:g} s at 1 kHz, 2 nodes (+ recorder)"
    )
    print(
        "| recorder | steps per wall second | real-time factor | with the probe | "
        "state -> command median µs | p99 µs |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for record, rtf, probed_rtf, latency in rows:
        print(
            f"| {'on' if record else 'off'} | {1000 * rtf:.0f} | {rtf:.2f} | {probed_rtf:.2f} | "
            f"{np.median(latency):.0f} | {np.percentile(latency, 99):.0f} |"
        )
    print(f"\nratio without / with recorder: {rows[0][1] / rows[1][1]:.2f}")
    if args.against:
        against(args)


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
    """Each variant's real-time factor per round, the variants alternated ``args.rounds``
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


def _rounds(runs: list[float]) -> str:
    """A table row's end: each run's real-time factor, the median and its time per step."""
    median = np.median(runs)
    return f"{' / '.join(f'{rtf:.2f}' for rtf in runs)} | {median:.2f} | {1e3 / median:.0f} |"


def floor(args) -> None:
    """The simulator against the zero-torque responder and against the controller, with and
    without the recorder, alternated."""
    from space_robot_impedance import topics

    responder = [sys.executable, str(Path(__file__).with_name("floor_responder.py"))]
    works = [float(us) for us in args.work.split(",")]

    def in_place_of_the_controller(work: float | None):
        commands = (
            {} if work is None else {topics.CONTROLLER_NODE: [*responder, "--work", f"{work:g}"]}
        )
        return lambda: nodes_started_as(commands)

    names = {
        **{work: f"zero-torque responder, {work:g} µs of work" for work in works},
        None: "controller",
    }
    variants = {
        (names[work], record): in_place_of_the_controller(work)
        for record in (False, True)
        for work in names
    }
    rows = alternated(args, variants, lambda key: {"record": key[1]})
    print(
        f"lock-step floor, recommended/case1, {args.seconds:g} s, the simulator against a "
        f"zero-torque responder and against the controller, alternated {args.rounds} times"
    )
    print(
        "| in the controller's place | recorder | real-time factor per run | median | "
        "µs per step |"
    )
    print("|---|---|---|---:|---:|")
    for (name, record), runs in rows.items():
        print(f"| {name} | {'on' if record else 'off'} | {_rounds(runs)}")


def recorder_transport(args) -> None:
    """Lock-step with the recorder over UDP and over shared memory, alternated."""
    from space_robot_impedance.params.resources import RECORDER_TRANSPORT

    ((variable, udp),) = RECORDER_TRANSPORT.items()

    @contextmanager
    def transport(value: str | None) -> Iterator[None]:
        yours = os.environ.pop(variable, None)
        if value is not None:
            os.environ[variable] = value
        try:
            yield
        finally:
            os.environ.pop(variable, None)
            if yours is not None:
                os.environ[variable] = yours

    # named in the environment, the variable is every node's: DEFAULT is what the nodes have
    # anyway, and the recorder's only change
    variants = {
        f"{udp} (the package's)": lambda: transport(None),
        "shared memory (Fast DDS's default)": lambda: transport("DEFAULT"),
    }
    rows = alternated(args, variants, lambda key: {})
    print(
        f"lock-step with the recorder, recommended/case1, {args.seconds:g} s, the recorder's "
        f"transport alternated {args.rounds} times"
    )
    print("| recorder's transport | real-time factor per run | median | µs per step |")
    print("|---|---|---:|---:|")
    for name, runs in rows.items():
        print(f"| {name} | {_rounds(runs)}")


def cpu_latency(args) -> None:
    """Lock-step with the recorder, the nodes holding the CPUs' wake-up latency at 0 µs
    (the runner's default) and not holding it, alternated."""
    from space_robot_impedance.ros.cpu_latency import DEVICE

    if not os.access(DEVICE, os.W_OK):  # nothing to compare (make bench goes on)
        print(f"bench_dds --cpu-latency: {DEVICE} is not writable here: no comparison")
        return
    names = {0: "0 µs (the runner's)", -1: "-1 (none)"}
    variants = dict.fromkeys(names, contextlib.nullcontext)
    rows = alternated(args, variants, lambda value: {"cpu_dma_latency": value})
    print(
        f"lock-step with the recorder, recommended/case1, {args.seconds:g} s, the nodes' "
        f"cpu_dma_latency alternated {args.rounds} times"
    )
    print("| cpu_dma_latency | real-time factor per run | median | µs per step |")
    print("|---|---|---:|---:|")
    for value, runs in rows.items():
        print(f"| {names[value]} | {_rounds(runs)}")


def against(args) -> None:
    """The nodes of ``args.against`` and of this tree, alternated, with the recorder."""
    import resource

    import rclpy
    from side_by_side import REPO, baseline_tree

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

    def one_run(tree, out) -> tuple[float, float]:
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
        result, _ = run_one("recommended/case1", out, args.seconds, True, True, status_node)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        return result["real_time_factor"], cpu / ((args.seconds + result["contact_time"]) * 1e3)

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
        trees = {args.against: baseline_tree(args.against, Path(folder)), "this tree": REPO}
        # ``python -m`` puts the working directory first on a child's path: not the repository
        os.chdir(folder)
        known = {tree: known_parameters(tree) for tree in trees.values()}
        rows: dict[str, list[tuple[float, float]]] = {name: [] for name in trees}
        with tempfile.TemporaryDirectory() as out:
            for tree in trees.values():
                one_run(tree, out)  # warm-up: the kernels' caches
            for _ in range(args.rounds):
                for name, tree in trees.items():
                    rows[name].append(one_run(tree, out))
    finally:
        shutil.rmtree(folder)
        if latency is not None:
            latency.close()
    status_node.destroy_node()
    rclpy.try_shutdown()
    print(
        f"\nlock-step with the recorder, recommended/case1, {args.seconds:g} s, the nodes of "
        f"{args.against} and of this tree alternated {args.rounds} times"
    )
    print("| nodes | real-time factor per run | median | CPU per step, median [ms] |")
    print("|---|---|---:|---:|")
    medians = {}
    for name, runs in rows.items():
        rtf, cpu = (np.median([run[i] for run in runs]) for i in (0, 1))
        medians[name] = (rtf, cpu)
        listed = " / ".join(f"{run[0]:.2f}" for run in runs)
        print(f"| {name} | {listed} | {rtf:.2f} | {1e3 * cpu:.2f} |")
    (old_rtf, old_cpu), (new_rtf, new_cpu) = medians.values()
    print(
        f"\nthis tree / {args.against}: real-time factor {new_rtf / old_rtf:.2f}×, CPU per step "
        f"{new_cpu / old_cpu:.2f}×"
    )


if __name__ == "__main__":
    main()
