"""Start-up of each node process, this tree beside a baseline: from exec to idle.

    python bench/bench_startup.py [--repeats 3] [--baseline REV]

Each node starts as ``python -m <module> --ros-args --params-file ...`` with its tree's own
recommended/case1 files, alone in a ROS domain of its own, and is watched through /proc until
its CPU time has all but stood still for half a second (it is then waiting for a peer): the
CPU seconds it took to get there (imports, parameters, the URDF, the plan and its feasibility
check, the warm-up, the message templates, DDS discovery) and the wall seconds until then.
The trees are asked in turn, ``--repeats`` times each (medians); a tree with numba kernels
compiles them first (``compile_kernels``, not counted: ``make setup`` does it once).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from harness import REPO, add_baseline_argument, baseline_tree, commit_of, write_result
from probes.soak import process_sample

NODES = {
    "simulator": "sim_node.free_floating_sim",
    "controller": "space_robot_impedance.ros.impedance_controller",
    "recorder": "space_robot_impedance.ros.bag_recorder",
}
# started: less than IDLE_CPU seconds of CPU in the last IDLE_WINDOW seconds (an idle node
# still polls: ~0.04 s of CPU a second here)
IDLE_WINDOW, IDLE_CPU = 0.5, 0.05


def _files(tree: Path) -> list[str]:
    """The tree's own recommended/case1 parameter files, as --params-file arguments."""
    listed = subprocess.run(
        [
            sys.executable,
            "-c",
            "from space_robot_impedance.params.scenarios import scenario_files; "
            "print('\\n'.join(scenario_files('recommended', 'case1')))",
        ],
        env={**os.environ, "PYTHONPATH": str(tree)},
        cwd=tree,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    return [arg for path in listed for arg in ("--params-file", path)]


def _compile_kernels(tree: Path) -> None:
    if (tree / "space_robot_impedance" / "tools" / "compile_kernels.py").exists():
        subprocess.run(
            [sys.executable, "-m", "space_robot_impedance.tools.compile_kernels"],
            env={**os.environ, "PYTHONPATH": str(tree)},
            cwd=tree,
            check=True,
            stdout=subprocess.DEVNULL,
        )


def start_up(tree: Path, module: str, args: list[str], domain: int) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of one start of ``module`` from ``tree`` until idle."""
    env = {
        **os.environ,
        "PYTHONPATH": str(tree),
        "ROS_DOMAIN_ID": str(domain),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    }
    started = time.monotonic()
    process = subprocess.Popen(
        [sys.executable, "-m", module, "--ros-args", *args],
        cwd=tree,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        history = [(started, 0.0)]  # (time, CPU seconds), every 20 ms
        while True:
            time.sleep(0.02)
            if process.poll() is not None:
                raise RuntimeError(f"{module} from {tree} exited with {process.returncode}")
            now = time.monotonic()
            history.append((now, process_sample(process.pid)[1]))
            window = [cpu for t, cpu in history if t >= now - IDLE_WINDOW]
            if now - started > IDLE_WINDOW and window[-1] - window[0] < IDLE_CPU:
                return window[0], now - IDLE_WINDOW - started
    finally:
        process.terminate()
        process.wait(30)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    add_baseline_argument(parser)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        trees = {"baseline": baseline_tree(args.baseline, Path(folder)), "new": REPO}
        files = {name: _files(tree) for name, tree in trees.items()}
        for tree in trees.values():
            _compile_kernels(tree)
        samples = {node: {name: [] for name in trees} for node in NODES}
        domain = 150 + os.getpid() % 40
        for _ in range(args.repeats):
            for node, module in NODES.items():
                for name, tree in trees.items():
                    extra = ["-p", f"output:={folder}/bag-{name}-{time.time_ns()}"]
                    node_args = extra if node == "recorder" else files[name]
                    samples[node][name].append(start_up(tree, module, node_args, domain))
    print(f"node start-up, exec to idle, median of {args.repeats} (recommended/case1 files)")
    print("| node | baseline CPU [s] | new CPU [s] | baseline wall [s] | new wall [s] |")
    print("|---|---:|---:|---:|---:|")
    found = []
    for node, by_tree in samples.items():
        old, new = (np.median(np.array(by_tree[name]), axis=0) for name in ("baseline", "new"))
        print(f"| {node} | {old[0]:.2f} | {new[0]:.2f} | {old[1]:.2f} | {new[1]:.2f} |")
        found.append(
            {
                "node": node,
                "baseline CPU [s]": float(old[0]),
                "new CPU [s]": float(new[0]),
                "baseline wall [s]": float(old[1]),
                "new wall [s]": float(new[1]),
            }
        )
    write_result(
        "startup",
        "Node start-up",
        "Each node process from exec to idle (waiting for a peer), with the recommended/case1 "
        f"files, median of {args.repeats}; `baseline` is `{commit_of(args.baseline)}`.",
        f"python bench/bench_startup.py --repeats {args.repeats} --baseline {args.baseline}",
        list(found[0]),
        found,
    )


if __name__ == "__main__":
    main()
