"""Where a lock-step step goes: the chain from the simulator to the controller and back,
timed inside a run.

    python bench/probes/timeline.py [--seconds 8] [--warm]

One lock-step run of recommended/case1 with the recorder (``run_scenarios``' machinery),
the simulator and the controller started through this file (``--node NAME``), which times
with the monotonic clock the processes share: every publish, every subscription callback,
the plant's step and wrench, and the control step. Printed: each segment of the chain,
median and mean over the steps of the run's middle (30–90 %), in the order a step runs
them; the segments add up to the step's period, less where they overlap.

``--warm``: each timed core call (the plant's step and wrench, the control step) is made a
second time right after the first and timed on its own: the same work with its caches warm,
beside the run's cold call. That run's physics is not the scenario's (the plant steps twice
a period, the controller's filters see each state twice): it is for timing only.
"""

from __future__ import annotations

import argparse
import atexit
import collections
import importlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TIMED_CORE = (
    ("space_robot_impedance.core.plant", "FreeFloatingPlant", "step"),
    ("space_robot_impedance.core.plant", "FreeFloatingPlant", "internal_wrench"),
    ("space_robot_impedance.core.control", "ImpedanceController", "step"),
)
WARM = "#warm"


def traced_node(name: str, args: list[str], out: str, warm: bool) -> None:
    """Run the node ``name`` with its publishes, callbacks and core calls timed; the spans
    (label -> [[start, end] ns]) are written to ``out`` (JSON) when it exits."""
    import rclpy.node
    import rclpy.publisher

    from space_robot_impedance.ros.runner import EXECUTABLES

    spans: dict[str, list] = collections.defaultdict(list)
    now = time.perf_counter_ns  # CLOCK_MONOTONIC: one clock for every process
    publish = rclpy.publisher.Publisher.publish

    def timed_publish(self, msg) -> None:
        start = now()
        publish(self, msg)
        spans["publish " + self.topic_name.lstrip("/")].append((start, now()))

    create_subscription = rclpy.node.Node.create_subscription

    def timed_subscription(self, msg_type, topic, callback, *rest, **options):
        label = "callback " + topic.lstrip("/")

        def timed(msg) -> None:
            start = now()
            callback(msg)
            spans[label].append((start, now()))

        return create_subscription(self, msg_type, topic, timed, *rest, **options)

    rclpy.publisher.Publisher.publish = timed_publish
    rclpy.node.Node.create_subscription = timed_subscription
    for module, cls_name, method in TIMED_CORE:
        cls = getattr(importlib.import_module(module), cls_name)
        original, label = getattr(cls, method), f"{cls_name}.{method}"

        def timed_call(*a, _original=original, _label=label, **k):
            start = now()
            result = _original(*a, **k)
            end = now()
            spans[_label].append((start, end))
            if warm:
                _original(*a, **k)
                spans[_label + WARM].append((end, now()))
            return result

        setattr(cls, method, timed_call)

    def dump() -> None:
        with open(out, "w") as handle:
            json.dump(spans, handle)

    atexit.register(dump)
    sys.argv = [name, *args]
    importlib.import_module(EXECUTABLES[name]).main()


def _spans(path: str) -> dict[str, np.ndarray]:
    with open(path) as handle:
        return {
            label: np.array(sorted(s), dtype=np.int64) for label, s in json.load(handle).items()
        }


def _next_start(after: np.ndarray, spans: np.ndarray) -> np.ndarray:
    """For each time in ``after``, how long until the next span of ``spans`` starts [µs]."""
    index = np.searchsorted(spans[:, 0], after)
    found = index < len(spans)
    return (spans[index[found], 0] - after[found]) * 1e-3


