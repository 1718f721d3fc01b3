"""``composed``: the simulator, the controller and, with ``--record BAG``, the recorder as
nodes of one process on one executor (ROS 2's manual composition). It lives beside the
simulator: the package never imports it back.

    composed [--record BAG] --ros-args --params-file common.yaml --params-file ... [-p ...]

The same nodes, names, topics, parameters and parameter files as the separate executables
(``free_floating_sim``, ``impedance_controller``, ``bag_recorder``): a third node on the
graph sees what it sees with them, and a lock-step run records the same messages. What
changes is the way between the two nodes: a lock-step period wakes no other process (the
state and the command are delivered within the process by Fast DDS, and the one executor
runs the controller's callback right after the simulator's publication), which is the
latency separate processes pay twice per period.

Every ``--params-file`` and ``-p`` applies to the simulator and the controller as with the
separate executables (a key of the other node's table is warned about and ignored). The
recorder takes only its own section of the files (``bag_recorder:``) and ``output`` from
``--record``; its ``drain_time`` is 0 and it needs no UDP transport (nothing meant for it
is in transport: its publishers are in this process). The run ends when
the simulator is done (``exit_at_end``) or on SIGINT/SIGTERM; the recorder then takes what
is queued for it and closes the bag. The exit status is the first non-zero one of the
nodes (2 for a configuration error, as each executable).
"""

from __future__ import annotations

import argparse
import sys

from rclpy.parameter import Parameter

from sim_node.free_floating_sim import FreeFloatingSimNode
from space_robot_impedance import topics
from space_robot_impedance.params.schema import load_parameter_files, parameter_files_in
from space_robot_impedance.ros.bag_recorder import BagRecorderNode
from space_robot_impedance.ros.impedance_controller import ImpedanceControllerNode
from space_robot_impedance.ros.node_main import run_nodes


def recorder_overrides(argv: list[str], output: str) -> list[Parameter]:
    """The recorder's parameters: its own section of the files, ``output``, no drain time
    (its node takes no global arguments: the shared section is the other nodes')."""
    # the files were checked first (run_nodes): the section has the recorder's keys only
    values = load_parameter_files(parameter_files_in(argv), topics.RECORDER_NODE, shared=False)
    values.update(output=output, drain_time=0.0)
    return [Parameter(name, value=value) for name, value in values.items()]


def main(args: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if args is None else args)
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    parser = argparse.ArgumentParser(
        prog="composed",
        usage="composed [--record BAG] --ros-args [--params-file FILE] [-p NAME:=VALUE] ...",
        description="The simulator, the controller and (with --record) the recorder as "
        "nodes of one process, with the parameters of the separate executables (their "
        "tables: free_floating_sim --help, impedance_controller --help).",
    )
    parser.add_argument("--record", metavar="BAG", help="record to this rosbag2 directory")
    options = parser.parse_args(argv[:split])
    ros_args = argv[split:]
    classes: list[type] = [FreeFloatingSimNode, ImpedanceControllerNode]
    kwargs: dict[type, dict] = {}
    if options.record:
        classes.insert(0, BagRecorderNode)
        kwargs[BagRecorderNode] = {
            "beside_its_publishers": True,
            "use_global_arguments": False,
            "parameter_overrides": recorder_overrides(ros_args, options.record),
        }
    drains = BagRecorderNode if options.record else None
    sys.exit(run_nodes(classes, ros_args, drains, kwargs, _hold))


def _hold(nodes: list) -> None:
    """The run is being stopped: the simulator steps no more, and the controller's answer to
    its last state, and what is queued for the recorder, are still taken."""
    for node in nodes:
        if isinstance(node, FreeFloatingSimNode):
            node.hold()


if __name__ == "__main__":
    main()
