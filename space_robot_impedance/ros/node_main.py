"""The Jazzy ``main()`` idiom shared by the package's node executables."""

from __future__ import annotations

import re
import signal
import sys
import time
from collections.abc import Callable, Sequence
from typing import Protocol

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ..params.schema import ParameterError, check_parameter_files, parameter_files_in
from .cpu_latency import hold_cpu_latency
from .executables import STOP_REQUESTS


class ThrottledWarnings:
    """Warnings at most once per ``period`` for each *kind* of message (its text with the
    numbers taken out), so that one frequent problem never hides another."""

    def __init__(self, logger, period: float = 1.0) -> None:
        self.logger, self.period = logger, period
        self._last: dict[str, float] = {}

    def __call__(self, text: str | None) -> None:
        if not text:
            return
        kind = re.sub(r"[-+]?\d[\d.e+-]*", "#", text)
        now = time.monotonic()
        if now - self._last.get(kind, -float("inf")) >= self.period:
            self._last[kind] = now
            self.logger.warning(text)


def usage(node_class) -> str:
    """``--help``: what the node is, how to start it, and its parameter table."""
    doc = sys.modules[node_class.__module__].__doc__ or ""
    ros_args = "[--ros-args [--params-file FILE] [-p NAME:=VALUE] ...]"
    executable = getattr(node_class, "EXECUTABLE", node_class.NODE_NAME)
    lines = [
        f"usage: ros2 run space_robot_impedance {executable} {ros_args}",
        f"   or: .venv/bin/{executable} {ros_args}   (the pip venv of make setup)",
        "",
        doc.strip(),
        "",
        "parameters (name = default: description):",
    ]
    lines += [
        f"  {spec.name} = {spec.default!r}: {spec.description}" for spec in node_class.PARAMETERS
    ]
    return "\n".join(lines)


#: How long one wait of the executor may last [s]: the longest a stop request waits.
SPIN_TIMEOUT = 0.1


def _never() -> bool:
    return False


def spin(nodes: Node | Sequence[Node], stop: Callable[[], bool] = _never) -> None:
    """Run the callbacks of ``nodes`` (one node, or several composed in one process) until
    the context shuts down (SIGINT, SIGTERM) or ``stop()``.

    rclpy's C++ ``EventsExecutor`` dispatches a message for about a sixth of what the
    ``SingleThreadedExecutor`` costs (which rebuilds its wait set in Python on every
    wake-up). In rclpy 7.1 it runs callbacks only when driven by ``spin_once`` *with* a
    timeout: its ``spin()`` runs none, and ``spin_once()`` without one never returns
    (``test_node_main.py`` pins both).
    """
    nodes = [nodes] if isinstance(nodes, Node) else list(nodes)
    executor = EventsExecutor(context=nodes[0].context)
    for node in nodes:
        executor.add_node(node)
    try:
        while nodes[0].context.ok() and not stop():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
    except ExternalShutdownException:
        pass  # the context shut down while waiting: that is the end, not an error
    finally:
        executor.shutdown()


#: A draining node's stop: after the stop request it goes on taking messages for at least its
#: ``drain_time`` — longer than the heartbeat period of its publishers' reliable writers,
#: after which a writer resends what a reader lost in transport (a full socket buffer on a
#: loaded machine) — and then until nothing has come for DRAIN_QUIET seconds (it is not
#: catching up), DRAIN_EXTRA seconds more at the most.
DRAIN_QUIET, DRAIN_EXTRA = 0.5, 4.5


class Draining(Protocol):
    """A node that drains on SIGINT/SIGTERM (:func:`run_node`)."""

    drain_time: float

    def received(self) -> int:
        """How many messages the node has taken so far."""


def _stop_requests() -> list[float]:
    """Python's handlers for SIGINT and SIGTERM instead of rclpy's (which shut the context
    down at once): the returned list gets the time of each request (one that came while the
    handlers changed among them)."""
    requests: list[float] = []

    def request(signum, frame) -> None:
        requests.append(time.monotonic())

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, request)
    requests.extend(STOP_REQUESTS)
    return requests


def _drained_stop(draining: Callable[[], Draining], requests: list[float]) -> Callable[[], bool]:
    """The ``stop`` of :func:`spin` for a node ``draining()`` that takes what is still
    coming to it: the first of ``requests`` starts the drain (see DRAIN_QUIET), a second
    stops it at once."""
    count, since = -1, 0.0  # what received() said last, and since when

    def stop() -> bool:
        nonlocal count, since
        if not requests:
            return False
        node = draining()
        now, taken = time.monotonic(), node.received()
        if taken != count:
            count, since = taken, now
        waited = now - requests[0]
        quiet = now - since >= DRAIN_QUIET
        return (
            len(requests) > 1
            or (waited >= node.drain_time and quiet)
            or waited >= node.drain_time + DRAIN_EXTRA
        )

    return stop