def timeline(sim: dict[str, np.ndarray], controller: dict[str, np.ndarray]) -> list[tuple]:
    """(segment, median µs, mean µs) of one step, in the order the step runs them."""
    from space_robot_impedance import topics

    def name(topic) -> str:
        return topic.name.lstrip("/")

    commands = sim["callback " + name(topics.COMMANDS)]
    lo, hi = int(len(commands) * 0.3), int(len(commands) * 0.9)
    t0, t1 = commands[lo, 0], commands[hi, 0]

    def window(spans: np.ndarray) -> np.ndarray:
        return spans[(spans[:, 0] >= t0) & (spans[:, 0] < t1)]

    everything = {**sim, **controller}
    inputs = [name(t) for t in (topics.JOINT_STATES, topics.WRIST_WRENCH, topics.BASE_ODOM)]
    step = window(controller["ImpedanceController.step"])
    # the input callback that completed the state: the latest to start before the step
    last_callback = np.max(
        [
            controller["callback " + topic][
                np.searchsorted(controller["callback " + topic][:, 0], step[:, 0]) - 1, 0
            ]
            for topic in inputs
        ],
        axis=0,
    )
    command_out = window(controller["publish " + name(topics.COMMANDS)])
    rows = [
        (
            "simulator: command callback starts -> joint state publish starts",
            _next_start(window(commands)[:, 0], sim["publish " + inputs[0]]),
        ),
        ("  of which the plant's step", None, "FreeFloatingPlant.step"),
        ("  of which the plant's wrench", None, "FreeFloatingPlant.internal_wrench"),
        *[(f"simulator: publish {topic}", None, "publish " + topic) for topic in inputs],
        (
            "hop: joint state published -> controller's callback starts",
            _next_start(
                window(sim["publish " + inputs[0]])[:, 1], controller["callback " + inputs[0]]
            ),
        ),
        *[(f"controller: callback {topic}", None, "callback " + topic) for topic in inputs[:2]],
        (
            "controller: the completing input's callback starts -> control step starts",
            (step[:, 0] - last_callback) * 1e-3,
        ),
        ("controller: control step", None, "ImpedanceController.step"),
        (
            "controller: control step ends -> command publish starts",
            _next_start(step[:, 1], controller["publish " + name(topics.COMMANDS)]),
        ),
        (f"controller: publish {name(topics.COMMANDS)}", None, "publish " + name(topics.COMMANDS)),
        (
            "hop: command published -> simulator's callback starts",
            _next_start(command_out[:, 1], commands),
        ),
        ("the step's period", np.diff(window(commands)[:, 0]) * 1e-3),
    ]
    table = []
    for row in rows:
        label, values = row[0], row[1]
        if values is None:
            spans = window(everything[row[2]])
            values = (spans[:, 1] - spans[:, 0]) * 1e-3
            warm = everything.get(row[2] + WARM)
            if warm is not None:
                warm = window(warm)
                table.append((label, values, (warm[:, 1] - warm[:, 0]) * 1e-3))
                continue
        table.append((label, values, None))
    return [
        (label, np.median(v), np.mean(v), None if w is None else np.median(w))
        for label, v, w in table
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--warm", action="store_true", help="time each core call twice")
    parser.add_argument("--node", help=argparse.SUPPRESS)  # the traced node (run_one starts it)
    argv = sys.argv[1:]
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    args, rest = parser.parse_args(argv[:cut]), argv[cut:]
    if args.node:
        traced_node(args.node, rest, os.environ["TIMELINE_OUT"] + f".{args.node}.json", args.warm)
        return
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # bench/: the harness
    from lockstep import alternated, nodes_started_as, own_domain

    from space_robot_impedance import topics

    own_domain()
    warm = ["--warm"] if args.warm else []
    traced = {
        node: [sys.executable, str(Path(__file__).resolve()), "--node", node, *warm]
        for node in (topics.SIM_NODE, topics.CONTROLLER_NODE)
    }
    args.rounds = 1
    with tempfile.TemporaryDirectory() as spans:
        os.environ["TIMELINE_OUT"] = os.path.join(spans, "spans")
        ((rtf,),) = alternated(
            args, {"traced": lambda: nodes_started_as(traced)}, lambda key: {}
        ).values()
        sim, controller = (
            _spans(f"{os.environ['TIMELINE_OUT']}.{node}.json")
            for node in (topics.SIM_NODE, topics.CONTROLLER_NODE)
        )
    print(
        f"one lock-step step, recommended/case1 with the recorder, {args.seconds:g} s at RTF "
        f"{rtf:.2f} (the tracing included), µs"
    )
    print("| segment | median | mean |" + (" warm median |" if args.warm else ""))
    print("|---|---:|---:|" + ("---:|" if args.warm else ""))
    for label, median, mean, warm_median in timeline(sim, controller):
        extra = (
            "" if not args.warm else f" {'' if warm_median is None else f'{warm_median:.0f}'} |"
        )
        print(f"| {label} | {median:.0f} | {mean:.0f} |{extra}")


if __name__ == "__main__":
    main()
