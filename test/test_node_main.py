"""The nodes' spin loop (``ros.node_main.spin``) on rclpy's EventsExecutor: it delivers
timers and messages, stops when asked or when the context shuts down, and the pitfall it
works around stays pinned (if rclpy fixes it, the docstring and this test are to change)."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")
from std_msgs.msg import String  # noqa: E402

from space_robot_impedance.ros.cpu_latency import (  # noqa: E402
    CpuLatencyRequest,
    hold_cpu_latency,
)
from space_robot_impedance.ros.node_main import SPIN_TIMEOUT, spin  # noqa: E402


@pytest.fixture
def context():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=140)
    yield context
    rclpy.try_shutdown(context=context)


def _talking_node(context, name: str):
    """A node whose 100 Hz timer publishes to its own subscription; counts both."""
    node = rclpy.create_node(name, context=context)
    counts = {"timer": 0, "message": 0}
    publisher = node.create_publisher(String, f"/{name}_chat", 10)

    def tick() -> None:
        counts["timer"] += 1
        publisher.publish(String(data="x"))

    node.create_subscription(
        String, f"/{name}_chat", lambda _: counts.__setitem__("message", counts["message"] + 1), 10
    )
    node.create_timer(0.01, tick)
    return node, counts


def test_spin_runs_timers_and_subscriptions_and_stops_when_asked(context):
    node, counts = _talking_node(context, "spin_test")
    deadline = time.monotonic() + 1.0
    spin(node, stop=lambda: time.monotonic() > deadline)
    assert time.monotonic() - deadline < 2 * SPIN_TIMEOUT + 0.1
    assert 50 <= counts["timer"] <= 110, counts  # 100 expected; a loaded machine skips some
    assert counts["message"] >= counts["timer"] - 5, counts
    node.destroy_node()


def test_spin_returns_when_the_context_shuts_down(context):
    node, _ = _talking_node(context, "shutdown_test")
    raised: list[BaseException] = []

    def run() -> None:
        try:
            spin(node)
        except BaseException as error:  # noqa: BLE001 - the test reports whatever escaped
            raised.append(error)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    time.sleep(0.3)
    started = time.monotonic()
    rclpy.try_shutdown(context=context)  # what the SIGINT/SIGTERM handler does
    thread.join(timeout=2.0)
    assert not thread.is_alive() and time.monotonic() - started < 2 * SPIN_TIMEOUT + 0.5
    assert raised == []  # the shutdown ends the loop; it does not escape as an exception


PITFALL = """
import rclpy
from rclpy.experimental import EventsExecutor
rclpy.init(domain_id=141)
node = rclpy.create_node("pitfall")
node.create_timer(0.01, lambda: print("callback", flush=True))
print("spinning", flush=True)
executor = EventsExecutor()
executor.add_node(node)
executor.spin()
"""


def test_the_events_executor_pitfall_spin_runs_no_callbacks():
    """rclpy 7.1.6: EventsExecutor.spin() runs no callbacks (and busy-waits holding the
    GIL, so it is tried in a child process): why ``spin`` drives spin_once with a timeout."""
    child = subprocess.Popen(
        [sys.executable, "-c", PITFALL], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL
    )
    try:
        out, _ = child.communicate(timeout=3.0)
    except subprocess.TimeoutExpired:
        child.kill()
        out, _ = child.communicate()
    assert b"spinning" in out, out
    # a working spin() runs the 10 ms timer ~270 times in these 3 s; this one runs it not at
    # all, or once on a starved machine
    assert out.count(b"callback") <= 2, "EventsExecutor.spin() works now: simplify node_main.spin"


class _Logger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, text: str) -> None:
        self.lines.append(("info", text))

    def warning(self, text: str) -> None:
        self.lines.append(("warning", text))


def test_a_cpu_latency_request_writes_the_kernels_binary_form_until_closed(tmp_path):
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    request = CpuLatencyRequest(7, str(device))
    assert device.read_bytes() == (7).to_bytes(4, sys.byteorder, signed=True)
    request.close()
    request.close()  # a second close is harmless


def test_an_unwritable_latency_device_is_warned_about_naming_the_parameter(tmp_path):
    logger = _Logger()
    assert hold_cpu_latency(logger, 0, str(tmp_path)) is None  # a folder: cannot be written
    ((level, text),) = logger.lines
    assert level == "warning" and "cpu_dma_latency = 0" in text and str(tmp_path) in text
    # -1 asks for nothing and touches no device, but says once how to get lock-step fast
    assert hold_cpu_latency(logger, -1, "/nonexistent") is None and len(logger.lines) == 2
    level, text = logger.lines[1]
    assert level == "warning" and "cpu_dma_latency is -1" in text
    assert "set cpu_dma_latency: 0" in text
