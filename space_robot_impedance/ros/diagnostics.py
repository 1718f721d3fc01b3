"""``/diagnostics`` (diagnostic_msgs/DiagnosticArray) for the package's nodes, the topic
``diagnostic_aggregator``, ``rqt_robot_monitor`` and Foxglove's diagnostics panel read.

Every ``period`` (wall clock, 1 s) a node publishes one DiagnosticStatus: its counters and
state as key/values; level ERROR when the node reports an error (a diverged plant), WARN
when it reports a warning or a counter it names grew since the last report (a timeout, a
rejected or saturated command, a damped step, a joint on its stop, a stale input), else OK.
The message says which, with the count since the last report.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from .. import topics

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


@dataclass
class Health:
    """What a node says about itself at one report.

    Attributes:
        counters: cumulative counts (key/values; those in ``warn_on`` warn when they grow).
        values: more key/values (state, mode, the last stamp).
        error: set when the node is in error (ERROR).
        warnings: conditions that hold now (WARN).
    """

    counters: dict[str, int]
    values: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    warnings: list[str] = field(default_factory=list)


def assess(
    health: Health, previous: dict[str, int], warn_on: tuple[str, ...], period: float
) -> tuple[bytes, str]:
    """(level, message) of a report, given the counters of the previous one."""
    grown = [
        f"{health.counters[name] - previous.get(name, 0)} {name.replace('_', ' ')}"
        for name in warn_on
        if health.counters.get(name, 0) > previous.get(name, 0)
    ]
    if health.error:
        return ERROR, "; ".join([health.error, *health.warnings, *grown])
    if health.warnings or grown:
        since = [f"{', '.join(grown)} in the last {period:g} s"] if grown else []
        return WARN, "; ".join([*health.warnings, *since])
    return OK, "running"


class Diagnostics:
    """Publishes ``collect()`` of ``node`` on /diagnostics every ``period`` seconds."""

    def __init__(
        self,
        node: Node,
        collect: Callable[[], Health],
        warn_on: tuple[str, ...],
        period: float = 1.0,
    ) -> None:
        self.node, self.collect, self.warn_on, self.period = node, collect, warn_on, period
        self._previous: dict[str, int] = {}
        self._publisher = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, 10)
        node.create_timer(period, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def status(self) -> DiagnosticStatus:
        health = self.collect()
        level, message = assess(health, self._previous, self.warn_on, self.period)
        self._previous = dict(health.counters)
        values = {**health.counters, **health.values}
        return DiagnosticStatus(
            level=level,
            name=f"{self.node.get_fully_qualified_name().lstrip('/')}",
            message=message,
            hardware_id=self.node.get_name(),
            values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()],
        )

    def publish(self) -> None:
        array = DiagnosticArray(status=[self.status()])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self._publisher.publish(array)


def _text(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)
