"""What a busy neighbour costs a thread on this machine: are its two CPUs two cores' worth?

    python bench/probes/cores.py [--repeats 5]

Times two fixed workloads pinned to CPU 0 — the controller's kind (6x6 numpy solves) and plain
Python — alone, beside a busy process pinned to the other CPU, and beside one pinned to the
same CPU (time-sliced: half speed by construction). If the second CPU were a core of its own,
the middle column would equal the first. Lock-step runs three processes (simulator,
controller, recorder) plus Fast DDS's threads: where the neighbour costs as much as sharing,
their speed is set by the sum of their CPU per step, not by the busiest one.

Then what waking a process on the other CPU costs: a one-byte pipe ping-pong between two
processes, both on CPU 0 and one on each CPU (median round trip of 20 000): each lock-step
hop is such wake-ups (Fast DDS's listener thread, then the executor's).

Then what a step costs when it comes after a wait, as each lock-step step does: the
controller's step (recommended/case1, realistic sensor; median of 2000 calls) back to back,
after a 0.5 ms sleep, after the same sleep with idle-priority busy processes on both CPUs
(the vCPU never halts), holding the CPUs' wake-up latency at 0 µs (``cpu_dma_latency``: idle
CPUs poll), and after reading 8 MB (its caches evicted by other work).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext

import numpy as np

BUSY = "while True: pass"


def numpy_solves() -> None:
    a = np.random.default_rng(0).random((6, 6)) + 3.0 * np.eye(6)
    b = np.ones(6)
    for _ in range(20_000):
        np.linalg.solve(a, b)


def plain_python() -> None:
    total = 0
    for i in range(3_000_000):
        total += i * i


def timed(work, repeats: int) -> float:
    """Median wall seconds of ``work`` in this process, pinned to CPU 0."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def beside(cpu: int | None, work, repeats: int) -> float:
    """``timed(work)`` with a busy process pinned to ``cpu`` (None: alone)."""
    if cpu is None:
        return timed(work, repeats)
    busy = subprocess.Popen([sys.executable, "-c", BUSY])
    try:
        os.sched_setaffinity(busy.pid, {cpu})
        time.sleep(0.3)  # it is spinning
        return timed(work, repeats)
    finally:
        busy.kill()
        busy.wait()


def ping_pong(cpus: tuple[int, int], trips: int = 20_000) -> float:
    """Mean µs per round trip of one byte between this process on ``cpus[0]`` and a child
    on ``cpus[1]``, through two pipes."""
    to_child, from_parent = os.pipe()
    to_parent, from_child = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: echo each byte back
        os.sched_setaffinity(0, {cpus[1]})
        for _ in range(trips):
            os.write(from_child, os.read(to_child, 1))
        os._exit(0)
    os.sched_setaffinity(0, {cpus[0]})
    start = time.perf_counter()
    for _ in range(trips):
        os.write(from_parent, b"x")
        os.read(to_parent, 1)
    elapsed = time.perf_counter() - start
    os.waitpid(pid, 0)
    for fd in (to_child, from_parent, to_parent, from_child):
        os.close(fd)
    return 1e6 * elapsed / trips


def controller_step():
    """The core controller's step on one recommended/case1 state (realistic sensor), compiled
    and warm, as a call."""
    from space_robot_impedance.params.scenarios import scenario_files
    from space_robot_impedance.study.loop.closed_loop import Scenario

    scenario = Scenario.from_files(scenario_files("recommended", "case1", "realistic"))
    state, effort = scenario.plant.state(), np.zeros(scenario.controller.robot.n_joints)
    wrench = scenario.plant.internal_wrench(effort, frame="ee")
    reference = scenario.plan.reference(0.5)

    def step() -> None:
        scenario.controller.step(state, reference, wrench, effort)

    for _ in range(500):
        step()
    return step


def step_after(step, between, calls: int = 2000) -> float:
    """Median µs of ``step()``, each call after ``between()``."""
    times = []
    for _ in range(calls):
        between()
        start = time.perf_counter_ns()
        step()
        times.append(time.perf_counter_ns() - start)
    return float(np.median(times)) / 1e3


@contextmanager
def idle_spinners(cpus: list[int]) -> Iterator[bool]:
    """An idle-priority busy process on each of ``cpus`` (a vCPU that never halts)."""
    spinners = [
        subprocess.Popen(
            ["chrt", "--idle", "0", "taskset", "-c", str(cpu), sys.executable, "-c", BUSY]
        )
        for cpu in cpus
    ]
    try:
        time.sleep(0.3)  # they are spinning
        yield True
    finally:
        for spinner in spinners:
            spinner.kill()
            spinner.wait()


@contextmanager
def latency_held() -> Iterator[bool]:
    """This process holding the CPUs' wake-up latency at 0 µs; False where the device cannot
    be written."""
    from space_robot_impedance.ros.cpu_latency import CpuLatencyRequest

    try:
        request = CpuLatencyRequest(0)
    except OSError:
        yield False
        return
    try:
        yield True
    finally:
        request.close()


def step_after_sleep(step, seconds: float, beside: AbstractContextManager) -> float | None:
    """``step_after`` a sleep of ``seconds``, inside ``beside`` (None when it says it could
    not be set up)."""
    with beside as ready:
        return step_after(step, lambda: time.sleep(seconds)) if ready else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        sys.exit("bench_cores: needs two CPUs")
    os.sched_setaffinity(0, {cpus[0]})
    print(f"a workload pinned to CPU {cpus[0]}, medians of {args.repeats} [ms]")
    print("| workload | alone | busy process on CPU 1 | busy process on CPU 0 | CPU 1 / alone |")
    print("|---|---:|---:|---:|---:|")
    for name, work in (("numpy 6x6 solves", numpy_solves), ("plain Python", plain_python)):
        alone, other, same = (beside(cpu, work, args.repeats) for cpu in (None, cpus[1], cpus[0]))
        print(
            f"| {name} | {1e3 * alone:.0f} | {1e3 * other:.0f} | {1e3 * same:.0f} | "
            f"{other / alone:.2f}× |"
        )
    same, across = ping_pong((cpus[0], cpus[0])), ping_pong((cpus[0], cpus[1]))
    print("\na pipe ping-pong between two processes, µs per round trip")
    print("| both on CPU 0 | one on each CPU | ratio |")
    print("|---:|---:|---:|")
    print(f"| {same:.1f} | {across:.1f} | {across / same:.1f}× |")
    pause = 0.5e-3
    evicting = np.ones(8 * 2**20 // 8)
    step = controller_step()
    back_to_back = step_after(step, lambda: None)
    rows = {
        "back to back": back_to_back,
        "after a 0.5 ms sleep": step_after_sleep(step, pause, nullcontext(True)),
        "after a 0.5 ms sleep, idle-priority busy processes on both CPUs": step_after_sleep(
            step, pause, idle_spinners(cpus[:2])
        ),
        "after a 0.5 ms sleep, holding cpu_dma_latency at 0 µs": step_after_sleep(
            step, pause, latency_held()
        ),
        "after reading 8 MB": step_after(step, evicting.sum),
    }
    print("\nthe controller's step after what comes before it, median µs of 2000")
    print("| before each step | µs | / back to back |")
    print("|---|---:|---:|")
    for name, us in rows.items():
        shown = (
            "— (not writable here) | —" if us is None else f"{us:.1f} | {us / back_to_back:.2f}×"
        )
        print(f"| {name} | {shown} |")


if __name__ == "__main__":
    main()
