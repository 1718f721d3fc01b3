"""The node executables' entry points (``free_floating_sim``, ``impedance_controller``,
``impedance_controller_managed``, ``bag_recorder``, ``composed``).

A node's module takes a second or more to import (numpy, Pinocchio, numba, rclpy); a SIGINT
in that time would end the process with a ``KeyboardInterrupt`` traceback, a SIGTERM with a
bare status -15. Here both are caught before anything heavy is imported, and the stop is
kept in :data:`STOP_REQUESTS` for :func:`~space_robot_impedance.ros.node_main.run_node`,
which then ends the node cleanly with status 0, whenever the signal came. This module
imports only the standard library.
"""

from __future__ import annotations

import importlib
import signal
import time

#: when a SIGINT or SIGTERM came before the node's own handlers took over (monotonic s)
STOP_REQUESTS: list[float] = []


def _request_stop(signum, frame) -> None:
    STOP_REQUESTS.append(time.monotonic())


def _run(module: str) -> None:
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _request_stop)
    importlib.import_module(module).main()


def free_floating_sim() -> None:
    _run("sim_node.free_floating_sim")


def impedance_controller() -> None:
    _run("space_robot_impedance.ros.impedance_controller")


def impedance_controller_managed() -> None:
    _run("space_robot_impedance.ros.managed_controller")


def bag_recorder() -> None:
    _run("space_robot_impedance.ros.bag_recorder")


def composed() -> None:
    _run("sim_node.composed")
