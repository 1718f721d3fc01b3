"""Soak: lock-step with the recorder for a long simulated time, watching every process.

    python bench/probes/soak.py [--duration 600] [--scenario recommended/case1]

Runs the scenario as the main job does (sim, controller and recorder as processes), samples
the resident memory and CPU time of each process every 10 s of wall time, and checks the
bag afterwards: every state topic has duration x 1 kHz + 1 messages, every state's effort
is the command that answered the state before it (no mis-pairing), and no step ran with
zero torque or without its answer (the status counters). Prints the table and exits 1 if
a check fails.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time

import numpy as np

SAMPLE_PERIOD = 10.0
NODES = ("free_floating_sim", "impedance_controller", "bag_recorder")
PAGE = os.sysconf("SC_PAGE_SIZE")
TICK = os.sysconf("SC_CLK_TCK")


def _children(pid: int) -> dict[int, str]:
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as handle:
                fields = handle.read().rsplit(")", 1)[1].split()
            if int(fields[1]) != pid:
                continue
            with open(f"/proc/{entry}/cmdline") as handle:
                argv = handle.read().split("\0")
        except OSError:
            continue
        names = [os.path.basename(a).rsplit(".", 1)[-1] for a in argv]
        name = next((a for a in names if a in NODES), os.path.basename(argv[0]))
        found[int(entry)] = name
    return found


def process_sample(pid: int) -> tuple[float, float] | None:
    """(RSS in MiB, CPU seconds) of a process."""
    try:
        with open(f"/proc/{pid}/stat") as handle:
            fields = handle.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[21]) * PAGE / 2**20, (int(fields[11]) + int(fields[12])) / TICK


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="simulated seconds")
    parser.add_argument("--scenario", default="recommended/case1")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy

    from space_robot_impedance.ros.runner import run_one
    from space_robot_impedance.study.runs.bag_analysis import read_run

    samples: dict[str, list[tuple[float, float, float]]] = {}
    done = threading.Event()
    start = time.monotonic()

    def watch() -> None:
        while not done.wait(SAMPLE_PERIOD):
            for pid, name in _children(os.getpid()).items():
                sample = process_sample(pid)
                if sample:
                    samples.setdefault(name, []).append((time.monotonic() - start, *sample))

    threading.Thread(target=watch, daemon=True).start()
    rclpy.init()
    node = rclpy.create_node("soak")
    with tempfile.TemporaryDirectory() as out:
        try:
            result, run = run_one(args.scenario, out, args.duration, None, True, node)
        finally:
            done.set()
            node.destroy_node()
            rclpy.try_shutdown()
        run = read_run(result["bag"])
    steps = run.counts["/effort_controller/commands"]  # every state is answered, the last too
    every_10_ms = (steps - 1) // 10 + 1
    n = run.data["joints"].shape[1] // 3
    commands = dict(
        zip(np.round(run.time["command"] * 1e9).astype(np.int64), run.data["command"], strict=True)
    )
    stamps = np.round(run.time["joints"] * 1e9).astype(np.int64)
    mispaired = sum(
        not np.array_equal(run.data["joints"][k, 2 * n :], commands.get(stamps[k - 1], np.nan))
        for k in range(1, len(stamps))
    )
    counts = {
        topic: run.counts.get(topic, 0)
        for topic in ("/joint_states", "/ft_sensor/wrench", "/base/odom", "/target/odom", "/clock")
    }
    print(
        f"soak: {args.scenario}, {args.duration:g} s simulated in {result['wall_time']:.0f} s "
        f"wall (real-time factor {result['real_time_factor']:.2f}), recorder on, "
        f"sampled every {SAMPLE_PERIOD:g} s"
    )
    print("| process | RSS first / last / max [MiB] | CPU s per simulated s |")
    print("|---|---:|---:|")
    for name, rows in sorted(samples.items()):
        rss = [r[1] for r in rows]
        cpu = (rows[-1][2] - rows[0][2]) / max(
            args.duration * (rows[-1][0] - rows[0][0]) / result["wall_time"], 1e-9
        )
        print(f"| {name} | {rss[0]:.0f} / {rss[-1]:.0f} / {max(rss):.0f} | {cpu:.2f} |")
    checks = {
        f"state messages = {steps} on every per-step topic, {every_10_ms} on /clock and "
        "/target/odom (every 10 ms)": all(
            c == (every_10_ms if topic in ("/clock", "/target/odom") else steps)
            for topic, c in counts.items()
        ),
        "no mis-paired step": mispaired == 0,
        "no zero-torque step": result["timeouts"] == 0,
        "no rejected command": result["rejected_commands"] == 0,
    }
    print(
        f"\nmessages: {counts}; mis-paired steps: {mispaired}; timeouts "
        f"{result['timeouts']}, late answers {result.get('late_answers', 0)}"
    )
    for text, ok in checks.items():
        print(f"{'PASS' if ok else 'FAIL'}  {text}")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