def _done(nodes: Sequence[Node]) -> bool:
    return any(getattr(node, "done", False) for node in nodes)


def run_node(node_class, args: list[str] | None = None, drains: bool = False) -> int:
    """Init, spin, clean shutdown on SIGINT/SIGTERM (no traceback).

    ``node_class`` names its node (``NODE_NAME``) and parameter table (``PARAMETERS``).
    ``-h``/``--help`` before ``--ros-args`` prints the usage. Every ``--params-file`` is
    checked on its own first (exists, YAML, types). A configuration error (a bad
    parameter, an unloadable URDF) is printed with the node, the parameter and the value it
    concerns, and the process exits with status 2.

    A node with a ``cpu_dma_latency`` parameter holds that CPU wake-up latency while it spins
    (:mod:`.cpu_latency`). A node that sets ``done`` ends the process cleanly, with its
    ``exit_code`` (0 unless it says otherwise).

    ``drains``: the node is :class:`Draining`; on SIGINT/SIGTERM it goes on taking what its
    publishers still hold for it until its count of messages stands still
    (:func:`_drained_stop`) — a recorder behind its publishers closes its bag with
    everything they sent, not with what it had reached.
    """
    argv = list(sys.argv[1:] if args is None else args)
    own = argv[: argv.index("--ros-args")] if "--ros-args" in argv else argv
    if "-h" in own or "--help" in own:
        print(usage(node_class))
        return 0
    return run_nodes([node_class], argv, node_class if drains else None)


def run_nodes(
    node_classes: Sequence[type],
    argv: list[str],
    drains: type | None = None,
    node_kwargs: dict[type, dict] | None = None,
    on_stop: Callable[[list[Node]], None] | None = None,
) -> int:
    """:func:`run_node` for one node or several composed in one process, on one executor,
    made in the order given (a recorder first: subscribed before anything is published).
    ``node_kwargs`` go to a class's constructor. The first ``done`` node, or a signal, ends
    the process; with a ``drains`` node among others, the others' end (or a signal) starts
    its drain instead: ``on_stop(nodes)`` is called once then (a composition stops its
    stepping there) and every node spins on until the drain is over, so that what is
    queued for any of them is still taken. The exit status is the first non-zero
    ``exit_code``."""
    node_kwargs = node_kwargs or {}
    for node_class in node_classes:
        try:
            check_parameter_files(
                parameter_files_in(argv), node_class.NODE_NAME, node_class.PARAMETERS
            )
        except ParameterError as error:
            print(f"[{node_class.NODE_NAME}] configuration error: {error}", file=sys.stderr)
            return 2
    if STOP_REQUESTS:  # SIGINT or SIGTERM while the executable was starting: it is not started
        return 0
    nodes: list[Node] = []
    try:
        if drains is None:
            # rclpy's handlers shut the context down (and call the executable's, if installed)
            rclpy.init(args=[sys.argv[0], *argv])
            requests = STOP_REQUESTS
        else:  # installed before the nodes are made: a stop request during start-up is kept
            rclpy.init(args=[sys.argv[0], *argv], signal_handler_options=SignalHandlerOptions.NO)
            requests = _stop_requests()
    except RCLError as error:  # rcl refused the command line (e.g. `-p name:=` with no value)
        name = node_classes[0].NODE_NAME
        print(f"[{name}] the ROS arguments are refused: {error}", file=sys.stderr)
        return 2
    latency = None
    node_class = node_classes[0]
    try:
        for node_class in node_classes:
            nodes.append(node_class(**node_kwargs.get(node_class, {})))
            if nodes[-1].has_parameter("cpu_dma_latency") and latency is None:
                latency = hold_cpu_latency(  # held for the process's life
                    nodes[-1].get_logger(), nodes[-1].get_parameter("cpu_dma_latency").value
                )
        if drains is None:
            spin(nodes, lambda: bool(requests) or _done(nodes))
        else:
            (drainer,) = (node for node in nodes if isinstance(node, drains))
            others = [node for node in nodes if node is not drainer]
            drained = _drained_stop(lambda: drainer, requests)
            stopping: list[bool] = []

            def stop() -> bool:
                if not requests and _done(others):  # their run is over: that starts the drain
                    requests.append(time.monotonic())
                if requests and on_stop is not None and not stopping:
                    stopping.append(True)
                    on_stop(nodes)
                return drained() or drainer.done

            spin(nodes, stop)
    except ParameterError as error:
        print(f"[{node_class.NODE_NAME}] configuration error: {error}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # SIGINT/SIGTERM shut the context down in the middle of a callback, whose next
        # publish then fails: that is the shutdown, not an error
    finally:
        if latency is not None:
            latency.close()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return next((code for node in nodes if (code := getattr(node, "exit_code", 0))), 0)
