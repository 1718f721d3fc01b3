"""Soak: lock-step with the recorder for a long simulated time, watching every process.

    python bench/probes/soak.py [--duration 600] [--scenario recommended/case1]
                                [--strays] [--flood 60]

Runs the scenario as the main job does (sim, controller and recorder as processes), samples
the resident memory and CPU time of each process every 10 s of wall time, and checks the
bag afterwards: every state topic has duration x 1 kHz + 1 messages, every state's effort
is the command that answered the state before it (no mis-pairing), and no step ran with
zero torque or without its answer (the status counters). Prints the table and exits 1 if
a check fails.

``--strays``: a stray node floods, one after the other for ``--flood`` s of wall time each
at 200 Hz, ``/joint_states`` with NaN positions, ``/base/odom`` with a quaternion of norm 2
and ``/ft_sensor/wrench`` with 1e300 N, all at the stamp the simulator last published, then
``/effort_controller/commands`` with untagged zeros. Then also checked: the controller's
``dropped_inputs`` equals what the stray sent on the inputs and the simulator's
``foreign_commands`` what it sent on the commands (the bag holds the strays too: its checks
count the simulator's messages, one per stamp).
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
FLOOD_RATE = 200.0  # Hz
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


class Strays:
    """The stray node's floods, in a thread of their own; what each sent."""

    KINDS = ("joints", "base", "wrench", "commands")

    def __init__(self, flood: float) -> None:
        import rclpy
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from space_robot_impedance.ros.qos import STATE_QOS

        self.flood, self.sent = flood, dict.fromkeys(self.KINDS, 0)
        self.node = rclpy.create_node("soak_stray")
        self.latest: dict = {}
        self.controller: dict[str, str] = {}
        types = {
            "joints": (JointState, "/joint_states"),
            "base": (Odometry, "/base/odom"),
            "wrench": (WrenchStamped, "/ft_sensor/wrench"),
            "commands": (Float64MultiArray, "/effort_controller/commands"),
        }
        self.publishers = {
            kind: self.node.create_publisher(kind_type, topic, STATE_QOS)
            for kind, (kind_type, topic) in types.items()
        }
        for kind in ("joints", "base", "wrench"):
            kind_type, topic = types[kind]
            self.node.create_subscription(
                kind_type, topic, lambda m, k=kind: self._keep(k, m), STATE_QOS
            )
        from diagnostic_msgs.msg import DiagnosticArray

        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._diagnostics, 10)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _keep(self, kind: str, msg) -> None:
        bad = {
            "joints": lambda m: not np.isfinite(m.position).all(),
            "base": lambda m: abs(m.pose.pose.orientation.w) > 1.5,
            "wrench": lambda m: abs(m.wrench.force.x) > 1e299,
        }[kind]
        if not bad(msg):  # the simulator's, not one of ours
            self.latest[kind] = msg

    def _diagnostics(self, array) -> None:
        for status in array.status:
            if status.hardware_id == "impedance_controller":
                self.controller = {kv.key: kv.value for kv in status.values}

    def _stray(self, kind: str):
        from space_robot_impedance.ros import conversions as conv

        if kind == "commands":
            return conv.command_message(np.zeros(7))
        msg = self.latest.get(kind)
        if msg is None:
            return None
        if kind == "joints":
            msg.position = [float("nan")] * len(msg.position)
        elif kind == "base":
            msg.pose.pose.orientation.w = 2.0
        else:
            msg.wrench.force.x = 1e300
        return msg

    def _run(self) -> None:
        schedule = [(kind, (i + 1) * self.flood) for i, kind in enumerate(self.KINDS)]
        start = time.monotonic()
        next_send = start
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.0)
            now = time.monotonic() - start
            active = [k for k, begin in schedule if begin <= now < begin + self.flood]
            if active and time.monotonic() >= next_send:
                next_send = time.monotonic() + 1.0 / FLOOD_RATE
                msg = self._stray(active[0])
                if msg is not None:
                    self.publishers[active[0]].publish(msg)
                    self.sent[active[0]] += 1
            time.sleep(0.0005 if active else 0.01)

    def close(self) -> None:
        deadline = time.monotonic() + 3.0  # the controller's last report
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.1)
        self.stop.set()
        self.thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="simulated seconds")
    parser.add_argument("--scenario", default="recommended/case1")
    parser.add_argument("--strays", action="store_true", help="flood each input and commands")
    parser.add_argument("--flood", type=float, default=60.0, help="wall seconds of each flood")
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
    strays = Strays(args.flood) if args.strays else None
    with tempfile.TemporaryDirectory() as out:
        try:
            if strays is not None:
                strays.thread.start()
            result, run = run_one(args.scenario, out, args.duration, None, True, node, judge=False)
        finally:
            done.set()
            if strays is not None:
                strays.close()
            node.destroy_node()
            rclpy.try_shutdown()
        run = read_run(os.path.join(result["folder"], "bag"))
    # the simulator's messages only: one per stamp, finite, within the run (a stray's are not)
    _simulators_only(run)
    # every state is answered, the last too (the strays' commands are in the bag as well)
    steps = run.counts["/effort_controller/commands"] - (strays.sent["commands"] if strays else 0)
    every_10_ms = (steps - 1) // 10 + 1
    n = run.data["joints"].shape[1] // 3
    tagged = np.isfinite(run.time["command"])  # a stray's untagged ones have no stamp
    commands = dict(
        zip(
            np.round(run.time["command"][tagged] * 1e9).astype(np.int64),
            run.data["command"][tagged],
            strict=True,
        )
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
    counts.update(run.simulators)
    print(
        f"soak: {args.scenario}, {args.duration:g} s simulated in {result['wall_time']:.0f} s "
        f"wall (real-time factor {result['real_time_factor']:.2f}), recorder on, "
        f"sampled every {SAMPLE_PERIOD:g} s"
    )
    # RSS at the start, then at each quarter of the wall time: a leak grows in every quarter,
    # a queue that fills to its depth (DDS histories) only in the first
    print("| process | RSS first / 1/4 / 1/2 / 3/4 / last [MiB] | CPU s per simulated s |")
    print("|---|---:|---:|")
    for name, rows in sorted(samples.items()):
        rss = [r[1] for r in rows]
        quarters = [rss[min(len(rss) - 1, len(rss) * k // 4)] for k in (1, 2, 3)]
        cpu = (rows[-1][2] - rows[0][2]) / max(
            args.duration * (rows[-1][0] - rows[0][0]) / result["wall_time"], 1e-9
        )
        shown = " / ".join(f"{value:.0f}" for value in (rss[0], *quarters, rss[-1]))
        print(f"| {name} | {shown} | {cpu:.2f} |")
    checks = {
        f"state messages = {steps} on every per-step topic, {every_10_ms} on /target/odom "
        "(every 10 ms), on /clock as many and the states published again": all(
            c == (every_10_ms if topic == "/target/odom" else steps)
            for topic, c in counts.items()
            if topic != "/clock"
        )
        and every_10_ms <= counts["/clock"] <= every_10_ms + result["repeated_states"],
        "no mis-paired step": mispaired == 0,
        "no zero-torque step": result["timeouts"] == 0,
        "no rejected command": result["rejected_commands"] == 0,
    }
    if strays is not None:
        dropped = int(strays.controller.get("dropped_inputs", -1))
        inputs = sum(strays.sent[k] for k in ("joints", "base", "wrench"))
        print(
            f"\nstrays sent {strays.sent}; the controller dropped {dropped} inputs, the "
            f"simulator counted {result['foreign_commands']} foreign commands"
        )
        checks[f"the controller dropped exactly the {inputs} stray inputs"] = dropped == inputs
        checks[f"the simulator counted exactly the {strays.sent['commands']} stray commands"] = (
            result["foreign_commands"] == strays.sent["commands"]
        )
    print(
        f"\nmessages: {counts}; mis-paired steps: {mispaired}; timeouts "
        f"{result['timeouts']}, late answers {result.get('late_answers', 0)}, states published "
        f"again {result['repeated_states']}"
    )
    for text, ok in checks.items():
        print(f"{'PASS' if ok else 'FAIL'}  {text}")
    return 0 if all(checks.values()) else 1


def _simulators_only(run) -> None:
    """Keep in ``run`` only the rows a simulator could have published: finite, one per
    stamp, not beyond the last command's stamp; ``run.simulators`` their counts per topic."""
    run.simulators = {}
    end = np.nanmax(run.time["command"]) + 1e-3
    for kind, topic in (
        ("joints", "/joint_states"),
        ("wrench", "/ft_sensor/wrench"),
        ("base", "/base/odom"),
        ("target", "/target/odom"),
    ):
        time_, data = run.time[kind], run.data[kind]
        keep = np.isfinite(data).all(axis=1) & (time_ <= end) & (np.abs(data) < 1e299).all(axis=1)
        if kind == "base":
            keep &= np.abs(np.linalg.norm(data[:, 3:7], axis=1) - 1.0) < 1e-3
        _, first = np.unique(np.round(time_[keep] * 1e9), return_index=True)
        run.time[kind], run.data[kind] = time_[keep][first], data[keep][first]
        run.simulators[topic] = len(first)


if __name__ == "__main__":
    sys.exit(main())
